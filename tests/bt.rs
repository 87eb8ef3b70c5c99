//! Behaviour-tree nodes as states, node by node, from the journals of real
//! runs: the order children run in (`state_entered`), what is halted and
//! when (`state_exited` with `halted`), what each node returns; k-of-n
//! thresholds on parallel and concurrent states ending when the k-th
//! branch succeeds; reactive nodes halting their running child within one
//! blackboard write; and the load errors of wrong node shapes, located.

use mission_e2e::{assert_errors, has_error, load_errors, mission, registry, run};
use mission_runtime::engine::events::{Event, Kind};
use mission_runtime::plugins::plugin::Isolation;
use serde_json::json;

/// `(state, outcome)` of every exit, in order (`halted` for a halted one).
fn exits(ev: &[Event]) -> Vec<(String, String)> {
    ev.iter()
        .filter(|e| e.event == Kind::StateExited)
        .map(|e| {
            let o = if e.halted == Some(true) {
                "halted".to_owned()
            } else {
                e.outcome.clone().unwrap_or_default()
            };
            (e.state.clone().unwrap_or_default(), o)
        })
        .collect()
}

/// The states entered, in order.
fn entered(ev: &[Event]) -> Vec<String> {
    ev.iter()
        .filter(|e| e.event == Kind::StateEntered)
        .filter_map(|e| e.state.clone())
        .collect()
}

/// The (last) exit of `state`.
fn exit_of<'a>(ev: &'a [Event], state: &str) -> &'a Event {
    ev.iter()
        .rev()
        .find(|e| e.event == Kind::StateExited && e.state.as_deref() == Some(state))
        .unwrap_or_else(|| panic!("{state} never exited: {:?}", exits(ev)))
}

/// The first entry of `state`.
fn entry_of<'a>(ev: &'a [Event], state: &str) -> &'a Event {
    ev.iter()
        .find(|e| e.event == Kind::StateEntered && e.state.as_deref() == Some(state))
        .unwrap_or_else(|| panic!("{state} never entered: {:?}", entered(ev)))
}

/// A mission whose one state `main` is `body` (indented under it), ending
/// `ok` on `success` and `bad` on `failure`.
fn one(name: &str, body: &str) -> String {
    let body: String = body.lines().map(|l| format!("    {l}\n")).collect();
    format!(
        "version: 1\nname: {name}\noutcomes: [ok, bad]\nsuccess: [ok]\ninitial: main\nstates:\n  main:\n{body}    transitions: {{success: ok, failure: bad}}\n"
    )
}

#[test]
fn a_sequence_runs_its_children_in_order_and_stops_at_the_first_failure() {
    let yaml = one(
        "seq",
        r#"sequence:
  - first: {skill: Noop}
  - {skill: Echo, params: {n: 1}}
  - {skill: Fail, params: {message: stop}}
  - never: {skill: Noop}"#,
    );
    let reg = registry();
    let (s, ev) = run(&reg, &mission(&reg, &yaml), 0);
    assert_eq!(s.outcome, "bad", "{:?}", exits(&ev));
    assert_eq!(
        entered(&ev),
        ["seq/main", "seq/main/first", "seq/main/Echo_2", "seq/main/Fail_3"]
    );
    let main = exit_of(&ev, "seq/main");
    assert_eq!(main.outcome.as_deref(), Some("failure"));
    let msg = main.message.as_deref().unwrap_or_default();
    assert!(msg.contains("`Fail_3` ended `error`") && msg.contains("stop"), "{msg}");
    assert_eq!(main.next.as_deref(), Some("outcome:bad"));
}

#[test]
fn a_fallback_tries_its_children_until_one_succeeds_by_its_success_list() {
    // `success: [done]`: Random's `low` is a failure here.
    let yaml = one(
        "fb",
        r#"fallback:
  success: [done]
  children:
    - {skill: Fail, params: {message: a}}
    - {skill: Random, params: {min: 0.0, max: 1.0, threshold: 2.0}}
    - win: {skill: Noop}
    - never: {skill: Noop}"#,
    );
    let reg = registry();
    let (s, ev) = run(&reg, &mission(&reg, &yaml), 0);
    assert_eq!(s.outcome, "ok", "{:?}", exits(&ev));
    assert_eq!(
        exits(&ev),
        [
            ("fb/main/Fail_1".into(), "error".into()),
            ("fb/main/Random_2".into(), "low".into()),
            ("fb/main/win".into(), "done".into()),
            ("fb/main".into(), "success".into()),
        ]
    );
}

