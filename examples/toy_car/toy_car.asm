// The IndustReal toy car (Schoonbeek et al., WACV 2024), built from STEMFIE
// parts on a 12.5 mm hole grid (IndustReal printed them at 200 %).
//
// The parts are declared in IndustReal's component order, so a state's
// presence vector reads as IndustReal's 11-bit state code:
//   base, front chassis, front chassis pin, rear chassis, short rear chassis,
//   front rear chassis pin, rear rear chassis pin, front bracket,
//   front bracket screw, front wheel assembly, rear wheel assembly.
// README.md beside this file maps every IndustReal state (1-22) to the
// steps done in it. Meshes: tools/make_toy_car_meshes.py.
//
// Axes: +x points to the front of the car, +z up; the base lies on z = 0.
use std

assembly toy_car {
  title "IndustReal toy car (STEMFIE)"
  units mm

  connector beam  fits plate   // a beam's underside onto a hole of the base
  connector pin   fits hole    // a pin into a beam's or brace's hole
  connector screw fits hole
  connector brace fits hole    // the bracket's underside onto a beam's hole
  connector stub  fits fork    // the front wheel unit's stub under the bracket
  connector axle  fits bearing // the rear axle into a rear chassis' cross hole

  // 12 x 3 hole brace, 6.25 mm thick; the middle row of holes is named
  part base {
    mesh "meshes/base.stl"
    mount h0:  plate at (-68.75, 0, 3.125) facing +z
    mount h1:  plate at (-56.25, 0, 3.125) facing +z
    mount h2:  plate at (-43.75, 0, 3.125) facing +z
    mount h3:  plate at (-31.25, 0, 3.125) facing +z
    mount h4:  plate at (-18.75, 0, 3.125) facing +z
    mount h5:  plate at ( -6.25, 0, 3.125) facing +z
    mount h6:  plate at (  6.25, 0, 3.125) facing +z
    mount h7:  plate at ( 18.75, 0, 3.125) facing +z
    mount h8:  plate at ( 31.25, 0, 3.125) facing +z
    mount h9:  plate at ( 43.75, 0, 3.125) facing +z
    mount h10: plate at ( 56.25, 0, 3.125) facing +z
    mount h11: plate at ( 68.75, 0, 3.125) facing +z
  }

  // 5-hole beam on the front half of the base
  part front_chassis {
    mesh "meshes/front_chassis.stl"
    mount seat: beam at (  -25, 0, -6.25) facing -z
    mount t0:   hole at (  -25, 0,  6.25) facing +z
    mount t1:   hole at (-12.5, 0,  6.25) facing +z
    mount t2:   hole at (    0, 0,  6.25) facing +z
    mount t3:   hole at ( 12.5, 0,  6.25) facing +z
    mount t4:   hole at (   25, 0,  6.25) facing +z
  }

  part front_chassis_pin {
    mesh "meshes/pin.stl"
    type pin // the three chassis pins are the same pin
    mount shoulder: pin at (0, 0, 0) facing -z
  }

  // 7-hole beam on the rear half; its second cell holds the rear axle
  part rear_chassis {
    mesh "meshes/rear_chassis.stl"
    mount seat:   beam    at (-37.5,     0, -6.25) facing -z
    mount t0:     hole    at (-37.5,     0,  6.25) facing +z
    mount t2:     hole    at (-12.5,     0,  6.25) facing +z
    mount t3:     hole    at (    0,     0,  6.25) facing +z
    mount t4:     hole    at ( 12.5,     0,  6.25) facing +z
    mount t5:     hole    at (   25,     0,  6.25) facing +z
    mount t6:     hole    at ( 37.5,     0,  6.25) facing +z
    mount axle_l: bearing at (  -25, -6.25,     0) facing -y
    mount axle_r: bearing at (  -25,  6.25,     0) facing +y
  }

  // the alternative rear chassis: 5 holes, on the same base holes
  part short_rear_chassis {
    mesh "meshes/short_rear_chassis.stl"
    mount seat:   beam    at (  -25,     0, -6.25) facing -z
    mount t0:     hole    at (  -25,     0,  6.25) facing +z
    mount t2:     hole    at (    0,     0,  6.25) facing +z
    mount t3:     hole    at ( 12.5,     0,  6.25) facing +z
    mount t4:     hole    at (   25,     0,  6.25) facing +z
    mount axle_l: bearing at (-12.5, -6.25,     0) facing -y
    mount axle_r: bearing at (-12.5,  6.25,     0) facing +y
  }

  part front_rear_chassis_pin {
    mesh "meshes/pin.stl"
    type pin
    mount shoulder: pin at (0, 0, 0) facing -z
  }

  part rear_rear_chassis_pin {
    mesh "meshes/pin.stl"
    type pin
    mount shoulder: pin at (0, 0, 0) facing -z
  }

  // 2-hole brace across the front end of the front chassis
  part front_bracket {
    mesh "meshes/front_bracket.stl"
    mount seat: brace at (-6.25, 0, -3.125) facing -z
    mount fork: fork  at ( 6.25, 0, -3.125) facing -z
    mount tr:   hole  at (-6.25, 0,  3.125) facing +z
    mount tf:   hole  at ( 6.25, 0,  3.125) facing +z
  }

  part front_bracket_screw {
    mesh "meshes/front_bracket_screw.stl"
    mount shoulder: screw at (0, 0, 0) facing -z
  }

  part front_wheel_assembly {
    mesh "meshes/front_wheel_assembly.stl"
    mount top: stub at (0, 0, 6.25) facing +z
  }

  part rear_wheel_assembly {
    mesh "meshes/rear_wheel_assembly.stl"
    mount hub: axle at (0, -6.25, 0) facing +y
  }

  // IndustReal adds a chassis together with its pin, and the bracket
  // together with its screw: those are partitions (one step, one state).
  partition front_group   { front_chassis, front_chassis_pin }
  partition bracket_group { front_bracket, front_bracket_screw }

  start base // state 1

  // `label N` carries IndustReal's class id; it names the state in which
  // this step and the steps it comes after are done, and nothing else.

  // --- front: chassis + pin, bracket + screw, wheels -------------------
  step front "Pin the front chassis to the base" {
    mount front_chassis.seat on base.h7 occupies base.h8, base.h9, base.h10, base.h11
    mount front_chassis_pin.shoulder on front_chassis.t0
    label 5
  }
  step bracket "Screw the front bracket onto the front chassis" after front {
    mount front_bracket.seat on front_chassis.t4
    mount front_bracket_screw.shoulder on front_bracket.tr
  }
  step front_wheels "Push the front wheels into the bracket" after bracket {
    mount front_wheel_assembly.top on front_bracket.fork
    label 18
  }

  // --- rear, with the long rear chassis ---------------------------------
  // `after start`: the step may be the first one, in parallel with `front`.
  step rear "Put the rear chassis on the base" after start {
    mount rear_chassis.seat on base.h0 occupies base.h1, base.h2, base.h3, base.h4, base.h5, base.h6
  }
  step rear_pin_front "Pin the front of the rear chassis" after rear {
    mount front_rear_chassis_pin.shoulder on rear_chassis.t6
    label 3
  }
  step rear_pin_rear "Pin the back of the rear chassis" after rear {
    mount rear_rear_chassis_pin.shoulder on rear_chassis.t0
    label 2
  }
  step rear_wheels "Slide the rear axle through the rear chassis" after rear {
    mount rear_wheel_assembly.hub on rear_chassis.axle_l occupies rear_chassis.axle_r
  }

  // --- rear, with the short rear chassis (the alternative) --------------
  // It goes on the same base holes as the long one, so the two branches
  // exclude each other: no state holds both chassis.
  step short_rear "Put the short rear chassis on the base" after start {
    mount short_rear_chassis.seat on base.h0 occupies base.h1, base.h2, base.h3, base.h4
  }
  step short_pin_front "Pin the front of the short rear chassis" after short_rear {
    mount front_rear_chassis_pin.shoulder on short_rear_chassis.t4
  }
  step short_pin_rear "Pin the back of the short rear chassis" after short_rear {
    mount rear_rear_chassis_pin.shoulder on short_rear_chassis.t0
  }
  step short_rear_wheels "Slide the rear axle through the short rear chassis" after short_rear {
    mount rear_wheel_assembly.hub on short_rear_chassis.axle_l occupies short_rear_chassis.axle_r
  }

  render {
    camera hololens2_pv // IndustReal recorded with the HoloLens 2
    image 640 x 640
    samples 1500 per state
    split 70% train, 10% val, 20% test
    // The chassis pins show about 200 px in half the viewpoints at 640 x 640
    // (the renderer's pre-screen, 20 draws of each state); at 400 px one
    // state could keep no frame.
    min_visible 150 px
    seed 2024
  }
}
