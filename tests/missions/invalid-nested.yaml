version: 1
name: bad
outcomes: [ok, failed]
success: [ok]
initial: outer
states:
  outer:
    machine:
      outcomes: [done]
      initial: first
      states:
        first:
          skill: Sleep
          transitions: {done: done}
        orphan:
          skill: Noop
          transitions: {done: done}
    transitions: {done: ok, finished: failed}
# expect: 13:18 missing parameter for skill `Sleep`: `seconds`
# expect: 15:9 state `orphan` can never be reached
# expect: 18:29 never ends with outcome `finished`
