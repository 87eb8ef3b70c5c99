version: 1
name: indent
  outcomes: [ok]
 success: [ok]
initial: go
states:
  go: {skill: Noop, transitions: {done: ok}}
