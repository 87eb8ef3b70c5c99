version: 1
name: "unterminated
outcomes: [ok