#[test]
fn a_node_whose_children_are_all_skipped_is_skipped_and_a_timeout_is_a_failure() {
    let yaml = r#"
version: 1
name: skip
outcomes: [ok, bad]
success: [ok]
initial: main
states:
  main:
    sequence:
      - {skip_if: "true", skill: Fail}
      - {skip_if: "1 > 0", skill: Fail}
    transitions: {success: bad, failure: bad, skipped: late}
  late:
    fallback:
      - slow: {timeout: 0.2, skill: Sleep, params: {seconds: 10.0, report_every: 0.05}}
      - {skill: Noop}
    transitions: {success: ok, failure: bad}
"#;
    let reg = registry();
    let (s, ev) = run(&reg, &mission(&reg, yaml), 0);
    assert_eq!(s.outcome, "ok", "{:?}", exits(&ev));
    assert_eq!(exit_of(&ev, "skip/main").outcome.as_deref(), Some("skipped"));
    assert_eq!(exit_of(&ev, "skip/late/slow").outcome.as_deref(), Some("timeout"));
    assert_eq!(exit_of(&ev, "skip/late").outcome.as_deref(), Some("success"));
    assert!(exit_of(&ev, "skip/late").elapsed < 5.0);
}

/// Three sleeps of 0.1 s, 0.3 s and 10 s under `node`: the state must end
/// when the second is done, halting the third.
fn two_of_three(name: &str, node: &str, success: &str) -> (Vec<Event>, String) {
    let reg = registry();
    let (s, ev) = run(&reg, &mission(&reg, node), 0);
    assert_eq!(s.outcome, "ok", "{:?}", exits(&ev));
    let main = exit_of(&ev, &format!("{name}/main"));
    assert_eq!(main.outcome.as_deref(), Some(success));
    let medium = exit_of(&ev, &format!("{name}/main/medium"));
    let slow = exit_of(&ev, &format!("{name}/main/slow"));
    assert_eq!(medium.outcome.as_deref(), Some("done"));
    assert_eq!(slow.halted, Some(true), "the slow branch was not halted");
    let started = entry_of(&ev, &format!("{name}/main")).elapsed;
    let took = main.elapsed - started;
    // Well before the slow branch's 10 s, and after the medium one's 0.3 s.
    assert!(took < 5.0, "the state took {took} s");
    assert!(main.elapsed >= medium.elapsed);
    assert!(slow.elapsed <= main.elapsed);
    (ev.clone(), main.message.clone().unwrap_or_default())
}

#[test]
fn a_two_of_three_parallel_ends_when_the_second_child_succeeds() {
    let yaml = one(
        "par",
        r#"parallel:
  success_count: 2
  children:
    - fast: {skill: Sleep, params: {seconds: 0.1}}
    - medium: {skill: Sleep, params: {seconds: 0.3}}
    - slow: {skill: Sleep, params: {seconds: 10.0, report_every: 0.05}}"#,
    );
    let (_, msg) = two_of_three("par", &yaml, "success");
    assert!(
        msg.contains("2 of 3 children succeeded, 0 failed; the others were halted"),
        "{msg}"
    );
}

#[test]
fn a_concurrent_state_succeeds_when_two_of_three_branches_have() {
    let yaml = r#"
version: 1
name: conc
outcomes: [ok, bad]
success: [ok]
initial: main
states:
  main:
    concurrent:
      mode: all
      succeed_when: 2
      branches:
        fast: {skill: Sleep, params: {seconds: 0.1}}
        medium: {skill: Sleep, params: {seconds: 0.3}}
        slow: {skill: Sleep, params: {seconds: 10.0, report_every: 0.05}}
      otherwise: bad
    transitions: {succeeded: ok, bad: bad}
"#;
    let (_, msg) = two_of_three("conc", yaml, "succeeded");
    assert!(msg.contains("(succeeded: fast, medium)"), "{msg}");
}

#[test]
fn a_parallel_fails_at_its_failure_threshold_and_a_concurrent_at_fail_when() {
    let yaml = r#"
version: 1
name: pfail
outcomes: [ok, bad]
success: [ok]
initial: main
states:
  main:
    parallel:
      - slow: {skill: Sleep, params: {seconds: 10.0, report_every: 0.05}}
      - broken: {skill: Fail, params: {message: flat tyre}}
    transitions: {success: bad, failure: conc}
  conc:
    concurrent:
      mode: all
      fail_when: 1
      branches:
        slow: {skill: Sleep, params: {seconds: 10.0, report_every: 0.05}}
        broken: {skill: Fail, params: {message: flat tyre}}
      otherwise: bad
    transitions: {failed: ok, bad: bad}
"#;
    let reg = registry();
    let (s, ev) = run(&reg, &mission(&reg, yaml), 0);
    assert_eq!(s.outcome, "ok", "{:?}", exits(&ev));
    for (node, outcome) in [("pfail/main", "failure"), ("pfail/conc", "failed")] {
        let e = exit_of(&ev, node);
        assert_eq!(e.outcome.as_deref(), Some(outcome));
        assert_eq!(exit_of(&ev, &format!("{node}/slow")).halted, Some(true));
        let took = e.elapsed - entry_of(&ev, node).elapsed;
        assert!(took < 5.0, "{node} took {took} s");
    }
}

