# A tour of the mission format, built from the example plugin's skills.
# Run it:  cargo run -- run missions/demo.yaml
version: 1
name: demo
description: Pick a waypoint, drive there and report, with a retry and a timeout.

templates:
  # Anything under `templates` is ignored by the runtime: a place for anchors.
  patient: &patient
    timeout: 2.0
    retry: 1

blackboard:
  speed: 0.5
  waypoint: {x: 1.0, y: 2.0}

outcomes: [succeeded, failed]
success: [succeeded]
initial: choose

states:
  choose:
    skill: Random
    params: {min: 0.0, max: 1.0, threshold: 0.5}
    results: {value: luck}
    transitions: {low: drive, high: drive}

  drive:
    description: Drive to the waypoint while watching the battery.
    machine:
      outcomes: [arrived, stuck]
      initial: plan
      states:
        plan:
          skill: Echo
          params: {target: $waypoint, speed: $speed}
          results: {target: goal}
          transitions: {done: move}
        move:
          <<: *patient
          concurrent:
            mode: first
            branches:
              go:
                skill: Sleep
                params: {seconds: 0.6, report_every: 0.2}
              watchdog:
                skill: Sleep
                params: {seconds: 5.0}
          transitions: {done: arrived, timeout: stuck}
    transitions: {arrived: report, stuck: failed}

  report:
    concurrent:
      mode: all
      branches:
        log:
          skill: Echo
          params: {message: "arrived at goal", where: $goal}
        pause:
          skill: Sleep
          params: {seconds: 0.1}
      outcome_map:
        done: {log: done, pause: done}
      otherwise: failed
    transitions: {done: succeeded, failed: failed}
