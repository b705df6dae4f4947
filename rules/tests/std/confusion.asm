// similar_part: a long and a short bolt look alike (longest sides within
// 30%), a washer does not. Mounting the short bolt where the long one goes
// is a confusion error; the washer is never confused.
use std

assembly bolts {
  connector shank fits hole
  connector ring  fits hole

  part plate {
    shape box(100, 100, 10)
    mount a: hole at (-25,  0, 5) facing +z
    mount b: hole at ( 25,  0, 5) facing +z
    mount c: hole at (  0, 30, 5) facing +z
  }

  part long_bolt {
    shape cylinder(r: 4, h: 40)
    mount end: shank at (0, 0, -20) facing -z
  }

  part short_bolt {
    shape cylinder(r: 4, h: 34)
    mount end: shank at (0, 0, -17) facing -z
  }

  part washer {
    shape cylinder(r: 12, h: 2)
    mount face: ring at (0, 0, -1) facing -z
  }

  start plate
  step long  "Insert the long bolt"  { mount long_bolt.end on plate.a }
  step short "Insert the short bolt" { mount short_bolt.end on plate.b }
  step ring "Put the washer on c" after long { mount washer.face on plate.c }
}
