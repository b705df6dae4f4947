// The extra pack on a square peg with a key: quarter turns, turned over,
// and misplaced-and-turned at the neighbouring hole.
use "../../extra.rules"

assembly keyed {
  connector key fits slot

  part board {
    shape box(120, 60, 10)
    mount a: slot at (-10, 0, 5) facing +z
    mount b: slot at ( 10, 0, 5) facing +z
  }

  part peg {
    // Off-centre in x and y: no turn or flip maps it onto itself.
    mesh "keyed_peg.stl"
    mount end: key at (0, 0, -10) facing -z
  }

  start board
  step insert "Insert the keyed peg" { mount peg.end on board.a }
}
