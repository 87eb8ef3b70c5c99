# A short, seeded ManipulateRope run for the tests: 80 random actions, three
# learning iterations of 8 steps with a small policy, then the saved policy
# executed from the straight rope again.
version: 1
name: rope-short
simulator: rope
blackboard:
  file: runs/rope-short.json
outcomes: [done, not_converged, arm_lost]
success: [done]
initial: learn
states:
  learn:
    skill: ManipulateRope
    params:
      mode: learn
      random_steps: 80
      iterations: 3
      stop_when_reached: false
      centres: 10
      policy_iterations: 25
      file: $file
    results: {ends_distance: learned_ends, total_cost: learned_cost, iterations: learned_iterations}
    transitions: {reached: execute, not_converged: execute, link_lost: arm_lost}
  execute:
    skill: ManipulateRope
    params: {mode: execute, file: $file}
    results: {ends_distance: executed_ends, total_cost: executed_cost}
    transitions: {reached: done, not_converged: not_converged, link_lost: arm_lost}
