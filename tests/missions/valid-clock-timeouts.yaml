# The mission's clock (tests/clock.rs): run in lockstep (robot time, many
# times faster than real time) and against a real-time `sim serve room`,
# the same timeouts fire: `short` and `nap` end by themselves within
# theirs, `long`'s fires first.
version: 1
name: clock
description: Two drives and a nap, each under a timeout.
simulator: room

outcomes: [done, late, robot_lost]
success: [done]
initial: short

states:
  short:
    description: Turns for 1 s of robot time, well within its 2 s timeout.
    skill: Drive
    params: {w: 0.3, duration: 1.0}
    timeout: 2
    transitions: {done: nap, link_lost: robot_lost, timeout: late}

  nap:
    description: Sleeps 0.5 s on the mission's clock, within its 1.5 s timeout.
    skill: Sleep
    params: {seconds: 0.5}
    timeout: 1.5
    transitions: {done: long, timeout: late}

  long:
    description: Would turn for 3 s; its 1.5 s timeout fires first.
    skill: Drive
    params: {w: -0.3, duration: 3.0}
    timeout: 1.5
    transitions: {done: late, link_lost: robot_lost, timeout: done}
