version: 1
name: tabs
states:
	go:
		skill: Noop
