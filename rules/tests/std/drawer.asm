// docs/language.md#assemblies (the drawer): step `left` must give exactly three error states;
// the screws turned 180° are indistinguishable and dropped.
use std

assembly drawer {
  title "IKEA drawer, simplified"
  units mm

  // compatibility: a mount of kind `tip` can go into a mount of kind `hole`
  connector tip fits hole
  connector peg fits hole

  part back {
    shape box(300, 12, 100) // or: mesh "meshes/back.stl" (STL, OBJ, PLY)
    mount l1: hole at (-144, 6, -25) facing +y
    mount l2: hole at (-144, 6,  25) facing +y
    mount r1: hole at ( 144, 6, -25) facing +y
    mount r2: hole at ( 144, 6,  25) facing +y
  }

  part side[2] { // two identical instances: side[0], side[1]
    shape box(12, 250, 100)
    type panel // parts of one type are interchangeable
    mount p1: peg  at (0, -125, -25) facing -y
    mount p2: peg  at (0, -125,  25) facing -y
    mount s1: hole at (6,    0,   0) facing +x
  }

  part screw[2] {
    shape cylinder(r: 2, h: 20)
    mount tip: tip at (0, 0, -10) facing -z
  }

  start back // the first state holds `back` at the origin

  step left  "Attach the left side"  { mount side[0].p1 on back.l1 occupies back.l2 }
  step right "Attach the right side" { mount side[1].p1 on back.r1 occupies back.r2 }
  step screw_left  after left  { mount screw[0].tip on side[0].s1 }
  step screw_right after right { mount screw[1].tip on side[1].s1 }
}
