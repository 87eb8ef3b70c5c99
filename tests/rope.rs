//! The rope mission end to end: `ManipulateRope` run by the `mission` binary
//! on the embedded rope simulator (lockstep), its journal read back. A short
//! seeded learning run lowers the observed cost below the random actions'; the
//! policy it saved reloads and executes, better than random too; a bad `W` or
//! an out-of-range bound is a validation error located in the mission file;
//! a missing policy file fails the state with a message that says what to do.

use std::path::Path;

use mission_e2e::{cdylib, free_port, mission_cmd, state_exits};
use mission_experiments::namo::read_journal;
use serde_json::Value;

fn rope_mission(args: &[&str]) -> std::process::Command {
    let mut c = mission_cmd();
    c.args(["--no-workspace-plugins", "--plugins"])
        .arg(cdylib("mission_plugin_rope"))
        .args(args);
    c
}

/// Runs `mission` with `--set` values; the exit code, the journal and stderr.
fn run(mission: &str, sets: &[String], seed: u64) -> (Option<i32>, Vec<Value>, String) {
    let dir = tempfile::tempdir().expect("temp dir");
    let journal = dir.path().join("rope.jsonl");
    let mut c = rope_mission(&["run", mission, "-q", "--seed", &seed.to_string()]);
    c.args(["--listen", &format!("tcp/127.0.0.1:{}", free_port())])
        .arg("--journal")
        .arg(&journal);
    for s in sets {
        c.args(["--set", s]);
    }
    let out = c.output().expect("mission runs");
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    let events = read_journal(Path::new(&journal)).unwrap_or_else(|e| panic!("{e}: {stderr}"));
    (out.status.code(), events, stderr)
}

fn feedback<'e>(events: &'e [Value], state: &str) -> Vec<&'e Value> {
    events
        .iter()
        .filter(|e| e["event"] == "skill_feedback" && e["state"] == state)
        .map(|e| &e["data"])
        .collect()
}

#[test]
fn a_short_learning_run_lowers_the_cost_and_its_saved_policy_reloads_and_executes() {
    let dir = tempfile::tempdir().expect("temp dir");
    let file = dir.path().join("policy.json");
    let set = format!("file={}", file.display());
    let (code, events, stderr) = run("tests/missions/valid-rope-short.yaml", &[set], 1);
    let ex = state_exits(&events);
    assert_eq!(ex.len(), 2, "{ex:?}\n{stderr}");
    assert_eq!(ex[0].0, "rope-short/learn");
    assert_eq!(ex[1].0, "rope-short/execute");
    assert!(code == Some(0) || code == Some(1), "{code:?}: {stderr}");
    let learn = feedback(&events, "rope-short/learn");
    let random = learn
        .iter()
        .find(|f| f["phase"] == "random")
        .and_then(|f| f["observed_cost"].as_f64())
        .expect("the random phase's cost");
    let learned: Vec<f64> = learn
        .iter()
        .filter(|f| f["phase"] == "learn")
        .filter_map(|f| f["observed_cost"].as_f64())
        .collect();
    assert_eq!(learned.len(), 3, "{learn:?}");
    let best = learned.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(
        best < 0.8 * random,
        "learning must lower the observed cost: random episodes {random:.2}, learned {learned:?}"
    );
    // Predicted cost and its spread are reported per iteration.
    assert!(
        learn
            .iter()
            .filter(|f| f["phase"] == "learn")
            .all(|f| f["predicted_cost"].as_f64().is_some() && f["predicted_std"].as_f64().is_some_and(|s| s >= 0.0))
    );
    // The file holds the policy, the data and every episode.
    let saved: Value = serde_json::from_str(&std::fs::read_to_string(&file).expect("saved")).expect("json");
    assert_eq!(saved["version"], 1);
    assert_eq!(saved["trials"].as_array().map(Vec::len), Some(80 / 8 + 3));
    assert_eq!(saved["inputs"].as_array().map(Vec::len), Some(80 + 3 * 8));
    // The reloaded policy executes: 8 steps, and better than random.
    let exec = feedback(&events, "rope-short/execute");
    assert_eq!(exec.len(), 8, "{exec:?}");
    let executed: f64 = exec.iter().filter_map(|f| f["cost"].as_f64()).sum();
    assert!(
        executed < 0.8 * random,
        "the reloaded policy: cost {executed:.2}, random {random:.2}"
    );
    let bb: Vec<&Value> = events.iter().filter(|e| e["event"] == "blackboard_set").collect();
    assert!(bb.iter().any(|e| e["key"] == "executed_ends"));
}

