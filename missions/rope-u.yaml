# A second target for ManipulateRope, by parameters alone: the rope bent into
# a U, its free end 30 cm from p_0 on the robot's side (p_9 - p_0 = (0, -0.3)),
# instead of the seed's two ends together. Same skill, same learning
# procedure; only `target` changes (W still weights p_9 - p_0).
#
#   cargo run -- run missions/rope-u.yaml
version: 1
name: rope-u
description: Learn to lay the rope in a U (free end 30 cm from the handle's end, towards the robot).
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
      target: [0, 0,  0, 0,  0, 0,  0, 0,  0, 0,  0, 0,  0, 0,  0, 0,  0, 0,  0, -0.3,  0]
      tolerance: 0.05
      file: runs/rope-u-policy.json
    results: {ends_distance: ends, iterations: learned_iterations, final_cost: final_cost}
    transitions: {reached: done, not_converged: not_learned, link_lost: arm_lost}
