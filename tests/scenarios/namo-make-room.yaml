# A doorway two carts block together (office 006 of `sim offices --seed
# 0`): the heavy one (72 kg) stands against the room's north wall and rolls
# only along the wall, the light one below it rolls the same way. The heavy
# cart cannot be pulled away from the door and has no room to roll; the
# light one separates nothing, so the NAMO-MDP alone never moves it.
# NamoPlan makes room by pulling it away, then rolls the heavy cart along
# the wall out of the door.
name: namo-make-room
description: "Two carts on fixed wheels block a door together; the light one must move first."
room: {width: 7.63, height: 5.22}
walls:
  - {at: [0.0, -1.327], size: [0.1, 2.565]}
  - {at: [0.0, 2.147], size: [0.1, 0.925]}
robot: {start: [-3.01, -0.7, -0.43], wrist_noise: 4.72}
goal: [3.01, -0.57]
tables:
  - name: desk1
    size: [0.65, 1.6]
    mass: 72.2
    pose: [-0.43, 1.5, 0.0000]
    casters: [rolls_y, rolls_y, rolls_y, rolls_y]
  - name: table2
    size: [0.65, 1.35]
    mass: 28.56
    pose: [-0.47, 0.01, 0.0000]
    casters: [rolls_y, rolls_y, rolls_y, rolls_y]
