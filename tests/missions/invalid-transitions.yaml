version: 1
name: bad
outcomes: [ok, failed]
success: [ok]
initial: a
states:
  a:
    skill: Echo
    params: {x: $nowhere}
    transitions: {done: c, oops: ok}
# expect: 9:17 blackboard entry `nowhere` is read here
# expect: 10:25 transition to `c`, which is neither a state nor an outcome
# expect: 10:28 never ends with outcome `oops`
