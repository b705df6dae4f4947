// SYNTAX TEST "source.asmc" "assemblies: definitions, quantities, blocks"
use std
// <--- keyword.control.import.asmc
//  ^^^ entity.name.namespace.asmc
assembly shelf {
// <-------- keyword.other.assembly.asmc
//       ^^^^^ entity.name.type.assembly.asmc
  title "Shelf \"2\"" /* block */
//^^^^^ keyword.other.asmc
//      ^^^^^^ string.quoted.double.asmc
//             ^^ constant.character.escape.asmc
//                    ^^ comment.block.asmc
  part peg[2] {
//^^^^ keyword.other.asmc
//     ^^^ entity.name.type.part.asmc
//         ^ constant.numeric.asmc
    shape cylinder(r: 4, h: 30 mm)
//        ^^^^^^^^ support.function.shape.asmc
//                 ^ variable.parameter.asmc
//                             ^^ keyword.other.unit.asmc
    mount foot: peg at (0, 0, -15) facing -z roll 1.5e1deg
//  ^^^^^ keyword.other.asmc
//        ^^^^ variable.other.property.mount.asmc
//              ^^^ entity.name.type.kind.asmc
//                            ^^^ constant.numeric.asmc
//                                        ^^ constant.language.axis.asmc
//                                                ^^^^^ constant.numeric.asmc
//                                                     ^^^ keyword.other.unit.asmc
    material { colour #8b5a2b roughness 0.6 normal_map "n.png" }
//  ^^^^^^^^ keyword.other.asmc
//             ^^^^^^ keyword.other.asmc
//                    ^^^^^^^ constant.other.colour.asmc
//                            ^^^^^^^^^ keyword.other.asmc
//                                      ^^^ constant.numeric.asmc
//                                          ^^^^^^^^^^ keyword.other.asmc
//                                                     ^^^^^^^ string.quoted.double.asmc
  }
  step left "Insert" after base { mount peg[0].foot on board.h1 }
//^^^^ keyword.other.asmc
//     ^^^^ entity.name.function.step.asmc
//                   ^^^^^ keyword.other.asmc
//                                                  ^^ keyword.other.asmc
//                                      ^^^ entity.name.type.part.asmc
//                                          ^ constant.numeric.asmc
//                                             ^^^^ variable.other.property.mount.asmc
//                                                     ^^^^^ entity.name.type.part.asmc
//                                                           ^^ variable.other.property.mount.asmc
  step right after left, base {
//                 ^^^^ entity.name.function.step.asmc
//                       ^^^^ entity.name.function.step.asmc
    mount peg[1].foot on stand.peg.top occupies board.h2, board.h3
//                       ^^^^^ entity.name.type.part.asmc
//                                 ^^^ variable.other.property.mount.asmc
//                                                              ^^ variable.other.property.mount.asmc
  }
  errors { use std.omission with radius = 15% }
//             ^^^ entity.name.namespace.asmc
//                 ^^^^^^^^ entity.name.function.rule.asmc
//                               ^^^^^^ variable.parameter.asmc
  errors {
    depth 2
//  ^^^^^ keyword.other.asmc
//        ^ constant.numeric.asmc
    use std.wrong_location with radius = 15%, size = 2, extra.quarter_turn
//  ^^^ keyword.control.import.asmc
//                         ^^^^ keyword.other.asmc
//                                            ^^^^ variable.parameter.asmc
//                                                      ^^^^^ entity.name.namespace.asmc
//                                                            ^^^^^^^^^^^^ entity.name.function.rule.asmc
    indistinguishable 0.5%
//  ^^^^^^^^^^^^^^^^^ keyword.other.asmc
//                    ^^^ constant.numeric.asmc
//                       ^ keyword.other.unit.asmc
    collision 2mm
//  ^^^^^^^^^ keyword.other.asmc
  }
  check { surface 0.5mm or 1%  sizes 1mm to 10m  interpenetration 1mm }
//^^^^^ keyword.other.asmc
//        ^^^^^^^ keyword.other.asmc
//                      ^^ keyword.other.asmc
//                             ^^^^^ keyword.other.asmc
//                                       ^^ keyword.other.asmc
//                                               ^^^^^^^^^^^^^^^^ keyword.other.asmc
//                                                                ^ constant.numeric.asmc
  render { image 640 x 480 camera { size 1280x720 } }
//                   ^ keyword.operator.times.asmc
//                                       ^^^^ constant.numeric.asmc
//                                           ^ keyword.operator.times.asmc
//                                            ^^^ constant.numeric.asmc
}
