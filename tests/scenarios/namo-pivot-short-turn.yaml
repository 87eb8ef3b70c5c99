# A desk on one locked wheel (its south-west one) fills a doorway (office
# 061 of `sim offices --seed 0`), a cart on fixed wheels beside it. Its
# first pull turns it only a little about the wheel, and the fit, from
# that short a turn, puts the rotational friction just over the threshold:
# static, but about a joint at the wheel's place. After room is made (the
# cart pulled away), the desk is probed turning about that joint, with a
# heavy table's forces; the turn opens the door and teaches the planner
# it is a fixed point.
name: namo-pivot-short-turn
description: "A pivot learned static from a turn too short to tell, probed turning about its fitted joint."
room: {width: 8.41, height: 5.98}
walls:
  - {at: [0.0, -1.625], size: [0.1, 2.730]}
  - {at: [0.0, 2.065], size: [0.1, 1.850]}
robot: {start: [-3.41, -0.83, 0.6], wrist_noise: 3.44}
goal: [3.41, -1.66]
tables:
  - name: desk1
    size: [0.75, 1.55]
    mass: 38.78
    pose: [-0.5, 0.34, 0.0000]
    casters: [free, free, free, locked]
  - name: table2
    size: [0.5, 1]
    mass: 47.6
    pose: [-0.57, 1.67, 0.0000]
    casters: [rolls_x, rolls_x, rolls_x, rolls_x]
