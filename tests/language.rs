//! The mission language, from the journals of real runs: expressions in
//! parameters and references with indices, assignments, choices,
//! conditional transitions, the `while` guard (inline and hosted), entry
//! conditions, `on_exit`, loops over lists and counted or conditional
//! repeats; and the validation of each, located in the file.

use std::path::Path;

use mission_e2e::{assert_errors, has_error, load_errors, mission, registry, run};
use mission_runtime::engine::events::{Event, Kind};
use mission_runtime::plugins::plugin::Isolation;
use serde_json::{Value, json};

fn exits(ev: &[Event]) -> Vec<(String, String)> {
    ev.iter()
        .filter(|e| e.event == Kind::StateExited)
        .map(|e| {
            (
                e.state.clone().unwrap_or_default(),
                e.outcome.clone().unwrap_or_default(),
            )
        })
        .collect()
}

fn sets<'a>(ev: &'a [Event], key: &str) -> Vec<&'a Value> {
    ev.iter()
        .filter(|e| e.event == Kind::BlackboardSet && e.key.as_deref() == Some(key))
        .filter_map(|e| e.value.as_ref())
        .collect()
}

const PATROL: &str = r#"
version: 1
name: patrol
blackboard:
  waypoints: [{x: 1.0, y: 0.0}, {x: 2.0, y: 1.0}, {x: 3.0, y: 0.5}, {x: 0.0, y: 0.0}]
  reached: 0
outcomes: [ok]
success: [ok]
initial: visit
states:
  visit:
    loop: {for_each: waypoints, as: wp, index: i}
    skill: Echo
    params: {x: $wp.x, y: "${wp.y * 2.0}", n: $i}
    results: {x: last_x}
    on_exit: {done: {reached: "reached + 1"}}
    transitions: {done: ok}
"#;

#[test]
fn a_loop_visits_every_waypoint_in_order_with_its_index() {
    let reg = registry();
    let (s, ev) = run(&reg, &mission(&reg, PATROL), 0);
    assert_eq!(s.outcome, "ok", "{:?}", exits(&ev));
    let i: Vec<&Value> = sets(&ev, "i");
    assert_eq!(i, [&json!(0), &json!(1), &json!(2), &json!(3)]);
    let xs: Vec<&Value> = sets(&ev, "last_x");
    assert_eq!(xs, [&json!(1.0), &json!(2.0), &json!(3.0), &json!(0.0)]);
    assert_eq!(sets(&ev, "reached").last(), Some(&&json!(4)));
    // Four runs of the state; the last is journaled with the loop's
    // outcome's next state, the others with the next iteration.
    let visits: Vec<&Event> = ev
        .iter()
        .filter(|e| e.event == Kind::StateExited && e.state.as_deref() == Some("patrol/visit"))
        .collect();
    assert_eq!(visits.len(), 4);
    assert_eq!(visits[0].next.as_deref(), Some("patrol/visit (iteration 1)"));
    assert_eq!(visits[3].next.as_deref(), Some("outcome:ok"));
    assert_eq!(s.blackboard["wp"], json!({"x": 0.0, "y": 0.0}));
}

#[test]
fn assignments_choices_and_conditional_transitions_count_and_branch() {
    let yaml = r#"
version: 1
name: count
blackboard: {n: 0, limit: 3, log: []}
outcomes: [ok, big]
success: [ok]
initial: add
states:
  add:
    set: {n: "n + 1", log: "log + [n]"}
    transitions:
      done:
        - {if: "n < limit", goto: add}
        - {goto: decide}
  decide:
    choice:
      - {if: "n > 10", goto: big}
      - {if: "size(log) == 3 && log[2] == 3", goto: ok}
      - {goto: big}
"#;
    let reg = registry();
    let (s, ev) = run(&reg, &mission(&reg, yaml), 0);
    assert_eq!(s.outcome, "ok", "{:?}", exits(&ev));
    assert_eq!(s.blackboard["n"], json!(3));
    assert_eq!(s.blackboard["log"], json!([1, 2, 3]));
    let adds: Vec<Option<&str>> = ev
        .iter()
        .filter(|e| e.event == Kind::StateExited && e.state.as_deref() == Some("count/add"))
        .map(|e| e.next.as_deref())
        .collect();
    assert_eq!(adds, [Some("count/add"), Some("count/add"), Some("count/decide")]);
}

