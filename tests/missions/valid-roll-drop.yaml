# RollObject told to take the object out past the fingertips, with no
# reward for keeping the pinch: MPPI pushes it out of the hand and the
# skill ends with `dropped` (tests/roll.rs).
version: 1
name: roll-drop
simulator: hand-baseline
outcomes: [dropped, kept]
success: [dropped]
initial: pinch
states:
  pinch:
    skill: Pinch
    transitions: {pinched: out, missed: kept, dropped: dropped, link_lost: kept}
  out:
    skill: RollObject
    params:
      x: 0.0
      y: -0.3
      time_limit: 10.0
      weights: {distance: 10.0, effort: 0.02, orientation: 0.0, no_contact: 0.0}
    transitions: {reached: kept, dropped: dropped, timeout: kept, link_lost: kept}
