# In-hand rolling on the BATA two-finger hand (Gyawali, seed 001): pinch the
# cylinder between the fingertips, roll it left to right with MPPI at 20 Hz,
# then roll it back (the thesis' goal swap), keeping the pinch throughout.
#
#   cargo run -- run missions/roll.yaml                  # 100 g, 4 cm (hand-baseline)
#   cargo run -- run missions/roll.yaml --sim hand-m50   # other objects: `sim worlds`
version: 1
name: roll
description: Pinch the object, roll it to the goal between the fingertips, then back to where it started.
simulator: hand-baseline

outcomes: [done, dropped, timeout, missed, hand_lost]
success: [done]
initial: pinch

states:
  pinch:
    skill: Pinch
    params: {force: 2.0}
    results: {x: start_x, y: start_y}
    transitions: {pinched: roll_right, missed: missed, dropped: dropped, link_lost: hand_lost}

  roll_right:
    description: left to right, to the world's goal (the start mirrored)
    skill: RollObject
    params: {tolerance: 0.01, time_limit: 10.0}
    results: {error: right_error, steps: right_steps, min_contact_margin: right_margin, x: right_x}
    transitions: {reached: roll_back, dropped: dropped, timeout: timeout, link_lost: hand_lost}

  roll_back:
    description: the goal swap, right to left, back to the x the pinch left it at
    skill: RollObject
    params: {x: $start_x, tolerance: 0.01, time_limit: 10.0}
    results: {error: back_error, steps: back_steps, min_contact_margin: back_margin, x: back_x}
    transitions: {reached: done, dropped: dropped, timeout: timeout, link_lost: hand_lost}
