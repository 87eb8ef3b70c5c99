# The zenoh loop end to end: a differential-drive robot pushes a box across
# a walled room, then comes back. The skills talk to the robot only over
# zenoh (robot interface v1); without --connect the runtime serves the
# `room` world itself, on the same session, in lockstep.
#
#   cargo run -- run missions/room.yaml
#   cargo run -- run missions/room.yaml --connect tcp/127.0.0.1:7448   # a `sim serve room` process
version: 1
name: room
description: Push the box to the east side of the room and come back.
simulator: room

outcomes: [done, robot_lost, stuck]
success: [done]
initial: push

states:
  push:
    description: Drive through the box, pushing it east.
    skill: DriveTo
    params: {x: 1.2, y: 0.0, speed: 0.5}
    results: {x: pushed_x}
    timeout: 60
    transitions: {reached: settle, blocked: stuck, link_lost: robot_lost, timeout: stuck}

  settle:
    description: Back off a little, slowly.
    skill: Drive
    params: {v: -0.2, duration: 1.0}
    transitions: {done: home, link_lost: robot_lost}

  home:
    skill: DriveTo
    params: {x: -1.2, y: 0.0, speed: 0.6}
    timeout: 60
    transitions: {reached: done, blocked: stuck, link_lost: robot_lost, timeout: stuck}
