# A desk on one locked wheel (its north-west one) fills a doorway (office
# 162 of `sim offices --seed 0`); turning it about the wheel away from the
# wall would swing its far end into a free square table 0.8 m behind it,
# which separates nothing, so neither the NAMO-MDP nor the 30 cm rule for
# making room would move it. NamoPlan finds the square table in the
# desk's own way out, moves it out of that sweep, and the desk is turned.
name: namo-pivot-sweep
description: "A pivoting desk whose way out runs into a free table; the table is moved out of the sweep first."
room: {width: 8.23, height: 4.89}
walls:
  - {at: [0.0, -1.592], size: [0.1, 1.705]}
  - {at: [0.0, 1.412], size: [0.1, 2.065]}
robot: {start: [-3.32, -0.16, 0.64], wrist_noise: 3}
goal: [3.32, -0.39]
tables:
  - name: desk1
    size: [0.7, 1.55]
    mass: 30.73
    pose: [-0.53, -0.32, 0.0000]
    casters: [free, free, locked, free]
  - name: table2
    size: [1, 1]
    mass: 39.54
    pose: [-2.16, 0.08, 1.5708]
    casters: [free, free, free, free]
