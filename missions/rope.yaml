# Rope manipulation with PILCO (Han et al., seed 002): a gripper moves the
# rope's end through a 0.5 m handle; PILCO learns, from 160 random actions and
# then iterations of 8 steps, to bring the rope's two ends together (W =
# diag(0, ..., 1, 1, 0), sigma_c = 0.5, alpha = 0.2), saves what it learned,
# and the learned policy is then executed from a new start: the rope bent.
#
#   cargo run -- run missions/rope.yaml
#   cargo run -- run missions/rope.yaml --set iterations=25 --set stop_when_reached=false   # the seed's run
version: 1
name: rope
description: Learn to bring the rope's two ends together, then execute the learned policy from a new start.
simulator: rope
blackboard:
  iterations: 10               # learning iterations at most
  stop_when_reached: true      # stop learning once an episode brings the ends within 5 cm

outcomes: [done, not_learned, not_executed, arm_lost]
success: [done]
initial: learn

states:
  learn:
    description: 160 random actions, then up to 10 iterations of model learning, policy search and 8 steps
    skill: ManipulateRope
    params:
      mode: learn
      iterations: $iterations
      stop_when_reached: $stop_when_reached
      centres: 10
      policy_iterations: 40
      tolerance: 0.05
      file: runs/rope-policy.json
    results: {ends_distance: learned_ends, iterations: learned_iterations, file: policy}
    transitions: {reached: execute, not_converged: not_learned, link_lost: arm_lost}

  execute:
    description: the learned policy, 8 steps from the rope lying in a gentle arc (a start it never saw), ends within 10 cm
    skill: ManipulateRope
    params:
      mode: execute
      start_curvature: 0.3
      tolerance: 0.1
      file: $policy
    results: {ends_distance: executed_ends, final_cost: executed_cost}
    transitions: {reached: done, not_converged: not_executed, link_lost: arm_lost}
