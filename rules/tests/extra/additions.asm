// Parts added beside a correct step: a knob the kit holds for a later step
// (`spare_part`, with `spares`) and a second peg (`repeated_step`, with
// `twins`). Two pegs on h1 and h2 are the correct state `right` itself.
use "../../extra.rules"

assembly kit {
  connector peg fits hole

  part board {
    shape box(120, 60, 10)
    mount h1: hole at (-40, 0, 5) facing +z
    mount h2: hole at (  0, 0, 5) facing +z
    mount h3: hole at ( 40, 0, 5) facing +z
  }

  part peg[2] {
    shape cylinder(r: 4, h: 20)
    mount foot: peg at (0, 0, -10) facing -z
  }

  part knob {
    shape sphere(r: 8)
    mount foot: peg at (0, 0, -8) facing -z
  }

  start board
  step left   { mount peg[0].foot on board.h1 }
  step right  { mount peg[1].foot on board.h2 }
  step handle { mount knob.foot on board.h3 }

  errors {
    use extra.spare_part with radius = 100%
    use extra.repeated_step with radius = 100%
  }
}
