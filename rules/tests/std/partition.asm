// A partition: bracket and screw go on together and move as one group in
// every error. The group turned by 180° is distinguishable (the bracket is
// off-centre); a wrong location moves the whole group.
use std

assembly frame {
  connector foot fits socket
  connector tip  fits thread

  part base {
    shape box(200, 40, 10)
    mount s1: socket at (-60, 0, 5) facing +z
    mount s2: socket at ( 60, 0, 5) facing +z
  }

  part bracket {
    shape box(40, 20, 30)
    mount foot: foot   at (-10, 0, -15) facing -z
    mount hole: thread at ( 10, 0,  15) facing +z
  }

  part screw {
    shape cylinder(r: 2, h: 10)
    mount tip: tip at (0, 0, -5) facing -z
  }

  partition bracket_set { bracket, screw }

  start base

  step fix "Screw the bracket on" {
    mount bracket.foot on base.s1
    mount screw.tip on bracket.hole
  }
}
