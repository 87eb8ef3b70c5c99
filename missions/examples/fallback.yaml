# A fallback chain with retries, as a behaviour tree: try the door (three
# attempts), else the window, else give up; `Random` stands in for the
# attempts (`high` is a success).
#
#   cargo run -- run missions/examples/fallback.yaml
version: 1
name: fallback
description: Door, then window, each retried; the first that works ends it.
outcomes: [inside, outside]
success: [inside, outside]
initial: enter
states:
  enter:
    fallback:
      - door:
          retry_until_successful:
            attempts: 3
            success: [high]          # `low` is a failed attempt
            child: {skill: Random, params: {threshold: 0.9}}
      - window:
          retry_until_successful:
            attempts: 3
            success: [high]
            child: {skill: Random, params: {threshold: 0.3}}
    transitions: {success: inside, failure: outside}
