version: 1
name: bad
outcomes: [ok]
success: [ok]
initial: a
states:
  a:
    skill: Sleep
    params: {seconds: soon, report_evry: 1}
    transitions: {done: ok}
  b:
    skill: Random
    params: {min: 1}
    transitions: {low: ok}
# expect: 9:23 expected a number, found string `soon`
# expect: 9:29 skill `Sleep` has no parameter `report_evry`
# expect: 11:3 state `b` can never be reached
# expect: 14:18 has no transition for `high`
