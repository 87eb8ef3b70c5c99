version: 1
name: ÿþ bad
outcomes: [ok]