fn guard_mission(isolation: &str) -> String {
    format!(
        r#"
version: 1
name: guard
isolation: {isolation}
blackboard: {{battery: 1.0}}
outcomes: [ok, low]
success: [ok]
initial: work
states:
  work:
    concurrent:
      mode: all
      branches:
        drive:
          while: "battery >= 0.2"
          skill: Sleep
          params: {{seconds: 20.0, report_every: 0.05}}
        drain:
          machine:
            outcomes: [drained]
            initial: wait
            states:
              wait: {{skill: Sleep, params: {{seconds: 0.3}}, transitions: {{done: drop}}}}
              drop: {{set: {{battery: 0.1}}, transitions: {{done: drained}}}}
      outcome_map:
        low: {{drive: while_false, drain: drained}}
      otherwise: ok
    transitions: {{low: low, ok: ok}}
"#
    )
}

/// A guard that stops holding halts its running skill through the halt
/// path: the skill's exit follows the write at once (well inside the
/// skill's 20 s and its 50 ms feedback period).
fn guard_halts(isolation: Isolation, name: &str) {
    let mut reg = registry();
    let _ = reg.set_isolation(isolation);
    let (s, ev) = run(&reg, &mission(&reg, &guard_mission(name)), 0);
    assert_eq!(s.outcome, "low", "{:?}", exits(&ev));
    let set = ev
        .iter()
        .position(|e| e.event == Kind::BlackboardSet && e.key.as_deref() == Some("battery"))
        .expect("battery written");
    let halted = ev
        .iter()
        .position(|e| e.event == Kind::StateExited && e.state.as_deref() == Some("guard/work/drive"))
        .expect("drive exited");
    assert!(halted > set, "the guarded state ended before the write");
    assert_eq!(ev[halted].outcome.as_deref(), Some("while_false"));
    let msg = ev[halted].message.as_deref().unwrap_or_default();
    assert!(
        msg.contains("battery >= 0.2") && msg.contains("`battery` changed"),
        "{msg}"
    );
    let lag = ev[halted].elapsed - ev[set].elapsed;
    assert!(lag < 0.5, "the guard took {lag} s to halt its skill");
    assert!(ev[halted].elapsed < 5.0, "the run took {} s", ev[halted].elapsed);
}

#[test]
fn a_while_guard_halts_an_inline_skill_when_its_entry_changes() {
    guard_halts(Isolation::Inline, "inline");
}

#[test]
fn a_while_guard_halts_a_hosted_skill_when_its_entry_changes() {
    guard_halts(Isolation::Process, "process");
}

#[test]
fn a_guard_false_at_entry_runs_nothing_and_entry_conditions_end_states() {
    let yaml = r#"
version: 1
name: pre
blackboard: {battery: 0.1, armed: false, tries: 0}
outcomes: [ok, bad]
success: [ok]
initial: g
states:
  g:
    while: "battery > 0.5"
    skill: Fail
    transitions: {while_false: s}
  s:
    skip_if: "!armed"
    skill: Fail
    transitions: {skipped: f}
  f:
    failure_if: "battery < 0.2"
    skill: Noop
    on_exit: {failed: {tries: "tries + 1"}, any: {armed: "true"}}
    transitions: {failed: w, done: bad}
  w:
    success_if: "armed && tries == 1"
    skill: Fail
    transitions: {succeeded: ok}
"#;
    let reg = registry();
    let (s, ev) = run(&reg, &mission(&reg, yaml), 0);
    assert_eq!(s.outcome, "ok", "{:?}", exits(&ev));
    assert_eq!(
        exits(&ev),
        [
            ("pre/g".into(), "while_false".into()),
            ("pre/s".into(), "skipped".into()),
            ("pre/f".into(), "failed".into()),
            ("pre/w".into(), "succeeded".into()),
        ]
    );
    assert_eq!(s.blackboard["tries"], json!(1));
}

#[test]
fn counted_and_conditional_repeats_end_when_they_should() {
    let yaml = r#"
version: 1
name: rep
blackboard: {n: 2, total: 0}
outcomes: [ok]
success: [ok]
initial: times
states:
  times:
    loop: {times: "n + 1", index: k}
    set: {total: "total + k"}
    transitions: {done: until}
  until:
    loop: {until: "total >= 10"}
    set: {total: "total + 4"}
    transitions: {done: ok}
"#;
    let reg = registry();
    let (s, ev) = run(&reg, &mission(&reg, yaml), 0);
    assert_eq!(s.outcome, "ok", "{:?}", exits(&ev));
    // 0 + 1 + 2 = 3, then 7, 11.
    assert_eq!(sets(&ev, "k"), [&json!(0), &json!(1), &json!(2)]);
    assert_eq!(s.blackboard["total"], json!(11));
    let until = ev
        .iter()
        .filter(|e| e.event == Kind::StateExited && e.state.as_deref() == Some("rep/until"))
        .count();
    assert_eq!(until, 2);
}

