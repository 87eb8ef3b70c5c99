# A counted repeat with its count from the blackboard, and a conditional
# one: `loop: {times: N}` and `loop: {until: CONDITION}`.
#
#   cargo run -- run missions/examples/repeat.yaml --set rounds=5
version: 1
name: repeat
description: Draw `rounds` numbers, then draw until one is above 0.9.
blackboard: {rounds: 3, sum: 0.0, last: 0.0}
outcomes: [done]
success: [done]
initial: rounds
states:
  rounds:
    loop: {times: rounds, index: k, continue_on: [low, high]}
    skill: Random
    results: {value: last}
    on_exit: {any: {sum: "sum + last"}}
    transitions: {done: until_high}
  until_high:
    loop: {until: "last > 0.9", continue_on: [low, high]}
    skill: Random
    results: {value: last}
    transitions: {done: done}
