# A patrol over a list of waypoints with a battery guard, on the room world.
# The battery is modelled from the robot's clock (it drains 5 % a second
# of robot time); DriveTo's feedback streams the time into `t`, and the
# guard is re-checked on every write: the drive is halted the moment the
# battery would fall below 20 %, wherever the robot is.
#
#   cargo run -- run missions/examples/patrol.yaml
version: 1
name: patrol
description: Visit four corners in order; go home when the battery runs low.
simulator: room
blackboard:
  waypoints: [{x: -1.2, y: 1.0}, {x: 1.2, y: 1.0}, {x: 1.2, y: -1.0}, {x: -1.2, y: -1.0}]
  t: 0.0
  drain: 0.05
  visited: 0
outcomes: [done, low_battery, stuck]
success: [done, low_battery]
initial: patrol
states:
  patrol:
    loop: {for_each: waypoints, as: wp, index: i, continue_on: [reached]}
    while: "1.0 - drain * t >= 0.2"
    skill: DriveTo
    params: {x: $wp.x, y: $wp.y, speed: 0.5}
    feedback: {t: t}
    on_exit: {reached: {visited: "visited + 1"}}
    transitions: {done: done, while_false: home, blocked: stuck, link_lost: stuck}
  home:
    skill: DriveTo
    params: {x: -1.2, y: 0.0, speed: 0.5}
    transitions: {reached: low_battery, blocked: stuck, link_lost: stuck}