#[test]
fn a_loop_stops_at_an_outcome_it_does_not_go_on_after() {
    let yaml = r#"
version: 1
name: stop
blackboard: {xs: [0.9, 0.1, 0.8]}
outcomes: [ok, failed]
success: [ok]
initial: each
states:
  each:
    loop: {for_each: xs, as: x, continue_on: [high]}
    skill: Random
    params: {min: $x, max: "${x + 0.01}", threshold: 0.5}
    transitions: {done: ok, low: failed}
"#;
    let reg = registry();
    let (s, ev) = run(&reg, &mission(&reg, yaml), 0);
    assert_eq!(s.outcome, "failed", "{:?}", exits(&ev));
    assert_eq!(sets(&ev, "x"), [&json!(0.9), &json!(0.1)]);
}

#[test]
fn references_read_list_items_by_index() {
    let yaml = r#"
version: 1
name: idx
blackboard: {wps: [{x: 1.5}, {x: 2.5}], rs: [0.25]}
outcomes: [ok]
success: [ok]
initial: e
states:
  e:
    skill: Echo
    params: {a: $wps.1.x, b: "$wps[0].x", c: [$rs.0, "${rs[0] * 2.0}"]}
    results: {a: a, b: b, c: c}
    transitions: {done: ok}
"#;
    let reg = registry();
    let (s, _) = run(&reg, &mission(&reg, yaml), 0);
    assert_eq!(s.blackboard["a"], json!(2.5));
    assert_eq!(s.blackboard["b"], json!(1.5));
    assert_eq!(s.blackboard["c"], json!([0.25, 0.5]));
}

#[test]
fn expressions_are_checked_at_load_with_their_place() {
    let yaml = r#"
version: 1
name: bad
blackboard: {battery: 0.5, n: 3, wp: {x: 1.0}}
outcomes: [ok]
success: [ok]
initial: a
states:
  a:
    while: "batery > 0.2"
    skill: Noop
    transitions: {done: b, while_false: ok}
  b:
    set: {m: "n * 0.5", s: "wp.z + 1.0", t: "n +"}
    transitions: {done: c}
  c:
    choice:
      - {if: "n + 1", goto: ok}
      - {if: "n > 1", goto: ok}
  d:
    loop: {for_each: n}
    skill: Noop
    transitions: {done: ok}
"#;
    let errs = load_errors(yaml);
    assert_errors(
        &errs,
        &[
            ("10:12", "`batery`"),
            ("14:14", "does not mix int and double"),
            ("14:28", "no field `z`"),
            ("14:45", "`n +` is not an expression: syntax error at column 4"),
            ("18:14", "`n + 1` is an int here, but true or false is needed"),
            ("18:7", "no entry without `if`"),
            ("21:22", "`n` is an int here, but a list is needed"),
            ("20:3", "never be reached"),
        ],
    );
}

#[test]
fn the_validation_holes_are_located_errors() {
    let yaml = r#"
version: 1
name: holes
blackboard: {wp: {w1: {x: 1.0, y: 2.0}}, r: 0.5}
outcomes: [ok]
success: [ok]
initial: a
states:
  a:
    skill: Echo
    params: {list: [$r_4], z: $wp.w1.z}
    transitions: {done: b}
  b:
    skill: Sleep
    params: {seconds: $wp.w1}
    transitions: {done: c}
  c:
    loop: {times: 2}
    skill: Random
    transitions: {low: ok, high: ok, done: ok}
"#;
    let errs = load_errors(yaml);
    assert!(has_error(&errs, "11:21", "`r_4`"), "{errs:#?}");
    assert!(
        has_error(
            &errs,
            "11:31",
            "`$wp.w1.z` has no value: it has no field `z` (its fields: `x`, `y`)"
        ),
        "{errs:#?}"
    );
    assert!(
        has_error(
            &errs,
            "15:23",
            "`$wp.w1` has the wrong type: expected a number, found object"
        ),
        "{errs:#?}"
    );
    assert!(
        has_error(&errs, "18:11", "say after which outcomes the loop goes on"),
        "{errs:#?}"
    );
    assert_eq!(errs.len(), 4, "{errs:#?}");
}

