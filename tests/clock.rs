//! The mission's clock: `timeout:`, `Sleep` and every wait a skill makes
//! through its context follow the robot's time in a lockstep run (the
//! embedded simulator, far faster than real time) and wall time against a
//! real-time robot, so a simulated run predicts which timeouts fire.

use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use mission_e2e::{Proc, free_port, journal_json, mission_cmd, state_exits, wait_exit};
use serde_json::Value;

/// Runs `mission` (a file) to its end; its exit code, journal and the wall
/// time it took. `connect`: a served world's port (else the embedded one).
fn run(mission: &Path, journal: &Path, connect: Option<u16>) -> (i32, Vec<Value>, Duration) {
    let mut c = mission_cmd();
    c.args(["run", "-q", "--seed", "3"])
        .arg(mission)
        .arg("--journal")
        .arg(journal)
        .args(["--listen", &format!("tcp/127.0.0.1:{}", free_port())]);
    if let Some(p) = connect {
        c.args(["--connect", &format!("tcp/127.0.0.1:{p}")]);
    }
    let t0 = Instant::now();
    let mut p = Proc(c.stdout(Stdio::null()).spawn().expect("mission starts"));
    let code = wait_exit(&mut p, Duration::from_secs(60));
    (code, journal_json(journal), t0.elapsed())
}

/// A file with `yaml` in `dir`.
fn mission_file(dir: &Path, name: &str, yaml: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, yaml).expect("write the mission");
    p
}

/// The `state_entered` and `state_exited` events of `state`.
fn span<'a>(ev: &'a [Value], state: &str) -> (&'a Value, &'a Value) {
    let of = |kind: &str| {
        ev.iter()
            .find(|e| e["event"] == kind && e["state"] == state)
            .unwrap_or_else(|| panic!("no {kind} of {state}: {ev:#?}"))
    };
    (of("state_entered"), of("state_exited"))
}

/// Robot time and wall time a state took, from its journal events.
fn took(ev: &[Value], state: &str) -> (f64, f64) {
    let (a, b) = span(ev, state);
    let robot = b["clock"].as_f64().expect("robot time on the exit") - a["clock"].as_f64().expect("on the entry");
    let wall = b["elapsed"].as_f64().unwrap() - a["elapsed"].as_f64().unwrap();
    (robot, wall)
}

const DRIVE_UNDER_TIMEOUT: &str = "\
version: 1
name: drive-timeout
simulator: room
outcomes: [done, late, robot_lost]
success: [late]
initial: turn
states:
  turn:
    skill: Drive
    params: {w: 0.3, duration: 20.0}
    timeout: 2
    transitions: {done: done, link_lost: robot_lost, timeout: late}
";

#[test]
fn a_timeout_fires_after_its_robot_time_in_a_lockstep_run() {
    // Drive would turn for 20 s of robot time: the 2 s timeout fires
    // first, after 2 s of robot time (to the period), long before 2 s of
    // wall time would have passed.
    let dir = tempfile::tempdir().unwrap();
    let m = mission_file(dir.path(), "drive.yaml", DRIVE_UNDER_TIMEOUT);
    let (code, ev, _) = run(&m, &dir.path().join("j.jsonl"), None);
    assert_eq!(code, 0, "{ev:#?}");
    assert_eq!(state_exits(&ev), vec![("drive-timeout/turn".into(), "timeout".into())]);
    let clock = &ev[0]["data"]["clock"];
    assert_eq!(
        clock["source"], "robot",
        "mission_started says which clock runs: {clock}"
    );
    assert_eq!(clock["robot"], "base");
    let period = clock["period"].as_f64().unwrap();
    let (robot, wall) = took(&ev, "drive-timeout/turn");
    assert!(
        (2.0..=2.0 + 3.0 * period).contains(&robot),
        "the timeout fired after {robot} s of robot time"
    );
    assert!(wall < 2.0, "lockstep: {wall} s of wall time for 2 s of robot time");
}

