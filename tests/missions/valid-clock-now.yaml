# `now` in expressions reads the mission clock: robot time in a lockstep
# run (tests/language.rs).
version: 1
name: clock-now
simulator: room
outcomes: [ok]
success: [ok]
initial: mark
states:
  mark: {set: {t0: now}, transitions: {done: nap}}
  nap: {skill: Sleep, params: {seconds: 3.0}, transitions: {done: measure}}
  measure: {set: {dt: "now - t0"}, transitions: {done: ok}}
