// swap: a short and a long peg fit the same holes; the long one goes in
// the hole the short one took, and the short one in the long one's.
use "../../extra.rules"

assembly pegs {
  connector peg fits hole

  part board {
    shape box(120, 60, 10)
    mount h1: hole at (-30, 0, 5) facing +z
    mount h2: hole at ( 30, 0, 5) facing +z
  }

  part short {
    shape cylinder(r: 4, h: 20)
    mount foot: peg at (0, 0, -10) facing -z
  }

  part long {
    shape cylinder(r: 4, h: 50)
    mount foot: peg at (0, 0, -25) facing -z
  }

  start board
  step first  "Insert the short peg" { mount short.foot on board.h1 }
  step second "Insert the long peg"  { mount long.foot on board.h2 }

  errors {
    use extra.swapped_parts
  }
}