const SLEEPS: &str = "\
version: 1
name: sleeps
simulator: room
outcomes: [done, late]
success: [done]
initial: nap
states:
  nap:
    skill: Sleep
    params: {seconds: 4.0, report_every: 1.0}
    transitions: {done: cut}
  cut:
    skill: Sleep
    params: {seconds: 30.0}
    timeout: 3
    transitions: {done: late, timeout: done}
";

#[test]
fn sleep_sleeps_robot_time_in_a_lockstep_run() {
    // `Sleep` waits on the mission's clock: in lockstep the runtime steps
    // the robot while it sleeps, so 4 s of robot time pass, and a 3 s
    // timeout cuts a 30 s sleep after 3 s of robot time; a few steps'
    // worth of wall time each.
    let dir = tempfile::tempdir().unwrap();
    let m = mission_file(dir.path(), "sleeps.yaml", SLEEPS);
    let (code, ev, elapsed) = run(&m, &dir.path().join("j.jsonl"), None);
    assert_eq!(code, 0, "{ev:#?}");
    assert_eq!(
        state_exits(&ev),
        vec![
            ("sleeps/nap".into(), "done".into()),
            ("sleeps/cut".into(), "timeout".into())
        ]
    );
    let period = ev[0]["data"]["clock"]["period"].as_f64().unwrap();
    let (nap, nap_wall) = took(&ev, "sleeps/nap");
    assert!((4.0..=4.0 + 1.5 * period).contains(&nap), "slept {nap} s of robot time");
    let (cut, cut_wall) = took(&ev, "sleeps/cut");
    assert!(
        (3.0..=3.0 + 1.5 * period).contains(&cut),
        "cut after {cut} s of robot time"
    );
    assert!(
        nap_wall < 4.0 && cut_wall < 3.0,
        "wall time: nap {nap_wall} s, cut {cut_wall} s"
    );
    // Its progress is on the same clock: 1, 2, 3 s of the 4.
    let reported: Vec<f64> = ev
        .iter()
        .filter(|e| e["event"] == "skill_feedback" && e["state"] == "sleeps/nap")
        .map(|e| e["data"]["elapsed"].as_f64().unwrap())
        .collect();
    assert_eq!(reported.len(), 3, "{reported:?}");
    for (i, r) in reported.iter().enumerate() {
        assert!((r - (i + 1) as f64).abs() <= period, "{reported:?}");
    }
    assert!(elapsed < Duration::from_secs(30), "{elapsed:?}");
}

/// `sim serve room` in real time on `port`; ends by itself.
fn serve_realtime(port: u16) -> Proc {
    mission_e2e::serve_room(port, "realtime", 60)
}

#[test]
fn lockstep_and_real_time_runs_agree_on_which_timeouts_fire() {
    // The same mission against the embedded lockstep world and against a
    // real-time served one: the same states end the same way, `long`'s
    // timeout firing in both (it did not in lockstep when timeouts counted
    // wall time: 3 s of robot time passed in a fraction of its 1.5 s).
    let dir = tempfile::tempdir().unwrap();
    let m = mission_e2e::root().join("tests/missions/valid-clock-timeouts.yaml");
    let (code, lockstep, _) = run(&m, &dir.path().join("lockstep.jsonl"), None);
    assert_eq!(code, 0, "{lockstep:#?}");
    assert_eq!(lockstep[0]["data"]["clock"]["source"], "robot");
    let port = free_port();
    let _sim = serve_realtime(port);
    let (code, realtime, wall) = run(&m, &dir.path().join("realtime.jsonl"), Some(port));
    assert_eq!(code, 0, "{realtime:#?}");
    assert_eq!(realtime[0]["data"]["clock"]["source"], "wall");
    assert!(
        realtime.iter().all(|e| e.get("clock").is_none()),
        "wall time: `elapsed` is the clock"
    );
    let expected: Vec<(String, String)> = [("short", "done"), ("nap", "done"), ("long", "timeout")]
        .iter()
        .map(|(s, o)| (format!("clock/{s}"), o.to_string()))
        .collect();
    assert_eq!(state_exits(&lockstep), expected);
    assert_eq!(state_exits(&realtime), expected);
    assert!(wall > Duration::from_secs(3), "real time: {wall:?}");
}
