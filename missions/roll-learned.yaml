# In-hand rolling with the thesis' model-free controller: the same pinch and
# roll as missions/roll.yaml, steered by a PPO policy (seed 001, Algorithm 1)
# that `ppo-train` learned on the baseline (models/ppo/seed-0.safetensors,
# 1 M steps). The policy sees the joints and the object, not the goal, so it
# rolls to the goal it was trained for; the way back (the goal swap) is MPPI.
#
#   cargo run -- run missions/roll-learned.yaml
#   cargo run -- run missions/roll-learned.yaml --set policy=models/ppo/seed-3.safetensors
version: 1
name: roll-learned
description: Pinch the object as in training, roll it to the goal with the learned policy, then back with MPPI.
simulator: hand-baseline

blackboard:
  policy: models/ppo/seed-0.safetensors

outcomes: [done, dropped, timeout, missed, hand_lost]
success: [done]
initial: pinch

states:
  pinch:
    description: 3 N on both tendons, the pinch the policy was trained from
    skill: Pinch
    params: {force: 3.0}
    results: {x: start_x, y: start_y}
    transitions: {pinched: roll_right, missed: missed, dropped: dropped, link_lost: hand_lost}

  roll_right:
    description: left to right with the PPO policy
    skill: RollObjectLearned
    params: {policy: $policy, tolerance: 0.01, time_limit: 10.0}
    results: {error: right_error, steps: right_steps, min_contact_margin: right_margin, x: right_x}
    transitions: {reached: roll_back, dropped: dropped, timeout: timeout, link_lost: hand_lost}

  roll_back:
    description: the goal swap, right to left, with MPPI (the policy never learned it)
    skill: RollObject
    params: {x: $start_x, tolerance: 0.01, time_limit: 10.0}
    results: {error: back_error, steps: back_steps, x: back_x}
    transitions: {reached: done, dropped: dropped, timeout: timeout, link_lost: hand_lost}
