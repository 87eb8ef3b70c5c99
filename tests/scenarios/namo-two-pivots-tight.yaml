# Two desks, each on one locked wheel at its north-west corner, fill a
# 1.75 m doorway together, a braked table in the second doorway (office
# 022 of `sim offices --seed 0`). The south desk turned 90 degrees about
# its wheel leaves a gap 1.5 cm narrower than the robot's footprint with
# its clearance, and past 90 it meets the north desk; the north desk
# turned about its wheel meets a wall or the south one. The north desk is
# turned out of the way the south one turns through (it can get 2 cm
# clear of that sweep, not 10), then the south one turns past 90 degrees
# and opens the door.
name: namo-two-pivots-tight
description: "Two pivots filling one doorway, the room between them 2 cm."
room: {width: 8.89, height: 6.6}
walls:
  - {at: [0.0, -2.717], size: [0.1, 1.165]}
  - {at: [0.0, 0.390], size: [0.1, 1.550]}
  - {at: [0.0, 2.808], size: [0.1, 0.985]}
robot: {start: [-3.65, 0.76, 0.35], wrist_noise: 4.15}
goal: [3.65, -2.42]
tables:
  - name: desk1
    size: [0.75, 1.25]
    mass: 26.65
    pose: [-0.53, -0.74, 0.0000]
    casters: [free, free, locked, free]
  - name: table2
    size: [0.55, 1.05]
    mass: 51.02
    pose: [-0.43, -1.91, 0.0000]
    casters: [free, free, locked, free]
  - name: table3
    size: [0.6, 1.05]
    mass: 31.46
    pose: [-0.43, 1.89, 0.0000]
    casters: [locked, free, locked, free]
