# A reused sub-mission: missions/lib/visit.yaml run twice with other
# waypoints and speeds, each run on its own blackboard; only its `visited`
# output comes back, under the name this mission gives it.
#
#   cargo run -- run missions/examples/reuse.yaml
version: 1
name: reuse
description: Two tours of the room with the library's visit machine, then home.
simulator: room
blackboard:
  north: [{x: -1.2, y: 1.0}, {x: 1.2, y: 1.0}]
  south: [{x: 1.2, y: -1.0}, {x: -1.2, y: -1.0}]
outcomes: [done, stuck]
success: [done]
initial: north_tour
states:
  north_tour:
    include: ../lib/visit.yaml
    inputs: {waypoints: $north, speed: 0.6}
    outputs: {visited: north_legs}
    transitions: {done: south_tour, stuck: stuck}
  south_tour:
    include: ../lib/visit.yaml
    inputs: {waypoints: $south}
    outputs: {visited: south_legs}
    transitions: {done: report, stuck: stuck}
  report:
    set: {legs: "north_legs + south_legs"}
    transitions: {done: done}
