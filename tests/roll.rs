//! The rolling mission end to end: `missions/roll.yaml` run by the
//! `mission` binary on the embedded hand simulator (lockstep), its journal
//! read back. The baseline pinch is rolled left to right to the goal and
//! back (the goal swap), a roll out of the hand ends with `dropped`, and
//! a seed reproduces a run.

use std::collections::HashMap;
use std::path::Path;

use mission_e2e::{cdylib, free_port, mission_cmd, state_exits};
use mission_experiments::namo::read_journal;
use serde_json::Value;

/// Runs `mission` with `seed`; the exit code and the journal.
fn run(mission: &str, seed: u64) -> (Option<i32>, Vec<Value>) {
    run_with(mission, seed, &[])
}

/// [`run`] with more arguments (`--set KEY=VALUE`).
fn run_with(mission: &str, seed: u64, extra: &[&str]) -> (Option<i32>, Vec<Value>) {
    let dir = tempfile::tempdir().expect("temp dir");
    let journal = dir.path().join("roll.jsonl");
    let out = mission_cmd()
        .args(["--no-workspace-plugins", "--plugins"])
        .arg(cdylib("mission_plugin_hand"))
        .args(["run", mission, "-q", "--seed", &seed.to_string()])
        .args(["--listen", &format!("tcp/127.0.0.1:{}", free_port())])
        .arg("--journal")
        .arg(&journal)
        .args(extra)
        .output()
        .expect("mission runs");
    let events = read_journal(Path::new(&journal)).unwrap_or_else(|e| {
        panic!("{e}: {}", String::from_utf8_lossy(&out.stderr));
    });
    (out.status.code(), events)
}

/// The blackboard at the end.
fn blackboard(events: &[Value]) -> HashMap<String, Value> {
    events
        .iter()
        .filter(|e| e["event"] == "blackboard_set")
        .map(|e| (e["key"].as_str().unwrap_or_default().to_string(), e["value"].clone()))
        .collect()
}

#[test]
fn the_baseline_is_rolled_to_the_goal_and_back() {
    let (code, events) = run("missions/roll.yaml", 1);
    assert_eq!(
        state_exits(&events),
        [
            ("roll/pinch".to_string(), "pinched".to_string()),
            ("roll/roll_right".into(), "reached".into()),
            ("roll/roll_back".into(), "reached".into()),
        ]
    );
    assert_eq!(code, Some(0));
    let bb = blackboard(&events);
    let f = |k: &str| bb[k].as_f64().unwrap_or(f64::NAN);
    // The pinch leaves the object left of centre; the goal is its mirror.
    assert!(f("start_x") < -0.01, "start x {}", f("start_x"));
    assert!(f("right_error") <= 0.01 && f("back_error") <= 0.01);
    assert!(f("right_steps") > 0.0 && f("back_steps") > 0.0);
    // The object really crossed the centre, out and back.
    assert!(f("right_x") > 0.0, "rolled right to x = {}", f("right_x"));
    assert!(f("back_x") < 0.0, "rolled back to x = {}", f("back_x"));
}

#[test]
fn rolling_out_of_the_hand_ends_dropped() {
    let (code, events) = run("tests/missions/valid-roll-drop.yaml", 3);
    assert_eq!(
        state_exits(&events).last().map(|e| e.1.as_str()),
        Some("dropped"),
        "{:?}",
        state_exits(&events)
    );
    assert_eq!(code, Some(0), "dropped is this fixture's success outcome");
}

#[test]
fn a_seed_repeats_the_run() {
    let (_, a) = run("missions/roll.yaml", 5);
    let (_, b) = run("missions/roll.yaml", 5);
    assert_eq!(state_exits(&a), state_exits(&b));
    assert_eq!(blackboard(&a), blackboard(&b));
}

#[test]
fn the_learned_policy_rolls_the_baseline_in_a_mission() {
    // missions/roll-learned.yaml: the PPO policy of models/ppo/seed-0
    // (ppo-train, 1 M steps on the baseline) rolls left to right, MPPI
    // rolls back.
    let (code, events) = run("missions/roll-learned.yaml", 1);
    assert_eq!(
        state_exits(&events),
        [
            ("roll-learned/pinch".to_string(), "pinched".to_string()),
            ("roll-learned/roll_right".into(), "reached".into()),
            ("roll-learned/roll_back".into(), "reached".into()),
        ]
    );
    assert_eq!(code, Some(0));
    let bb = blackboard(&events);
    let f = |k: &str| bb[k].as_f64().unwrap_or(f64::NAN);
    assert!(
        f("right_error") <= 0.01,
        "learned roll ended {} m away",
        f("right_error")
    );
    assert!(f("right_x") > 0.0, "rolled right to x = {}", f("right_x"));
    assert!(f("right_steps") > 0.0 && f("right_steps") <= 1000.0);
    let said = events
        .iter()
        .find(|e| e["event"] == "skill_log" && e["state"] == "roll-learned/roll_right")
        .and_then(|e| e["message"].as_str())
        .unwrap_or_default();
    assert!(
        said.contains("seed-0.safetensors") && said.contains("trained on hand-baseline"),
        "{said}"
    );
}

#[test]
fn a_missing_policy_fails_its_state_naming_the_file() {
    let (code, events) = run_with(
        "missions/roll-learned.yaml",
        1,
        &["--set", "policy=models/ppo/no-such-policy.safetensors"],
    );
    let exit = events
        .iter()
        .find(|e| e["event"] == "state_exited" && e["state"] == "roll-learned/roll_right")
        .cloned()
        .unwrap_or_default();
    assert_eq!(exit["outcome"], "error", "{exit}");
    let text = exit.to_string();
    assert!(
        text.contains("no-such-policy.safetensors") && text.contains("ppo-train"),
        "{text}"
    );
    assert_ne!(code, Some(0));
}
