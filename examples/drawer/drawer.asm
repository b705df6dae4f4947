// An IKEA-style drawer: the drawer of docs/language.md#assemblies grown into a complete
// one. Axes: +x from the left side to the right, +y from the back to the
// front, +z up; the back panel stands at the origin. All panels are 12 mm
// chipboard except the 6 mm bottom and the 18 mm front.
//
// The order: the bottom goes into the groove of the back; each side slides
// onto the back's holes with its two pre-set wooden pegs, taking an edge of
// the bottom into its groove; each side is screwed through the back and gets
// a loose dowel in its front end; the front slides onto both dowels and is
// screwed to the sides. Left and right are independent branches that join
// at the front.
use std

assembly drawer {
  title "IKEA-style drawer"
  units mm

  connector peg    fits hole   // a side's pre-set pegs into the back
  connector edge   fits groove // the bottom's rear edge into the back's groove
  connector dowel  fits bore   // a loose dowel into a side's front end
  connector socket fits dowel  // the front's blind holes onto the dowels
  connector tip    fits pilot  // a screw into a pre-drilled pilot hole

  symmetry plane x = 0

  // the panels' veneer: tools/make_drawer_textures.py
  part back {
    shape box(300, 12, 100)
    material { roughness 0.6 texture "textures/wood.png" normal_map "textures/wood_normal.png" }
    mount l1:     hole   at (-144,  6, -25) facing +y // inner face, left pegs
    mount l2:     hole   at (-144,  6,  25) facing +y
    mount r1:     hole   at ( 144,  6, -25) facing +y // inner face, right pegs
    mount r2:     hole   at ( 144,  6,  25) facing +y
    mount groove: groove at (   0,  6, -41) facing +y // along the inner face
    mount sl:     pilot  at (-144, -6,   0) facing -y // outer face, into the sides
    mount sr:     pilot  at ( 144, -6,   0) facing -y
  }

  // the two sides are the same board; either one can be left or right
  part side[2] {
    shape box(12, 250, 100)
    material { roughness 0.6 texture "textures/wood.png" normal_map "textures/wood_normal.png" }
    mount p1: peg  at (0, -125, -25) facing -y // rear end
    mount p2: peg  at (0, -125,  25) facing -y
    mount f:  bore at (0,  125, -18) facing +y // front end
  }

  part bottom {
    shape box(276, 250, 6)
    material { roughness 0.6 texture "textures/wood.png" normal_map "textures/wood_normal.png" }
    mount rear: edge at (   0, -125, 0) facing -y
    mount el:   edge at (-138,    0, 0) facing -x // runs in the left side's groove
    mount er:   edge at ( 138,    0, 0) facing +x
  }

  // a dowel is 30 mm long; the half that stands out of the side is modelled
  part dowel[2] {
    shape cylinder(r: 4, h: 15)
    material { colour #c9a46e roughness 0.7 } // beech
    mount foot: dowel at (0, 0, -7.5) facing -z
    mount top:  dowel at (0, 0,  7.5) facing +z
  }

  part front {
    mesh "meshes/front.stl"                      // tools/make_drawer_meshes.py
    material { roughness 0.6 texture "textures/wood.png" normal_map "textures/wood_normal.png" }
    mount hl: socket at (-144, 6, -18) facing -y // floors of the blind holes
    mount hr: socket at ( 144, 6, -18) facing -y
    mount sl: pilot  at (-144, 9,   0) facing +y // outer face, into the sides
    mount sr: pilot  at ( 144, 9,   0) facing +y
  }

  // screws: only the head shows once a screw is in, so only the head is
  // modelled; back and front screws come from one bag and are interchangeable
  part back_screw[2] {
    shape cylinder(r: 5, h: 3)
    type screw
    material { colour #b4b8bd roughness 0.3 } // zinc-plated steel
    mount head: tip at (0, 0, -1.5) facing -z
  }

  part front_screw[2] {
    shape cylinder(r: 5, h: 3)
    type screw
    material { colour #b4b8bd roughness 0.3 } // zinc-plated steel
    mount head: tip at (0, 0, -1.5) facing -z
  }

  start back

  step bottom "Slide the bottom panel into the groove of the back" {
    mount bottom.rear on back.groove
  }

  step left "Push the left side onto the back" after bottom {
    mount side[0].p1 on back.l1 occupies back.l2, bottom.el
  }
  step right "Push the right side onto the back" after bottom {
    mount side[1].p1 on back.r1 occupies back.r2, bottom.er
  }

  step screw_back_left "Screw the back to the left side" after left {
    mount back_screw[0].head on back.sl
  }
  step screw_back_right "Screw the back to the right side" after right {
    mount back_screw[1].head on back.sr
  }

  step dowel_left "Put a dowel into the left side" after left {
    mount dowel[0].foot on side[0].f
  }
  step dowel_right "Put a dowel into the right side" after right {
    mount dowel[1].foot on side[1].f
  }

  step front "Press the front onto the dowels" after dowel_left, dowel_right {
    mount front.hl on dowel[0].top occupies dowel[1].top
  }

  step screw_front_left "Screw the front to the left side" after front {
    mount front_screw[0].head on front.sl
  }
  step screw_front_right "Screw the front to the right side" after front {
    mount front_screw[1].head on front.sr
  }

  errors {
    use std.wrong_location with radius = 15%
    use std.wrong_orientation // a panel flipped by 180 degrees
    use std.omission
    use std.similar_part with size = 25%
    use std.symmetric_location
  }

  render {
    camera hololens2_pv
    image 640 x 640
    samples 1500 per state
    split 70% train, 10% val, 20% test
    backgrounds "backgrounds/"
    // The screws' heads show at most about 100 px at 640 x 640 (measured with
    // the renderer's pre-screen); a quarter of the viewpoints show 24 px of them.
    min_visible 24 px
    seed 7
  }
}
