# Count the waypoints reached, and decide on the count: arithmetic and a
# choice over the blackboard. Runs with the example plugin only.
#
#   cargo run -- run missions/examples/count.yaml
version: 1
name: count
description: Visit waypoints with Random standing in for a drive (high means reached); succeed when at least 3 of 4 were reached.
blackboard:
  waypoints: [{x: 1.0, y: 0.0}, {x: 2.0, y: 1.0}, {x: 3.0, y: 0.5}, {x: 0.0, y: 0.0}]
  reached: 0
outcomes: [enough, too_few]
success: [enough]
initial: visit
states:
  visit:
    skill: Random
    params: {min: 0.0, max: 1.0, threshold: 0.2}
    on_exit: {high: {reached: "reached + 1"}}
    loop: {for_each: waypoints, as: wp, index: i, continue_on: [low, high]}
    transitions: {done: decide}
  decide:
    choice:
      - {if: "reached >= 3", goto: enough}
      - {goto: too_few}
