// `tilted` and `any_turn` on a flat tab mounted by the middle of one
// edge: tipped one way about its mount's x axis it stands up on that edge
// (an error state), tipped the other way it would swing into the board
// (dropped as a collision); turned about the facing axis it swings round
// its edge, in 45° steps.
use "../../extra.rules"

assembly tab {
  units mm
  connector tab fits slot

  part board {
    shape box(120, 60, 10)
    mount s: slot at (0, 0, 5) facing +z
  }

  part tab {
    shape box(20, 20, 2)
    mount edge: tab at (0, -10, -1) facing -z
  }

  start board
  step insert "Put the tab on" { mount tab.edge on board.s }

  errors {
    use extra.tilted, extra.any_turn with step = 90deg
  }
}
