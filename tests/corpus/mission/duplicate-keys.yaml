version: 1
name: dup
name: dup2
outcomes: [ok]
success: [ok]
initial: go
states:
  go: {skill: Noop, transitions: {done: ok}}
  go: {skill: Noop, transitions: {done: ok}}
