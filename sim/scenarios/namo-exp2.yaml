# NAMO experiment 2 after Section VI of the seed: an office split by a wall
# with one wide passage, blocked by two tables; the goal is on the far side.
# Exp. 2: both tables free.
# The robot is not told the casters' states.
name: namo-exp2
description: "Exp. 2: both tables free."
room: {width: 8.0, height: 5.0}
walls:
  # The dividing wall at x = 0, with a 2 m passage between y = -1 and y = 1.
  - {at: [0.0, 1.75], size: [0.1, 1.5]}
  - {at: [0.0, -1.75], size: [0.1, 1.5]}
robot: {start: [-3.0, 0.0, 0.0]}
goal: [3.0, 0.0]
tables:
  - name: square
    size: [0.9, 0.9]
    mass: 33
    pose: [0.0, 0.5, 0.0]
    casters: [free, free, free, free]
  - name: rectangular
    # Long axis across the passage's length (x), 0.7 m wide.
    size: [1.4, 0.7]
    mass: 38
    pose: [0.0, -0.55, 0.0]
    casters: [free, free, free, free]
