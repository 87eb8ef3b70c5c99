version: 1
name: bad
outcomes: [ok]
success: [ok]
initial: a
states:
  a:
    skill: Noop
    timout: 3
    transitions: {done: ok}
# expect: 9:5 unknown field `timout`
