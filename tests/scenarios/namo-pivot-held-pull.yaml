# A heavy desk on one locked wheel (its north-east one in the file's
# order, +x-y) fills a doorway (office 133 of `sim offices --seed 0`), a
# cart on fixed wheels west of it. Pulled straight, by stiff arms, the
# desk turns only a few milliradians about the wheel before the arms'
# lateral stiffness and the free casters stop it: too little to fit
# (static), enough to place the point it turned about. The cart stands in
# the way the desk would turn out, so it is moved first (and learned
# anisotropic on the way); then the desk is probed turning about that
# point, the turn opens the door, and it is learned a fixed point.
name: namo-pivot-held-pull
description: "A heavy pivot held by a straight pull, placed by its small turn, turned once room is made."
room: {width: 8.66, height: 5.38}
walls:
  - {at: [0.0, -2.268], size: [0.1, 0.845]}
  - {at: [0.0, 1.027], size: [0.1, 3.325]}
robot: {start: [-3.53, -1.77, -0.88], wrist_noise: 3.67}
goal: [3.53, 0.23]
tables:
  - name: desk1
    size: [0.7, 1.2]
    mass: 68.37
    pose: [-0.5, -1.32, 0.0000]
    casters: [free, locked, free, free]
  - name: table2
    size: [0.65, 1.35]
    mass: 20.06
    pose: [-1.98, -1.21, 1.5708]
    casters: [rolls_x, rolls_x, rolls_x, rolls_x]
