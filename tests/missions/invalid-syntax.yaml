version: 1
name: bad
outcomes: [ok
success: [ok]
initial: a
states:
  a: {skill: Noop, transitions: {done: ok}}
# expect: 4:8 
