//! Crash-safe resume: a run whose runtime is killed with SIGKILL goes on
//! with `mission resume JOURNAL` against the robot (here `sim serve`) that
//! kept running, and reaches its goal; the joined journal is gapless.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use mission_e2e::{Proc, example_plugin, free_port, mission_cmd, root, sim_bin};
use serde_json::Value;

fn events(path: &Path) -> Vec<Value> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

fn wait_for(journal: &Path, what: impl Fn(&[Value]) -> bool) {
    let end = Instant::now() + Duration::from_secs(60);
    while !what(&events(journal)) {
        assert!(Instant::now() < end, "timed out waiting on {}", journal.display());
        std::thread::sleep(Duration::from_millis(10));
    }
}

fn assert_gapless(events: &[Value]) {
    for (i, e) in events.iter().enumerate() {
        assert_eq!(e["seq"], i as u64, "gap at {i}");
    }
}

#[test]
fn namo_killed_mid_run_is_resumed_against_the_simulator_and_reaches_the_goal() {
    let dir = tempfile::tempdir().unwrap();
    let journal = dir.path().join("namo.jsonl");
    let sim_port = free_port();
    let mut sim = Command::new(sim_bin())
        .args(["serve", "namo-exp1", "--clock", "lockstep", "--max-seconds", "300"])
        .args(["--listen", &format!("tcp/127.0.0.1:{sim_port}")])
        .stdout(Stdio::piped())
        .spawn()
        .expect("sim starts");
    let mut line = String::new();
    BufReader::new(sim.stdout.take().unwrap()).read_line(&mut line).unwrap();
    assert!(line.contains("serving"), "{line}");
    let _sim = Proc(sim);
    let connect = format!("tcp/127.0.0.1:{sim_port}");
    let listen = format!("tcp/127.0.0.1:{}", free_port());
    let run = mission_cmd()
        .current_dir(root())
        .args(["run", "missions/namo.yaml", "-q", "--run-id", "namo-resume"])
        .args(["--connect", &connect, "--listen", &listen, "--journal"])
        .arg(&journal)
        .stdout(Stdio::null())
        .spawn()
        .expect("mission starts");
    let mut run = Proc(run);
    // Kill it while it drives to the second table (after it has learned
    // that the first one is static): the blackboard holds what it learned.
    wait_for(&journal, |ev| {
        ev.iter()
            .filter(|e| e["event"] == "state_entered" && e["state"] == "namo/namo_action/nav_to_pt")
            .count()
            >= 2
            && ev.last().is_some_and(|e| e["event"] == "skill_feedback")
    });
    let killed = std::process::Command::new("kill")
        .args(["-KILL", &run.0.id().to_string()])
        .status()
        .expect("kill");
    assert!(killed.success());
    let _ = run.0.wait();
    let before = events(&journal);
    assert!(!before.iter().any(|e| e["event"] == "mission_finished"));
    let out = mission_cmd()
        .current_dir(root())
        .arg("resume")
        .arg(&journal)
        .args(["-q", "--connect", &connect, "--listen", &listen])
        .output()
        .expect("resume");
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let all = events(&journal);
    assert_gapless(&all);
    let resumed = all
        .iter()
        .find(|e| e["event"] == "mission_resumed")
        .expect("mission_resumed");
    assert_eq!(resumed["run"], "namo-resume");
    assert_eq!(resumed["seq"], before.len() as u64);
    assert!(
        resumed["data"]["states"]
            .as_array()
            .is_some_and(|s| s.iter().any(|x| x == "namo/namo_action/nav_to_pt")),
        "{resumed}"
    );
    let end = all.last().unwrap();
    assert_eq!(end["event"], "mission_finished");
    assert_eq!(end["outcome"], "reached");
    // After the resume the mission goes on to learn the pivot and open the
    // doorway.
    let after: Vec<&Value> = all.iter().skip(before.len()).collect();
    assert!(
        after
            .iter()
            .any(|e| e["state"] == "namo/namo_action/clear" && e["outcome"] == "opened")
    );
}

