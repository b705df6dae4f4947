use std

assembly huge {
  units mm
  connector peg fits hole

  part base {
    shape box(1e200, 10, 10)
    mount h: hole at (1e308, 0, 5) facing +z
  }

  part tiny {
    shape box(1e-320, 1, 1)
    mount p: peg at (0, 0, 0) facing -z
  }

  start base
  step s { mount tiny.p on base.h turned 1e300deg }
}
