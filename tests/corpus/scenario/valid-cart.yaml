# A cart on fixed wheels (rolls_y: along its y, which runs along the wall)
# standing across a 1.2 m door: it cannot be pulled away from the door,
# only rolled along the wall. The anisotropic class of Section V-B in a
# mission: the robot is not told the wheels.
name: namo-cart
description: "A cart on fixed wheels across a 1.2 m door; it rolls only along the wall."
room: {width: 8.0, height: 5.0}
walls:
  # The dividing wall at x = 0, a 1.2 m door between y = -0.6 and y = 0.6.
  - {at: [0.0, 1.55], size: [0.1, 1.9]}
  - {at: [0.0, -1.55], size: [0.1, 1.9]}
robot: {start: [-3.0, 0.0, 0.0]}
goal: [3.0, 0.0]
tables:
  - name: cart
    size: [0.6, 1.4]
    mass: 40
    pose: [-0.43, 0.05, 0.0]
    casters: [rolls_y, rolls_y, rolls_y, rolls_y]
