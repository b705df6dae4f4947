use std
// <- keyword
//  ^ module

assembly shelf {
// <- keyword
//        ^ type.definition
//             ^ punctuation.bracket
  title "Shelf \"two\""
  // <- keyword
  //    ^ string
  //           ^ string.escape
  units mm
  //    ^ type.builtin
  connector peg fits hole // a comment
  //        ^ type
  //            ^ keyword
  //                 ^ type
  //                      ^ comment
  symmetry plane x = 0
  //             ^ constant.builtin
  //               ^ operator
  //                 ^ number

  part board {
  // <- keyword
  //   ^ type.definition
    shape box(200, 20, 1.5e1)
    //    ^ function.builtin
    //        ^ number
    mount h1: hole at (-80, 10, 0) facing +y roll 90deg
    // <- keyword
    //    ^ property
    //        ^ type
    //             ^ keyword
    //                 ^ number
    //                             ^ keyword
    //                                    ^ constant.builtin
    //                                              ^ type.builtin
    material { colour #8b5a2b roughness 0.6 texture "wood.png" }
    // <- keyword
    //         ^ keyword
    //                ^ constant
    //                        ^ keyword
    //                                  ^ number
    //                                      ^ keyword
    //                                              ^ string
  }
  part peg[2] {
    shape cylinder(r: 4, h: 30)
    //             ^ property
    mount foot: peg at (0, 0, -15) facing -z
  }

  start board
  // <- keyword
  //    ^ type
  step left "Insert the peg" after other {
  //   ^ label
  //        ^ string
  //                               ^ label
    mount peg[0].foot on board.h1 turned 90deg
    //    ^ type
    //        ^ number
    //           ^ property
    //                ^ keyword
  }
  errors {
    use std.wrong_location with radius = 15%
    //  ^ module
    //      ^ function
    //                     ^ keyword
    //                          ^ variable.parameter
    //                                     ^ type.builtin
  }
  render {
    camera hololens2_pv
    //     ^ constant
    camera { fx 1000 size 1280x720 }
    //       ^ property
    //                    ^ number
    //                        ^ number
    image 640 x 640
    //        ^ punctuation.delimiter
    samples 1500 per state
    //           ^ keyword
    split 70% train, 30% test
    //        ^ constant
  }
}