#[test]
fn feedback_reaches_the_blackboard_as_it_arrives_and_a_guard_watches_it() {
    let yaml = r#"
version: 1
name: live
blackboard: {elapsed: 0.0}
outcomes: [ok, stopped]
success: [stopped]
initial: wait
states:
  wait:
    while: "elapsed < 0.3"
    skill: Sleep
    params: {seconds: 10.0, report_every: 0.05}
    feedback: {elapsed: elapsed}
    transitions: {done: ok, while_false: stopped}
"#;
    for isolation in [Isolation::Inline, Isolation::Process] {
        let mut reg = registry();
        let _ = reg.set_isolation(isolation);
        let (s, ev) = run(&reg, &mission(&reg, yaml), 0);
        assert_eq!(s.outcome, "stopped", "{isolation:?}: {:?}", exits(&ev));
        let written: Vec<f64> = sets(&ev, "elapsed").iter().filter_map(|v| v.as_f64()).collect();
        assert!(written.len() >= 6, "{isolation:?}: {written:?}");
        assert!(written.windows(2).all(|w| w[0] < w[1]), "{written:?}");
        // Halted at the first value at or past 0.3 s, not at the end.
        assert!(
            *written.last().unwrap() >= 0.3 && *written.last().unwrap() < 0.4,
            "{written:?}"
        );
        assert!(s.blackboard["elapsed"].as_f64().unwrap() < 1.0);
    }
}

#[test]
fn feedback_fields_are_checked_against_the_declared_feedback() {
    let yaml = r#"
version: 1
name: fb
outcomes: [ok]
success: [ok]
initial: a
states:
  a:
    skill: Sleep
    params: {seconds: 0.1}
    feedback: {elapsd: e}
    transitions: {done: b}
  b:
    skill: Noop
    feedback: {x: y}
    transitions: {done: ok}
"#;
    let errs = load_errors(yaml);
    assert!(
        has_error(&errs, "11:16", "skill `Sleep` reports no feedback `elapsd`"),
        "{errs:#?}"
    );
    assert!(
        has_error(&errs, "15:16", "skill `Noop` reports no feedback `x`"),
        "{errs:#?}"
    );
}

fn load_at(dir: &Path, name: &str) -> Result<mission_runtime::model::mission::Mission, String> {
    let reg = registry();
    mission_runtime::model::mission::load_file(&dir.join(name), Some(&reg))
        .map(|l| l.mission)
        .map_err(|r| r.to_string())
}

#[test]
fn a_machine_with_inputs_and_outputs_keeps_its_entries_to_itself() {
    let yaml = r#"
version: 1
name: scoped
blackboard: {tmp: outer, total: 10}
outcomes: [ok]
success: [ok]
initial: sum
states:
  sum:
    inputs: {start: $total}
    outputs: {result: total}
    machine:
      inputs: {start: 0, step: 5}
      outputs: [result]
      blackboard: {tmp: inner}
      outcomes: [done]
      initial: add
      states:
        add: {set: {result: "start + step", tmp: "'changed'"}, transitions: {done: done}}
    transitions: {done: ok}
"#;
    let reg = registry();
    let (s, ev) = run(&reg, &mission(&reg, yaml), 0);
    assert_eq!(s.outcome, "ok", "{:?}", exits(&ev));
    assert_eq!(s.blackboard["total"], json!(15));
    assert_eq!(s.blackboard["tmp"], json!("outer"), "a local entry leaked out");
    assert_eq!(s.blackboard["scoped/sum:tmp"], json!("changed"));
}

#[test]
fn an_included_file_runs_with_its_inputs_and_its_entries_stay_local() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::create_dir(dir.path().join("lib")).unwrap();
    std::fs::write(
        dir.path().join("lib/count.yaml"),
        r#"
version: 1
name: count
inputs: {items: ~, step: 1}
outputs: [n]
blackboard: {n: 0, scratch: 0}
outcomes: [done]
success: [done]
initial: each
states:
  each:
    loop: {for_each: items, as: item}
    set: {n: "n + step", scratch: item}
    transitions: {done: done}
"#,
    )
    .unwrap();
    std::fs::write(
        dir.path().join("main.yaml"),
        r#"
version: 1
name: main
blackboard: {route: [a, b, c, d], scratch: keep, n: -1}
outcomes: [ok]
success: [ok]
initial: twice
states:
  twice:
    include: lib/count.yaml
    inputs: {items: $route, step: 2}
    outputs: {n: visited}
    transitions: {done: ok}
"#,
    )
    .unwrap();
    let m = load_at(dir.path(), "main.yaml").unwrap();
    let reg = registry();
    let (s, ev) = run(&reg, &m, 0);
    assert_eq!(s.outcome, "ok", "{:?}", exits(&ev));
    assert_eq!(s.blackboard["visited"], json!(8));
    assert_eq!(s.blackboard["scratch"], json!("keep"), "a local entry leaked out");
    assert_eq!(
        s.blackboard["n"],
        json!(-1),
        "an output went to its own name, not where it was mapped"
    );
    assert!(exits(&ev).iter().any(|(p, _)| p == "main/twice/each"));
}

