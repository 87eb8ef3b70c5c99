# A patrol written as a behaviour tree: see docs/mission-format.md,
# "Behaviour-tree nodes". Runs with the example plugin's skills.
version: 1
name: bt-patrol
description: a reactive patrol; each leg retried, each drive raced against a watchdog
blackboard:
  battery: 1.0
  legs: 0
outcomes: [done, failed]
success: [done]
initial: patrol
states:
  patrol:
    reactive_sequence:
      - battery_ok: {condition: "battery >= 0.2"}
      - route:
          sequence:
            - plan: {skill: Echo, params: {goal: dock}, results: {goal: goal}}
            - go:
                retry_until_successful:
                  attempts: 3
                  child:
                    parallel:
                      success_count: 1
                      children:
                        - drive: {skill: Sleep, params: {seconds: 0.2}}
                        - watchdog: {force_failure: {skill: Sleep, params: {seconds: 2.0}}}
            - count: {set: {legs: "legs + 1"}}
            - report: {force_success: {skill: Echo, params: {message: arrived, where: $goal}}}
    transitions: {success: done, failure: failed}
