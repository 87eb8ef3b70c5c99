# A reusable machine: visit waypoints in order with DriveTo, counting the
# ones reached. Include it from another mission:
#
#   tour:
#     include: lib/visit.yaml          # relative to the including file
#     inputs: {waypoints: $route, speed: 0.4}
#     outputs: {visited: legs}
#     transitions: {done: next, stuck: recover}
#
# Its entries (`wp`, `i`, `remaining`) are its own: nothing it writes but
# `visited` reaches the including mission. Run alone, it visits its
# default waypoints on the room world: cargo run -- run missions/lib/visit.yaml
version: 1
name: visit
description: Visit waypoints in order; `visited` counts those reached.
simulator: room
inputs:
  waypoints: [{x: -1.2, y: 1.0}, {x: 1.2, y: 1.0}]
  speed: 0.5
outputs: [visited]
blackboard: {visited: 0}
outcomes: [done, stuck]
success: [done]
initial: go
states:
  go:
    loop: {for_each: waypoints, as: wp, index: i, continue_on: [reached]}
    skill: DriveTo
    params: {x: $wp.x, y: $wp.y, speed: $speed}
    feedback: {distance: remaining}
    on_exit: {reached: {visited: "visited + 1"}}
    timeout: 30
    transitions: {done: done, blocked: stuck, link_lost: stuck, timeout: stuck}
