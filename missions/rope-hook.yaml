# A second target for ManipulateRope, by parameters alone: the rope curled
# into a hook, its free end 20 cm to the right of p_0 and 20 cm towards the
# robot (p_9 - p_0 = (0.2, -0.2)), instead of the seed's two ends together.
# Same skill, same learning procedure; only `target` changes (W still weights
# p_9 - p_0).
#
#   cargo run -- run missions/rope-hook.yaml
version: 1
name: rope-hook
description: Learn to curl the rope into a hook (free end 20 cm right of and 20 cm below the handle's end).
simulator: rope
blackboard:
  iterations: 10
outcomes: [done, not_learned, arm_lost]
success: [done]
initial: learn

states:
  learn:
    skill: ManipulateRope
    params:
      mode: learn
      iterations: $iterations
      centres: 10
      policy_iterations: 40
      #        l0 th0 p1-p0  p2-p0  p3-p0  p4-p0  p5-p0  p6-p0  p7-p0  p8-p0  p9-p0     d
      target: [0, 0,  0, 0,  0, 0,  0, 0,  0, 0,  0, 0,  0, 0,  0, 0,  0, 0,  0.2, -0.2,  0]
      tolerance: 0.05
      file: runs/rope-hook-policy.json
    results: {ends_distance: ends, iterations: learned_iterations, final_cost: final_cost}
    transitions: {reached: done, not_converged: not_learned, link_lost: arm_lost}
