//! Executor semantics, in-process: nesting and paths, exit before enter,
//! timeout, retry, concurrency, cancellation, pause, panic isolation,
//! seeded reproducibility.

use std::time::{Duration, Instant};

use mission_e2e::{mission, recorded, registry, run};
use mission_runtime::engine::events::{Event, Kind, Memory};
use mission_runtime::engine::executor::Stop;
use serde_json::json;

fn entered(ev: &[Event]) -> Vec<String> {
    ev.iter()
        .filter(|e| e.event == Kind::StateEntered)
        .filter_map(|e| e.state.clone())
        .collect()
}

fn exited<'a>(ev: &'a [Event], state: &str) -> Vec<&'a Event> {
    ev.iter()
        .filter(|e| e.event == Kind::StateExited && e.state.as_deref() == Some(state))
        .collect()
}

const NESTED: &str = r#"
version: 1
name: m
outcomes: [ok]
success: [ok]
initial: outer
states:
  outer:
    machine:
      outcomes: [done]
      initial: inner
      states:
        inner:
          machine:
            outcomes: [done]
            initial: leaf
            states:
              leaf: {skill: Noop, transitions: {done: done}}
          transitions: {done: done}
    transitions: {done: last}
  last: {skill: Noop, transitions: {done: ok}}
"#;

#[test]
fn nested_machines_enter_their_initial_child_and_paths_are_full() {
    let reg = registry();
    let (s, ev) = run(&reg, &mission(&reg, NESTED), 0);
    assert_eq!(s.outcome, "ok");
    assert!(s.success);
    assert_eq!(
        entered(&ev),
        ["m/outer", "m/outer/inner", "m/outer/inner/leaf", "m/last"]
    );
    let leaf = exited(&ev, "m/outer/inner/leaf");
    assert_eq!(leaf[0].next.as_deref(), Some("outcome:done"));
    // Seq is gapless from 0 and the last event is mission_finished.
    for (i, e) in ev.iter().enumerate() {
        assert_eq!(e.seq, i as u64);
    }
    assert_eq!(ev.last().map(|e| e.event), Some(Kind::MissionFinished));
}

#[test]
fn halted_branches_exit_before_the_next_state_is_entered() {
    let reg = registry();
    let m = mission(
        &reg,
        r#"
version: 1
name: m
outcomes: [ok]
success: [ok]
initial: race
states:
  race:
    concurrent:
      mode: first
      branches:
        fast: {skill: Sleep, params: {seconds: 0.05}}
        slow: {skill: Sleep, params: {seconds: 30}}
    transitions: {done: after}
  after: {skill: Noop, transitions: {done: ok}}
"#,
    );
    let t = Instant::now();
    let (s, ev) = run(&reg, &m, 0);
    assert!(t.elapsed() < Duration::from_secs(5), "slow branch was not halted");
    assert_eq!(s.outcome, "ok");
    let slow = exited(&ev, "m/race/slow")[0];
    assert_eq!(slow.halted, Some(true));
    let race = exited(&ev, "m/race")[0];
    let after = ev
        .iter()
        .find(|e| e.event == Kind::StateEntered && e.state.as_deref() == Some("m/after"))
        .expect("after entered");
    assert!(slow.seq < race.seq && race.seq < after.seq);
}

#[test]
fn concurrent_all_waits_for_every_branch_and_maps_outcomes() {
    let reg = registry();
    let m = mission(
        &reg,
        r#"
version: 1
name: m
outcomes: [ok, mixed]
success: [ok]
initial: both
states:
  both:
    concurrent:
      mode: all
      branches:
        a: {skill: Sleep, params: {seconds: 0.05}}
        b: {skill: Fail, params: {message: nope}}
      outcome_map:
        good: {a: done, b: error}
        both_failed: {a: error, b: error}
      otherwise: bad
    transitions: {good: mixed, both_failed: mixed, bad: ok}
"#,
    );
    let (s, ev) = run(&reg, &m, 0);
    assert_eq!(s.outcome, "mixed", "the first matching outcome_map entry decides");
    let a = exited(&ev, "m/both/a")[0];
    assert_eq!(a.outcome.as_deref(), Some("done"), "branch a must run to its end");
    let both = exited(&ev, "m/both")[0];
    assert_eq!(both.outcome.as_deref(), Some("good"));
}

#[test]
fn concurrent_all_falls_back_to_otherwise_when_no_entry_holds() {
    let reg = registry();
    let m = mission(
        &reg,
        r#"
version: 1
name: m
outcomes: [ok, fallback]
success: [ok]
initial: both
states:
  both:
    concurrent:
      mode: all
      branches:
        a: {skill: Noop}
        b: {skill: Random, params: {threshold: 2.0}}
      outcome_map:
        lucky: {a: done, b: high}
      otherwise: unlucky
    transitions: {lucky: ok, unlucky: fallback}
"#,
    );
    let (s, ev) = run(&reg, &m, 0);
    assert_eq!(s.outcome, "fallback");
    let both = exited(&ev, "m/both")[0];
    assert_eq!(both.outcome.as_deref(), Some("unlucky"));
    assert_eq!(
        both.message.as_deref(),
        Some("a: done, b: low"),
        "the message says what each branch did"
    );
}

