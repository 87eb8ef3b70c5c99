# Two tables on one locked wheel each fill a wide doorway (office 007 of
# `sim offices --seed 0`): the desk pivots on its south-west wheel, the
# table below it on its north-east wheel, against the wall. The table can
# only turn into the desk; the desk can turn away from the wall, but a
# door opener's stance at its far end runs the base into the table below
# before the way opens. No one grasp opens it: the desk is turned in
# strokes, grasped again between them (staged plans).
name: namo-pivot-strokes
description: "A pivoting desk that no single grasp turns out of the doorway; turned in strokes."
room: {width: 8.41, height: 4.75}
walls:
  - {at: [0.0, -1.853], size: [0.1, 1.045]}
  - {at: [0.0, 1.492], size: [0.1, 1.765]}
robot: {start: [-3.41, -0.65, -0.73], wrist_noise: 1.25}
goal: [3.41, -0.31]
tables:
  - name: desk1
    size: [0.6, 1.05]
    mass: 43.06
    pose: [-0.39, 0.08, 0.0000]
    casters: [free, free, free, locked]
  - name: table2
    size: [0.7, 1.35]
    mass: 24.55
    pose: [-0.45, -1.14, 0.0000]
    casters: [locked, free, free, free]
