version: 1
name: alias
outcomes: [ok]
success: [ok]
initial: go
states:
  go: *nowhere
