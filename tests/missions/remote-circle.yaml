# Drives in a circle for a minute: long enough to pause, resume, e-stop,
# abort, or lose the robot mid-skill.
version: 1
name: circle
outcomes: [done, robot_lost]
success: [done]
initial: circle
states:
  circle:
    skill: Drive
    params: {v: 0.3, w: 0.6, duration: 60}
    transitions: {done: done, link_lost: robot_lost}
