version: 2
name: bad
outcomes: [ok]
success: [ok, great]
initial: a
states:
  a: {skill: Noop, transitions: {done: ok}}
# expect: 1:10 unsupported mission format version 2
# expect: 4:15 `great` is not an outcome of the mission
