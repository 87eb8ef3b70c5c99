version: 1
name: bad
blackboard:
  label: fast
outcomes: [ok]
success: [ok]
initial: a
states:
  a:
    skill: Sleep
    params: {seconds: $label}
    transitions: {done: b}
  b:
    skill: Random
    params: {min: $lo, max: 2}
    results: {value: lo, colour: shade}
    transitions: {low: ok, high: ok}
# expect: 11:23 `$label` has the wrong type: expected a number
# expect: 16:26 skill `Random` returns no result `colour`
