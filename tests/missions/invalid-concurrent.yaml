version: 1
name: bad
outcomes: [ok, failed]
success: [ok]
initial: both
states:
  both:
    concurrent:
      mode: all
      branches:
        left: {skill: Noop}
        right: {skill: Noop, transitions: {done: ok}}
      outcome_map:
        done: {left: done, middle: done}
    timeout: -1
    retry: {attempts: 2, on: [exploded]}
    transitions: {done: ok}
# expect: 9:7 `mode: all` needs `otherwise`
# expect: 12:43 a concurrent branch has no transitions
# expect: 14:28 no branch named `middle`
# expect: 15:14 timeout must be a positive number
# expect: 16:31 never ends with `exploded`