#[test]
fn timeout_halts_the_state_and_ends_it_with_timeout() {
    let reg = registry();
    let m = mission(
        &reg,
        r#"
version: 1
name: m
outcomes: [ok, late]
success: [ok]
initial: wait
states:
  wait:
    skill: Sleep
    params: {seconds: 30}
    timeout: 0.1
    transitions: {done: ok, timeout: late}
"#,
    );
    let t = Instant::now();
    let (s, ev) = run(&reg, &m, 0);
    assert!(t.elapsed() < Duration::from_secs(5));
    assert_eq!(s.outcome, "late");
    assert_eq!(exited(&ev, "m/wait")[0].outcome.as_deref(), Some("timeout"));
}

#[test]
fn timeout_on_a_nested_machine_halts_its_running_child() {
    let reg = registry();
    let m = mission(
        &reg,
        r#"
version: 1
name: m
outcomes: [ok, late]
success: [ok]
initial: sub
states:
  sub:
    timeout: 0.1
    machine:
      outcomes: [done]
      initial: a
      states:
        a: {skill: Sleep, params: {seconds: 30}, transitions: {done: done}}
    transitions: {done: ok, timeout: late}
"#,
    );
    let (s, ev) = run(&reg, &m, 0);
    assert_eq!(s.outcome, "late");
    assert_eq!(exited(&ev, "m/sub/a")[0].halted, Some(true));
}

#[test]
fn retry_runs_the_state_again_then_follows_the_final_outcome() {
    let reg = registry();
    let m = mission(
        &reg,
        r#"
version: 1
name: m
outcomes: [ok, gave_up]
success: [ok]
initial: flaky
states:
  flaky:
    skill: Fail
    params: {message: try again}
    retry: 2
    transitions: {error: gave_up}
"#,
    );
    let (s, ev) = run(&reg, &m, 0);
    assert_eq!(s.outcome, "gave_up");
    let tries = exited(&ev, "m/flaky");
    assert_eq!(tries.len(), 3);
    assert_eq!(
        tries.iter().map(|e| e.attempt.unwrap_or(99)).collect::<Vec<_>>(),
        [0, 1, 2]
    );
    assert!(tries[0].next.as_deref().unwrap_or("").contains("retry 1 of 2"));
    assert_eq!(tries[2].message.as_deref(), Some("try again"));
}

#[test]
fn a_panicking_skill_fails_its_state_and_the_mission_goes_on() {
    let reg = registry();
    let m = mission(
        &reg,
        r#"
version: 1
name: m
outcomes: [ok, failed]
success: [ok]
initial: pair
states:
  pair:
    concurrent:
      mode: all
      branches:
        boom: {skill: Panic, params: {message: kaboom}}
        calm: {skill: Sleep, params: {seconds: 0.05}}
      outcome_map:
        survived: {boom: error, calm: done}
      otherwise: broken
    transitions: {survived: recover, broken: failed}
  recover: {skill: Noop, transitions: {done: ok}}
"#,
    );
    let (s, ev) = run(&reg, &m, 0);
    assert_eq!(s.outcome, "ok");
    let boom = exited(&ev, "m/pair/boom")[0];
    assert_eq!(boom.outcome.as_deref(), Some("error"));
    let msg = boom.message.as_deref().unwrap_or("");
    assert!(msg.contains("panicked") && msg.contains("kaboom"), "{msg}");
}

#[test]
fn an_unhandled_error_ends_the_enclosing_machines_with_error() {
    let reg = registry();
    let m = mission(
        &reg,
        r#"
version: 1
name: m
outcomes: [ok]
success: [ok]
initial: sub
states:
  sub:
    machine:
      outcomes: [done]
      initial: a
      states:
        a: {skill: Fail, params: {message: deep}, transitions: {}}
    transitions: {done: ok}
"#,
    );
    let (s, _) = run(&reg, &m, 0);
    assert_eq!(s.outcome, "error");
    assert!(!s.success);
}

const LONG: &str = r#"
version: 1
name: m
outcomes: [ok]
success: [ok]
initial: a
states:
  a: {skill: Sleep, params: {seconds: 30}, transitions: {done: b}}
  b: {skill: Noop, transitions: {done: ok}}
"#;

fn wait_for(mem: &Memory, what: impl Fn(&[Event]) -> bool) {
    let t = Instant::now();
    while !what(&mem.events()) {
        assert!(t.elapsed() < Duration::from_secs(10), "timed out waiting");
        std::thread::sleep(Duration::from_millis(5));
    }
}

