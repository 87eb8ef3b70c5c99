# Succeed when 2 of 3 branches succeed, at once: the third is halted.
# Three "cameras" look for a marker; two sightings are enough.
#
#   cargo run -- run missions/examples/two-of-three.yaml
version: 1
name: two-of-three
description: Three searches in parallel; the second success ends the state.
outcomes: [found, lost]
success: [found]
initial: search
states:
  search:
    concurrent:
      mode: all
      succeed_when: 2
      branches:
        left: {skill: Sleep, params: {seconds: 0.2}}
        right: {skill: Sleep, params: {seconds: 0.4}}
        top: {skill: Sleep, params: {seconds: 5.0}}
      otherwise: failed
    transitions: {succeeded: found, failed: lost}
