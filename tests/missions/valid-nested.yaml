# Three levels of nesting, anchors with merge keys, retry and timeout.
version: 1
name: nested
templates:
  quick: &quick {skill: Sleep, params: {seconds: 0.01}}
blackboard:
  n: 1
outcomes: [done, failed]
success: [done]
initial: level1
states:
  level1:
    machine:
      outcomes: [ok]
      initial: level2
      states:
        level2:
          machine:
            outcomes: [ok]
            initial: leaf
            states:
              leaf:
                <<: *quick
                timeout: 1.0
                retry: {attempts: 1, on: [timeout]}
                transitions: {done: ok, timeout: ok}
          transitions: {ok: ok}
    transitions: {ok: copy}
  copy:
    skill: Echo
    params: {n: $n, literal: "$$n"}
    results: {n: n_copy, literal: text}
    transitions: {done: done, error: failed}
