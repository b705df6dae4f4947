// Steps out of order on three pegs in a row and a cap on the last one:
// two steps skipped (`omit 2`), a step done early (`early`) and every step
// skipped until `right` (`omit until right`, from skip_to.rules). A step
// whose target is on a part not yet placed is dropped as not applicable.
use "../../extra.rules"
use "skip_to.rules"

assembly row {
  connector peg fits hole

  part board {
    shape box(120, 60, 10)
    mount h1: hole at (-40, 0, 5) facing +z
    mount h2: hole at (  0, 0, 5) facing +z
    mount h3: hole at ( 40, 0, 5) facing +z
  }

  part peg[3] {
    shape cylinder(r: 4, h: 20)
    mount foot: peg  at (0, 0, -10) facing -z
    mount top:  hole at (0, 0,  10) facing +z
  }

  part cap {
    shape box(16, 16, 6)
    mount base: peg at (0, 0, -3) facing -z
  }

  start board
  step left   { mount peg[0].foot on board.h1 }
  step middle { mount peg[1].foot on board.h2 }
  step right  { mount peg[2].foot on board.h3 }
  step top "Cap the right peg" { mount cap.base on peg[2].top }

  errors {
    use extra.skipped_two, extra.done_early
    use skip_to.skip_to_right
  }
}
