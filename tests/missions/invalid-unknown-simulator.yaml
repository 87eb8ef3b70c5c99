version: 1
name: bad
simulator: rooom
outcomes: [ok]
success: [ok]
initial: a
states:
  a:
    skill: Noop
    transitions: {done: ok}
# expect: 3:12 unknown simulator world `rooom`
