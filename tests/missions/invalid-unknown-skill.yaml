version: 1
name: bad
outcomes: [ok]
success: [ok]
initial: a
states:
  a:
    skill: Slep
    params: {seconds: 1}
    transitions: {done: ok}
# expect: 8:12 unknown skill `Slep`
