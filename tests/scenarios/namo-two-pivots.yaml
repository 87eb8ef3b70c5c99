# Two desks, each on one locked wheel on its west side, fill a 1.87 m
# doorway together (office 032 of `sim offices --seed 0`). Neither opens
# the door by itself: the north desk turned about its wheel meets a wall
# or the south one, and the south one's turn needs the room the north one
# stands in. The north desk is turned out of the south one's way first
# (making room among the blockers), then the south one, probed turning
# about the wheel its first pull placed, opens the door.
name: namo-two-pivots
description: "Two pivots filling one doorway, turned in turn."
room: {width: 8.68, height: 4.55}
walls:
  - {at: [0.0, -1.620], size: [0.1, 1.310]}
  - {at: [0.0, 1.590], size: [0.1, 1.370]}
robot: {start: [-3.54, 1.43, -0.64], wrist_noise: 1.35}
goal: [3.54, -0.51]
tables:
  - name: desk1
    size: [0.6, 1]
    mass: 42.19
    pose: [-0.4, 0.34, 0.0000]
    casters: [free, free, locked, free]
  - name: table2
    size: [0.6, 1.1]
    mass: 48.21
    pose: [-0.39, -0.73, 0.0000]
    casters: [free, free, free, locked]