/// A reactive node patrolling while a second branch writes `key` after
/// 0.3 s: the running 20 s sleep must be halted by that write.
fn reactive_mission(isolation: &str, node: &str, cond: &str, key: &str, value: &str, then: &str) -> String {
    format!(
        r#"
version: 1
name: re
isolation: {isolation}
blackboard: {{battery: 1.0, arrived: false}}
outcomes: [ok, turned]
success: [ok]
initial: work
states:
  work:
    concurrent:
      mode: all
      branches:
        patrol:
          {node}:
            - check: {{condition: "{cond}"}}
            - drive: {{skill: Sleep, params: {{seconds: 20.0, report_every: 0.05}}}}
        writer:
          machine:
            outcomes: [written]
            initial: wait
            states:
              wait: {{skill: Sleep, params: {{seconds: 0.3}}, transitions: {{done: write}}}}
              write: {{set: {{{key}: {value}}}, transitions: {{done: written}}}}
      outcome_map:
        turned: {{patrol: {then}, writer: written}}
      otherwise: ok
    transitions: {{turned: turned, ok: ok}}
"#
    )
}

fn reactive_halts(isolation: Isolation, name: &str, node: &str, then: &str) {
    let (cond, key, value) = match node {
        "reactive_sequence" => ("battery >= 0.2", "battery", "0.1"),
        _ => ("arrived", "arrived", "true"),
    };
    let mut reg = registry();
    let _ = reg.set_isolation(isolation);
    let yaml = reactive_mission(name, node, cond, key, value, then);
    let (s, ev) = run(&reg, &mission(&reg, &yaml), 0);
    assert_eq!(s.outcome, "turned", "{:?}", exits(&ev));
    let order: Vec<String> = entered(&ev)
        .into_iter()
        .filter(|p| p.starts_with("re/work/patrol"))
        .collect();
    assert_eq!(
        order,
        ["re/work/patrol", "re/work/patrol/check", "re/work/patrol/drive"]
    );
    let set = ev
        .iter()
        .position(|e| e.event == Kind::BlackboardSet && e.key.as_deref() == Some(key))
        .expect("the entry written");
    let drive = ev
        .iter()
        .position(|e| e.event == Kind::StateExited && e.state.as_deref() == Some("re/work/patrol/drive"))
        .expect("drive exited");
    assert!(drive > set, "drive ended before the write");
    assert_eq!(ev[drive].halted, Some(true), "drive was not halted");
    let lag = ev[drive].elapsed - ev[set].elapsed;
    assert!(lag < 0.5, "the condition took {lag} s to halt its sibling");
    let patrol = exit_of(&ev, "re/work/patrol");
    assert_eq!(patrol.outcome.as_deref(), Some(then));
    let msg = patrol.message.as_deref().unwrap_or_default();
    assert!(
        msg.contains("`check`") && msg.contains(&format!("`{key}` changed")) && msg.contains("`drive` halted"),
        "{msg}"
    );
    // The check ran once, before the drive: it is watched, not re-run.
    assert_eq!(entered(&ev).iter().filter(|p| *p == "re/work/patrol/check").count(), 1);
}

#[test]
fn a_reactive_sequence_halts_an_inline_child_when_an_earlier_condition_fails() {
    reactive_halts(Isolation::Inline, "inline", "reactive_sequence", "failure");
}

#[test]
fn a_reactive_sequence_halts_a_hosted_child_when_an_earlier_condition_fails() {
    reactive_halts(Isolation::Process, "process", "reactive_sequence", "failure");
}

#[test]
fn a_reactive_fallback_halts_its_child_when_an_earlier_condition_succeeds() {
    reactive_halts(Isolation::Inline, "inline", "reactive_fallback", "success");
}

