name: x
room: [0, 0, 10
boxes:
  - {x: 1
