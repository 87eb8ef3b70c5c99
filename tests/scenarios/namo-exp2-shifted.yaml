# Exp. 2 with the doorway and its tables moved by (0.7, 0.35) m, and the
# robot and the goal elsewhere.
# NAMO experiment 2 after Section VI of the seed: an office split by a wall
# with one wide passage, blocked by two tables; the goal is on the far side.
# Exp. 2: both tables free.
# The robot is not told the casters' states.
name: namo-exp2-shifted
description: "Exp. 2: both tables free."
room: {width: 8.0, height: 5.0}
walls:
  # The dividing wall at x = 0.7, with a 2 m passage between y = -0.65 and y = 1.35.
  - {at: [0.7, 1.925], size: [0.1, 1.15]}
  - {at: [0.7, -1.575], size: [0.1, 1.85]}
robot: {start: [-3.2, -1.6, 0.8]}
goal: [3.3, 1.8]
tables:
  # Both tables stand in the doorway's mouth on the robot's side, 2 cm
  # apart: the square one in its north half, the rectangular one (long
  # axis north-south, across the doorway) in its south half.
  - name: square
    size: [0.9, 0.9]
    mass: 33
    pose: [0.15, 0.92, 0.0]
    casters: [free, free, free, free]
  - name: rectangular
    size: [0.7, 1.4]
    mass: 38
    pose: [0.25, -0.25, 0.0]
    casters: [free, free, free, free]