#[test]
fn include_errors_are_located_in_the_included_file_and_cycles_refused() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("bad.yaml"),
        "version: 1\nname: bad\noutcomes: [done]\nsuccess: [done]\ninitial: a\nstates:\n  a: {skill: Slep, transitions: {done: done}}\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("a.yaml"),
        "version: 1\nname: a\noutcomes: [ok]\nsuccess: [ok]\ninitial: x\nstates:\n  x: {include: b.yaml, transitions: {done: ok}}\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("b.yaml"),
        "version: 1\nname: b\noutcomes: [done]\nsuccess: [done]\ninitial: y\nstates:\n  y: {include: a.yaml, transitions: {ok: done}}\n",
    )
    .unwrap();
    std::fs::write(
        dir.path().join("main.yaml"),
        "version: 1\nname: main\noutcomes: [ok]\nsuccess: [ok]\ninitial: s\nstates:\n  s:\n    include: bad.yaml\n    inputs: {nope: 1}\n    transitions: {done: ok}\n",
    )
    .unwrap();
    let e = load_at(dir.path(), "main.yaml").unwrap_err();
    assert!(e.contains("main.yaml:8:14: error: the included file"), "{e}");
    assert!(e.contains("bad.yaml:7:14: error: unknown skill `Slep`"), "{e}");
    assert!(
        e.contains("main.yaml:9:14: error: the machine has no input `nope`"),
        "{e}"
    );
    let e = load_at(dir.path(), "a.yaml").unwrap_err();
    assert!(e.contains("include cycle"), "{e}");
}

/// Runs a shipped example with `mission run` and returns its exit code and
/// its last line.
fn run_example(file: &str, extra: &[&str]) -> (i32, String, String) {
    let dir = tempfile::tempdir().unwrap();
    let journal = dir.path().join("j.jsonl");
    let listen = format!("tcp/127.0.0.1:{}", mission_e2e::free_port());
    let mut args = vec!["run", file, "--seed", "1", "--listen", &listen, "--journal"];
    let j = journal.to_string_lossy().into_owned();
    args.push(&j);
    args.extend_from_slice(extra);
    let out = mission_e2e::mission_out(&args);
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let text = format!("{stdout}{}", String::from_utf8_lossy(&out.stderr));
    let last = stdout
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or_default()
        .to_owned();
    (out.status.code().unwrap_or(-1), last, text)
}

#[test]
fn the_shipped_examples_run_to_the_outcome_they_describe() {
    for (file, want) in [
        ("missions/examples/count.yaml", "count: enough (success)"),
        ("missions/examples/repeat.yaml", "repeat: done"),
        ("missions/examples/battery.yaml", "battery: low_battery"),
        ("missions/examples/patrol.yaml", "patrol: low_battery"),
        ("missions/examples/reuse.yaml", "reuse: done"),
        ("missions/lib/visit.yaml", "visit: done"),
        ("missions/examples/two-of-three.yaml", "two-of-three: found"),
        ("missions/examples/fallback.yaml", "fallback: inside"),
        ("missions/examples/bt-patrol.yaml", "bt-patrol: done"),
    ] {
        let (code, last, text) = run_example(file, &[]);
        assert!(last.contains(want), "{file}: {last}\n{text}");
        assert_eq!(code, 0, "{file} exited {code}:\n{text}");
    }
}

#[test]
fn a_result_kept_but_not_returned_fails_its_state_instead_of_writing_nothing() {
    let yaml = r#"
version: 1
name: res
outcomes: [ok, failed]
success: [ok]
initial: e
states:
  e:
    skill: Echo
    params: {x: 1}
    results: {x: got, colour: shade}
    transitions: {done: ok, error: failed}
"#;
    let reg = registry();
    let (s, ev) = run(&reg, &mission(&reg, yaml), 0);
    assert_eq!(s.outcome, "failed");
    let e = ev.iter().find(|e| e.event == Kind::StateExited).unwrap();
    assert_eq!(
        e.message.as_deref(),
        Some("skill `Echo` returned no result `colour` (for `shade`)")
    );
}