#[test]
fn a_bad_w_or_an_out_of_range_bound_is_a_located_validation_error() {
    let dir = tempfile::tempdir().expect("temp dir");
    let f = dir.path().join("bad-rope.yaml");
    std::fs::write(
        &f,
        "version: 1\nname: bad\nsimulator: rope\noutcomes: [ok, no]\nsuccess: [ok]\ninitial: a\nstates:\n  a:\n    skill: ManipulateRope\n    params:\n      weights: [0, 0, 1, 1, 0]\n      max_translation: 0.2\n      sigma_c: 0.0\n    transitions: {reached: ok, not_converged: no, link_lost: no}\n",
    )
    .expect("write");
    let out = rope_mission(&["validate"]).arg(&f).output().expect("validate");
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    let file = f.display().to_string();
    for (at, what) in [("11:16", "weights"), ("12:24", "0.2"), ("13:16", "0")] {
        assert!(
            err.contains(&format!("{file}:{at}: error:")),
            "no error at {at} ({what}):\n{err}"
        );
    }
    assert!(err.contains("21"), "says how many weights: {err}");
    assert!(err.contains("0.09"), "says the bound: {err}");
}

#[test]
fn executing_without_a_saved_policy_fails_the_state_and_says_what_to_do() {
    let dir = tempfile::tempdir().expect("temp dir");
    let f = dir.path().join("exec.yaml");
    let missing = dir.path().join("none.json");
    std::fs::write(
        &f,
        format!(
            "version: 1\nname: exec\nsimulator: rope\noutcomes: [ok, no, failed]\nsuccess: [ok]\ninitial: a\nstates:\n  a:\n    skill: ManipulateRope\n    params: {{mode: execute, file: {}}}\n    transitions: {{reached: ok, not_converged: no, link_lost: no, error: failed}}\n",
            missing.display()
        ),
    )
    .expect("write");
    let (code, events, stderr) = run(f.to_str().expect("utf8"), &[], 1);
    assert_eq!(code, Some(1), "{stderr}");
    let exit = events
        .iter()
        .find(|e| e["event"] == "state_exited")
        .expect("the state ended");
    assert_eq!(exit["outcome"], "error");
    let text = exit.to_string();
    assert!(text.contains("none.json") && text.contains("mode: learn"), "{text}");
}

#[test]
fn a_learning_run_halts_promptly_when_its_state_times_out() {
    let dir = tempfile::tempdir().expect("temp dir");
    let f = dir.path().join("halt.yaml");
    let file = dir.path().join("p.json");
    std::fs::write(
        &f,
        format!(
            "version: 1\nname: halt\nsimulator: rope\noutcomes: [ok, no, late]\nsuccess: [late]\ninitial: a\nstates:\n  a:\n    skill: ManipulateRope\n    timeout: 2.0\n    params: {{random_steps: 4000, file: {}}}\n    transitions: {{reached: ok, not_converged: no, link_lost: no, timeout: late}}\n",
            file.display()
        ),
    )
    .expect("write");
    let (code, events, stderr) = run(f.to_str().expect("utf8"), &[], 1);
    assert_eq!(code, Some(0), "{stderr}");
    let exit = events
        .iter()
        .find(|e| e["event"] == "state_exited")
        .expect("the state ended");
    assert_eq!(exit["outcome"], "timeout");
    let finished = events.last().expect("events");
    let elapsed = finished["elapsed"].as_f64().expect("elapsed");
    assert!(elapsed < 4.0, "halted {elapsed:.2} s after the start (timeout 2 s)");
}
