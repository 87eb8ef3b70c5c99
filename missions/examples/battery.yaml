# Abort a drive when the battery drops below 20 %: one `while` on the
# state. Here another branch plays the battery, draining it every 0.2 s;
# the guard is re-checked on each write and halts the drive at once.
#
#   cargo run -- run missions/examples/battery.yaml
version: 1
name: battery
description: Wait (standing in for a drive) while the battery lasts.
blackboard: {battery: 1.0}
outcomes: [arrived, low_battery]
success: [arrived, low_battery]
initial: go
states:
  go:
    concurrent:
      mode: first
      branches:
        drive:
          while: "battery >= 0.2"
          skill: Sleep
          params: {seconds: 30.0, report_every: 0.1}
        battery:
          loop: {times: 20}
          machine:
            outcomes: [drained]
            initial: wait
            states:
              wait: {skill: Sleep, params: {seconds: 0.2}, transitions: {done: drain}}
              drain: {set: {battery: "battery - 0.15"}, transitions: {done: drained}}
    transitions: {done: arrived, while_false: low_battery}