#[test]
fn a_resumed_loop_goes_on_with_the_iteration_it_was_in() {
    let reg = registry();
    let m = mission(&reg, PATROL);
    let (_, full) = run(&reg, &m, 0);
    // The run dies in its third iteration: the journal ends at its entry.
    let third = full
        .iter()
        .enumerate()
        .filter(|(_, e)| e.event == Kind::StateEntered && e.state.as_deref() == Some("patrol/visit"))
        .nth(2)
        .map(|(i, _)| i)
        .unwrap();
    let cut = &full[..=third];
    let resume = mission_runtime::engine::executor::Resume::from_journal(cut).unwrap();
    assert_eq!(resume.iterations.get("patrol/visit"), Some(&2));
    let mem = mission_runtime::engine::events::Memory::default();
    let mut opts = mission_e2e::options(0);
    opts.resume = Some(resume);
    let exec = mission_runtime::engine::executor::Executor::new(
        &m,
        &reg,
        mission_runtime::engine::events::Bus::new(vec![Box::new(mem.clone())]),
        opts,
    );
    let s = exec.run();
    let ev = mem.events();
    assert_eq!(s.outcome, "ok", "{:?}", exits(&ev));
    assert_eq!(sets(&ev, "i"), [&json!(2), &json!(3)]);
    assert_eq!(s.blackboard["reached"], json!(4));
}

#[test]
fn a_guard_on_a_machine_or_a_concurrent_state_halts_everything_inside() {
    let yaml = r#"
version: 1
name: outer
blackboard: {go: true}
outcomes: [ok, stopped]
success: [stopped]
initial: both
states:
  both:
    concurrent:
      mode: all
      branches:
        work:
          while: "go"
          machine:
            outcomes: [done]
            initial: long
            states:
              long: {skill: Sleep, params: {seconds: 20.0}, transitions: {done: done}}
        group:
          while: "go"
          concurrent:
            mode: all
            branches:
              a: {skill: Sleep, params: {seconds: 20.0}}
              b: {skill: Sleep, params: {seconds: 20.0}}
            outcome_map: {done: {a: done, b: done}}
            otherwise: error
        stop:
          machine:
            outcomes: [done]
            initial: wait
            states:
              wait: {skill: Sleep, params: {seconds: 0.2}, transitions: {done: flip}}
              flip: {set: {go: "false"}, transitions: {done: done}}
      outcome_map:
        stopped: {work: while_false, group: while_false, stop: done}
      otherwise: ok
    transitions: {stopped: stopped, ok: ok}
"#;
    let reg = registry();
    let (s, ev) = run(&reg, &mission(&reg, yaml), 0);
    assert_eq!(s.outcome, "stopped", "{:?}", exits(&ev));
    for inner in ["outer/both/work/long", "outer/both/group/a", "outer/both/group/b"] {
        let e = ev
            .iter()
            .find(|e| e.event == Kind::StateExited && e.state.as_deref() == Some(inner))
            .unwrap_or_else(|| panic!("{inner} did not exit"));
        assert_eq!(e.halted, Some(true), "{inner}");
        assert!(e.elapsed < 5.0, "{inner} ended after {} s", e.elapsed);
    }
}

#[test]
fn now_reads_the_mission_clock_robot_time_in_a_lockstep_run() {
    let dir = tempfile::tempdir().unwrap();
    let journal = dir.path().join("j.jsonl");
    let listen = format!("tcp/127.0.0.1:{}", mission_e2e::free_port());
    let started = std::time::Instant::now();
    let out = mission_e2e::mission_out(&[
        "run",
        "tests/missions/valid-clock-now.yaml",
        "--listen",
        &listen,
        "--journal",
        &journal.to_string_lossy(),
    ]);
    let wall = started.elapsed().as_secs_f64();
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let dt = mission_e2e::journal_json(&journal)
        .into_iter()
        .find(|e| e["event"] == "blackboard_set" && e["key"] == "dt")
        .and_then(|e| e["value"].as_f64())
        .expect("dt written");
    assert!((dt - 3.0).abs() < 0.1, "now - t0 = {dt} s of robot time");
    assert!(wall < 3.0, "the run took {wall} s of wall time");
}