#[test]
fn a_plain_sequence_does_not_watch_and_a_failed_condition_runs_nothing_after_it() {
    let yaml = r#"
version: 1
name: plain
blackboard: {battery: 1.0}
outcomes: [ok, bad]
success: [ok]
initial: work
states:
  work:
    parallel:
      - patrol:
          sequence:
            - check: {condition: "battery >= 0.2"}
            - drive: {skill: Sleep, params: {seconds: 0.6}}
      - writer:
          sequence:
            - {skill: Sleep, params: {seconds: 0.1}}
            - {set: {battery: 0.1}}
    transitions: {success: again, failure: bad}
  again:
    reactive_sequence:
      - check: {condition: "battery >= 0.2"}
      - drive: {skill: Noop}
    transitions: {success: bad, failure: ok}
"#;
    let reg = registry();
    let (s, ev) = run(&reg, &mission(&reg, yaml), 0);
    assert_eq!(s.outcome, "ok", "{:?}", exits(&ev));
    assert_eq!(exit_of(&ev, "plain/work/patrol/drive").outcome.as_deref(), Some("done"));
    assert_eq!(exit_of(&ev, "plain/again/check").outcome.as_deref(), Some("failure"));
    assert!(!entered(&ev).iter().any(|p| p == "plain/again/drive"));
}

#[test]
fn the_decorators_return_what_bt_cpp_returns() {
    let yaml = r#"
version: 1
name: deco
blackboard: {n: 0, tries: 0, runs: 0, k: 0}
outcomes: [ok, bad]
success: [ok]
initial: inv
states:
  inv:
    inverter: {skill: Fail, params: {message: x}}
    transitions: {success: fs, failure: bad}
  fs:
    force_success: {skill: Fail, params: {message: x}}
    transitions: {success: ff, failure: bad}
  ff:
    force_failure: {skill: Noop}
    transitions: {success: bad, failure: rep}
  rep:
    repeat: {times: 3, child: {set: {n: "n + 1"}}}
    transitions: {success: retry, failure: bad}
  retry:
    retry_until_successful:
      attempts: 5
      child:
        sequence:
          - {set: {tries: "tries + 1"}}
          - {condition: "tries >= 3"}
    transitions: {success: keep, failure: bad}
  keep:
    keep_running_until_failure:
      sequence:
        - {set: {runs: "runs + 1"}}
        - {condition: "runs < 4"}
    transitions: {success: bad, failure: once}
  once:
    loop: {times: 3, continue_on: [success, skipped]}
    run_once: {set: {k: "k + 1"}}
    transitions: {done: late, failure: bad}
  late:
    delay: {seconds: 0.3, child: {skill: Noop}}
    transitions: {success: ok, failure: bad}
"#;
    let reg = registry();
    let (s, ev) = run(&reg, &mission(&reg, yaml), 0);
    assert_eq!(s.outcome, "ok", "{:?}", exits(&ev));
    let count = |p: &str| entered(&ev).iter().filter(|e| *e == p).count();
    assert_eq!(s.blackboard["n"], json!(3));
    assert_eq!(count("deco/rep/set"), 3);
    assert_eq!(s.blackboard["tries"], json!(3));
    assert_eq!(count("deco/retry/sequence"), 3);
    assert_eq!(s.blackboard["runs"], json!(4));
    assert_eq!(count("deco/keep/sequence"), 4);
    assert_eq!(s.blackboard["k"], json!(1));
    assert_eq!(count("deco/once/set"), 1);
    let once: Vec<String> = exits(&ev)
        .into_iter()
        .filter(|(p, _)| p == "deco/once")
        .map(|(_, o)| o)
        .collect();
    // The loop's three runs: the first runs the child, the others skip it;
    // the last is journaled with where the loop's `done` leads.
    assert_eq!(once, ["success", "skipped", "skipped"]);
    assert_eq!(exit_of(&ev, "deco/once").next.as_deref(), Some("deco/late"));
    let waited = entry_of(&ev, "deco/late/Noop").elapsed - entry_of(&ev, "deco/late").elapsed;
    assert!(waited >= 0.3, "the delay was {waited} s");
    for (p, o) in [
        ("deco/inv", "success"),
        ("deco/fs", "success"),
        ("deco/ff", "failure"),
        ("deco/rep", "success"),
        ("deco/retry", "success"),
        ("deco/keep", "failure"),
        ("deco/late", "success"),
    ] {
        assert_eq!(exit_of(&ev, p).outcome.as_deref(), Some(o), "{p}");
    }
}