#[test]
fn a_journal_cut_mid_line_resumes_and_a_finished_run_is_refused() {
    let dir = tempfile::tempdir().unwrap();
    let journal = dir.path().join("demo.jsonl");
    let run = mission_cmd()
        .current_dir(root())
        .args(["run", "missions/demo.yaml", "-q", "--run-id", "demo-resume"])
        .args(["--listen", &format!("tcp/127.0.0.1:{}", free_port()), "--journal"])
        .arg(&journal)
        .stdout(Stdio::null())
        .spawn()
        .expect("mission starts");
    let mut run = Proc(run);
    wait_for(&journal, |ev| ev.iter().any(|e| e["state"] == "demo/drive/move/go"));
    let _ = run.0.kill();
    let _ = run.0.wait();
    // What a process killed inside write(2) leaves: half a line.
    {
        use std::io::Write;
        let mut f = std::fs::OpenOptions::new().append(true).open(&journal).unwrap();
        f.write_all(br#"{"seq":999,"time":"2026-"#).unwrap();
    }
    let resume = |j: &Path| {
        mission_cmd()
            .current_dir(root())
            .arg("resume")
            .arg(j)
            .args(["-q", "--listen", &format!("tcp/127.0.0.1:{}", free_port())])
            .output()
            .expect("resume")
    };
    let out = resume(&journal);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let all = events(&journal);
    assert_gapless(&all);
    assert_eq!(
        std::fs::read_to_string(&journal).unwrap().lines().count(),
        all.len(),
        "the torn line is gone"
    );
    assert_eq!(all.last().unwrap()["outcome"], "succeeded");
    let again = resume(&journal);
    assert_eq!(again.status.code(), Some(2));
    assert!(
        String::from_utf8_lossy(&again.stderr).contains("already finished"),
        "{}",
        String::from_utf8_lossy(&again.stderr)
    );
}

#[test]
fn a_run_killed_with_sigkill_keeps_every_exit_before_the_state_it_was_in() {
    // Four hundred states that end at once, then one that waits: the
    // journal buffers exits and writes each with the next entry, so what
    // a kill -9 leaves must still hold every exit and the last entry.
    const N: usize = 400;
    let dir = tempfile::tempdir().unwrap();
    let mut yaml = String::from("version: 1\nname: chain\noutcomes: [ok]\nsuccess: [ok]\ninitial: s0\nstates:\n");
    for i in 0..N {
        yaml += &format!("  s{i}: {{skill: Noop, transitions: {{done: s{}}}}}\n", i + 1);
    }
    yaml +=
        &format!("  s{N}: {{skill: Sleep, params: {{seconds: 60, report_every: 30}}, transitions: {{done: ok}}}}\n");
    let mission = dir.path().join("chain.yaml");
    std::fs::write(&mission, yaml).unwrap();
    let journal = dir.path().join("chain.jsonl");
    let run = mission_cmd()
        .args(["--no-workspace-plugins", "--plugins"])
        .arg(example_plugin())
        .arg("run")
        .arg(&mission)
        .args(["-q", "--listen", &format!("tcp/127.0.0.1:{}", free_port()), "--journal"])
        .arg(&journal)
        .stdout(Stdio::null())
        .spawn()
        .expect("mission starts");
    let mut run = Proc(run);
    let last = format!("chain/s{N}");
    wait_for(&journal, |ev| {
        ev.iter().any(|e| e["event"] == "state_entered" && e["state"] == last)
    });
    let killed = Command::new("kill")
        .args(["-KILL", &run.0.id().to_string()])
        .status()
        .expect("kill");
    assert!(killed.success());
    let _ = run.0.wait();
    let text = std::fs::read_to_string(&journal).unwrap();
    let all: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("whole lines"))
        .collect();
    assert_gapless(&all);
    for i in 0..N {
        let state = format!("chain/s{i}");
        assert!(
            all.iter()
                .any(|e| e["event"] == "state_exited" && e["state"] == state && e["outcome"] == "done"),
            "the exit of {state} is missing"
        );
    }
    assert!(!all.iter().any(|e| e["event"] == "mission_finished"));
}
