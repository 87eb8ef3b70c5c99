# Exp. 3 mirrored about the x axis (y -> -y): the same office upside down.
# Casters swap with the mirror: +x+y <-> +x-y, -x+y <-> -x-y.
# NAMO experiment 3 after Section VI of the seed: an office split by a wall
# with one wide passage, blocked by two tables; the goal is on the far side.
# Exp. 3: the square table static, the rectangular one free.
# The robot is not told the casters' states.
name: namo-exp3-mirrored
description: "Exp. 3: the square table static, the rectangular one free."
room: {width: 8.0, height: 5.0}
walls:
  # The dividing wall at x = 0, with a 2 m passage between y = -1 and y = 1
  # (the same as before the mirror).
  - {at: [0.0, -1.75], size: [0.1, 1.5]}
  - {at: [0.0, 1.75], size: [0.1, 1.5]}
robot: {start: [-3.0, 0.0, 0.0]}
goal: [3.0, 0.0]
tables:
  # Both tables stand in the doorway's mouth on the robot's side, 2 cm
  # apart: the square one in its south half, the rectangular one (long
  # axis north-south, across the doorway) in its north half.
  - name: square
    size: [0.9, 0.9]
    mass: 33
    pose: [-0.55, -0.57, 0.0]
    casters: [locked, locked, free, free]
  - name: rectangular
    size: [0.7, 1.4]
    mass: 38
    pose: [-0.45, 0.6, 0.0]
    casters: [free, free, free, free]
