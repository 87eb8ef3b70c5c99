# A cart on fixed wheels that roll along its x (towards and away from the
# wall) fills a doorway it is too wide to pass through (office 045 of `sim
# offices --seed 0`). Pushed across its wheels it holds (learned static
# from one try); the probe along its wheels has no one-grasp plan: the
# robot, a differential drive, cannot stand behind it (a pivot table is
# there) and can only slide it along the wall-facing axis from the side,
# one arm's reach at a time. It is probed in strokes, learned anisotropic,
# and slid out in strokes.
name: namo-cart-strokes
description: "A cart on fixed wheels that the robot can only slide along its wheels, a stroke at a time."
room: {width: 8.29, height: 5.31}
walls:
  - {at: [0.0, -1.877], size: [0.1, 1.555]}
  - {at: [0.0, 1.317], size: [0.1, 2.675]}
robot: {start: [-3.35, -1.57, 1.45], wrist_noise: 3.27}
goal: [3.35, -1.84]
tables:
  - name: desk1
    size: [0.75, 1.2]
    mass: 32.97
    pose: [-0.56, -0.71, 0.0000]
    casters: [rolls_x, rolls_x, rolls_x, rolls_x]
  - name: table2
    size: [0.7, 1.3]
    mass: 40.7
    pose: [-2.48, -0.72, 1.5708]
    casters: [locked, free, free, free]
