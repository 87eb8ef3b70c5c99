# A long table across a 1.2 m door, turning about a locked wheel at its
# north-east corner (one of four scenes, one per corner: the fixed-point class
# wherever the joint lies). The robot starts west of the door and is not
# told the casters.
name: namo-pivot-ne
description: "A long table across a 1.2 m door, one wheel locked at its north-east corner."
room: {width: 8.0, height: 5.0}
walls:
  # The dividing wall at x = 0, a 1.2 m door between y = -0.6 and y = 0.6.
  - {at: [0.0, 1.55], size: [0.1, 1.9]}
  - {at: [0.0, -1.55], size: [0.1, 1.9]}
robot: {start: [-3.0, 0.0, 0.0]}
goal: [3.0, 0.0]
tables:
  # 5 cm from the wall, covering the whole door.
  - name: long
    size: [0.7, 1.4]
    mass: 38
    pose: [-0.45, 0.0, 0.0]
    casters: [locked, free, free, free]   # corners +x+y, +x-y, -x+y, -x-y