#[test]
fn repeat_stops_at_a_failure_and_retry_gives_up_after_its_attempts() {
    let yaml = r#"
version: 1
name: give
outcomes: [ok, bad]
success: [ok]
initial: rep
states:
  rep:
    repeat: {times: 5, child: {skill: Fail, params: {message: x}}}
    transitions: {success: bad, failure: retry}
  retry:
    retry_until_successful: {attempts: 2, child: {skill: Fail, params: {message: x}}}
    transitions: {success: bad, failure: ok}
"#;
    let reg = registry();
    let (s, ev) = run(&reg, &mission(&reg, yaml), 0);
    assert_eq!(s.outcome, "ok", "{:?}", exits(&ev));
    let count = |p: &str| entered(&ev).iter().filter(|e| *e == p).count();
    assert_eq!(count("give/rep/Fail"), 1);
    assert_eq!(count("give/retry/Fail"), 2);
    let msg = exit_of(&ev, "give/retry").message.clone().unwrap_or_default();
    assert!(msg.starts_with("2 attempts failed"), "{msg}");
}

#[test]
fn the_graph_and_the_machine_tree_show_the_nodes() {
    let yaml = one(
        "shown",
        r#"parallel:
  success_count: 2
  children:
    - ok: {condition: "true"}
    - again: {retry_until_successful: {attempts: 3, child: {skill: Noop}}}
    - {skill: Noop}"#,
    );
    let reg = registry();
    let m = mission(&reg, &yaml);
    let dot = mission_runtime::model::graph::dot(&m);
    assert!(dot.contains("main (parallel: success 2 of 3, failure 1 of 3)"), "{dot}");
    assert!(dot.contains("again (retry_until_successful, 3 attempts)"), "{dot}");
    assert!(dot.contains("shape=hexagon"), "{dot}");
    let tree = mission_runtime::model::tree::structure(&m.root);
    let main = &tree["states"][0];
    assert_eq!(main["node"], "parallel");
    assert_eq!(main["label"], "parallel: success 2 of 3, failure 1 of 3");
    let kids: Vec<&str> = main["children"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(kids, ["ok", "again", "Noop_3"]);
    assert_eq!(main["children"][1]["children"][0]["skill"], "Noop");
}

#[test]
fn wrong_node_shapes_are_located_errors() {
    // Checked by the builder: all reported at once.
    let yaml = r#"
version: 1
name: bad
outcomes: [ok]
success: [ok]
initial: a
states:
  a:
    parallel:
      success_count: 4
      children:
        - {skill: Noop}
        - {skill: Noop, transitions: {done: ok}}
        - {skill: Random, params: {min: 0.0, max: 1.0, threshold: 0.5}}
    transitions: {success: b, failure: ok}
  b:
    sequence: {success: [hgih], children: [{skill: Random, params: {min: 0.0, max: 1.0, threshold: 0.5}}], failure_count: 1}
    transitions: {success: c}
  c:
    inverter: {child: {skill: Noop}, times: 3}
    transitions: {success: d, failure: ok}
  d:
    repeat: {skill: Noop}
    transitions: {success: e, failure: ok}
  e:
    concurrent:
      mode: all
      succeed_when: 4
      branches: {x: {skill: Noop}, y: {skill: Noop}}
      otherwise: ok
    transitions: {ok: ok}
"#;
    let errs = load_errors(yaml);
    assert_errors(
        &errs,
        &[
            ("10:22", "`success_count: 4` cannot be met by 3 children"),
            ("13:38", "a child of a tree node has no transitions"),
            ("17:26", "no child ends with `hgih`"),
            ("17:123", "`failure_count` only applies to `parallel`"),
            ("18:18", "no transition for `failure`"),
            ("20:45", "`times` only applies to `repeat`"),
            ("23:13", "`repeat` needs `times`"),
            ("28:21", "`succeed_when: 4` cannot be met by 2 branches"),
        ],
    );
    assert_eq!(errs.len(), 8, "{errs:#?}");
}

#[test]
fn a_child_that_is_not_a_state_is_a_located_error() {
    // Read from the file: the first such error ends the reading.
    let cases = [
        ("sequence: {skill: Noop}", "9:16", "unknown field `skill`"),
        ("sequence: [{skil: Noop}]", "9:23", "the state of a named child"),
        (
            "sequence: [{go: {skill: Noop}, skill: Noop}]",
            "9:16",
            "but `skill` follows",
        ),
        ("inverter: [{skill: Noop}]", "9:15", "invalid type: sequence"),
        ("parallel: [{skill: Noop}, {}]", "9:31", "an empty child runs nothing"),
    ];
    for (shape, at, text) in cases {
        let yaml = format!(
            "version: 1\nname: bad\noutcomes: [ok]\nsuccess: [ok]\ninitial: a\nstates:\n  a:\n    description: x\n    {shape}\n    transitions: {{success: ok, failure: ok}}\n"
        );
        let errs = load_errors(&yaml);
        assert!(has_error(&errs, at, text), "{shape}: {errs:#?}");
    }
}