#[test]
fn interrupt_halts_a_long_skill_promptly() {
    let reg = registry();
    let m = mission(&reg, LONG);
    let (exec, mem) = recorded(&reg, &m, 0);
    let h = exec.handle();
    let t = Instant::now();
    std::thread::scope(|s| {
        s.spawn(|| {
            wait_for(&mem, |ev| entered(ev).contains(&"m/a".to_owned()));
            assert_eq!(
                h.active(),
                ["m/a"],
                "the active configuration is the running state's path"
            );
            h.interrupt();
        });
        let summary = exec.run();
        assert_eq!(summary.outcome, "interrupted");
        assert_eq!(summary.stopped, Some(Stop::Interrupted));
    });
    assert!(t.elapsed() < Duration::from_secs(5));
    let ev = mem.events();
    assert_eq!(exited(&ev, "m/a")[0].halted, Some(true));
    assert!(
        !entered(&ev).contains(&"m/b".to_owned()),
        "no state may start after an interrupt"
    );
}

#[test]
fn abort_ends_the_mission_with_aborted_and_journals_the_sender() {
    let reg = registry();
    let m = mission(&reg, LONG);
    let (exec, mem) = recorded(&reg, &m, 0);
    let h = exec.handle();
    std::thread::scope(|s| {
        s.spawn(|| {
            wait_for(&mem, |ev| entered(ev).len() == 1);
            h.abort("operator-1");
        });
        assert_eq!(exec.run().outcome, "aborted");
    });
    let ev = mem.events();
    let cmd = ev.iter().find(|e| e.event == Kind::Command).expect("command event");
    assert_eq!(cmd.from.as_deref(), Some("operator-1"));
}

#[test]
fn pause_holds_the_next_transition_until_resume() {
    let reg = registry();
    let m = mission(
        &reg,
        r#"
version: 1
name: m
outcomes: [ok]
success: [ok]
initial: a
states:
  a: {skill: Sleep, params: {seconds: 0.1}, transitions: {done: b}}
  b: {skill: Noop, transitions: {done: ok}}
"#,
    );
    let (exec, mem) = recorded(&reg, &m, 0);
    let h = exec.handle();
    std::thread::scope(|s| {
        s.spawn(|| {
            wait_for(&mem, |ev| entered(ev).len() == 1);
            h.pause("test");
            wait_for(&mem, |ev| !exited(ev, "m/a").is_empty());
            // Paused: b must not start.
            std::thread::sleep(Duration::from_millis(150));
            assert!(
                !entered(&mem.events()).contains(&"m/b".to_owned()),
                "b started while paused"
            );
            h.resume("test");
        });
        assert_eq!(exec.run().outcome, "ok");
    });
    let kinds: Vec<Kind> = mem.events().iter().map(|e| e.event).collect();
    assert!(kinds.contains(&Kind::Paused) && kinds.contains(&Kind::Resumed));
}

#[test]
fn blackboard_references_and_results_flow_between_states() {
    let reg = registry();
    let m = mission(
        &reg,
        r#"
version: 1
name: m
blackboard: {goal: {x: 1.5, y: -2}}
outcomes: [ok]
success: [ok]
initial: roll
states:
  roll:
    skill: Random
    params: {min: 10, max: 20}
    results: {value: drawn}
    transitions: {low: copy, high: copy}
  copy:
    skill: Echo
    params: {x: $goal.x, n: $drawn, both: [$goal, "$$literal"]}
    results: {x: gx, n: n2, both: both}
    transitions: {done: ok}
"#,
    );
    let (s, _) = run(&reg, &m, 3);
    assert_eq!(s.blackboard["gx"], json!(1.5));
    assert_eq!(s.blackboard["n2"], s.blackboard["drawn"]);
    let d = s.blackboard["drawn"].as_f64().expect("number");
    assert!((10.0..20.0).contains(&d));
    assert_eq!(s.blackboard["both"], json!([{"x": 1.5, "y": -2}, "$literal"]));
}

#[test]
fn the_same_seed_gives_the_same_run() {
    let reg = registry();
    let m = mission(
        &reg,
        r#"
version: 1
name: m
outcomes: [ok]
success: [ok]
initial: a
states:
  a: {skill: Random, results: {value: a}, transitions: {low: b, high: b}}
  b: {skill: Random, results: {value: b}, transitions: {low: ok, high: ok}}
"#,
    );
    let (x, _) = run(&reg, &m, 42);
    let (y, _) = run(&reg, &m, 42);
    let (z, _) = run(&reg, &m, 43);
    assert_eq!(x.blackboard, y.blackboard);
    assert_ne!(x.blackboard, z.blackboard);
    assert_ne!(x.blackboard["a"], x.blackboard["b"], "states get different streams");
}
