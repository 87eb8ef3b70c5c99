version: 1
name: bad
outcomes: [ok]
success: [ok]
initial: a
states:
  a:
    skill: Noop
    retry: {attempts: 2, often: 3}
    transitions: {done: b}
  b:
    skill: Noop
    retry: {attempts: -1, on: [done, 7]}
    transitions: {done: c}
  c:
    skill: Noop
    retry: sometimes
    transitions: {done: ok}
# expect: 9:26 unknown key `often` in retry
# expect: 13:23 retry attempts must be a whole number from 0 to 1000
# expect: 13:38 expected an outcome name, found an integer
# expect: 17:12 retry must be a number of attempts
