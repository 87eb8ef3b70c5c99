//! The `mission` command end to end: exit codes, journal, graph, schema,
//! replay, Ctrl-C.

use std::process::Stdio;
use std::time::{Duration, Instant};

use mission_e2e::{mission_cmd, mission_out};
use mission_runtime::engine::events::{Kind, read_journal};

#[test]
fn run_demo_succeeds_and_writes_a_gapless_journal() {
    let dir = tempfile::tempdir().expect("tmp");
    let journal = dir.path().join("demo.jsonl");
    let out = mission_cmd()
        .args(["run", "missions/demo.yaml", "--seed", "5", "--journal"])
        .arg(&journal)
        .output()
        .expect("run");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        out.status.code(),
        Some(0),
        "{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("-> demo/drive/move/go  [Sleep]"), "{stdout}");
    assert!(stdout.contains("demo: succeeded (success)"), "{stdout}");
    let ev = read_journal(&journal).expect("journal");
    for (i, e) in ev.iter().enumerate() {
        assert_eq!(e.seq, i as u64, "seq must be gapless from 0");
    }
    assert_eq!(ev[0].event, Kind::MissionStarted);
    let last = ev.last().expect("events");
    assert_eq!(last.event, Kind::MissionFinished);
    assert_eq!(last.outcome.as_deref(), Some("succeeded"));
    assert!(ev.iter().any(|e| e.event == Kind::SkillFeedback));
    assert!(
        ev.iter()
            .any(|e| e.event == Kind::BlackboardSet && e.key.as_deref() == Some("goal"))
    );

    let replay = mission_out(&["replay", journal.to_str().expect("utf8")]);
    assert_eq!(replay.status.code(), Some(0));
    let text = String::from_utf8_lossy(&replay.stdout);
    assert!(
        text.contains("mission finished: succeeded") && text.contains(", 0 gap(s)"),
        "{text}"
    );
}

#[test]
fn a_failure_outcome_exits_1_and_invalid_input_exits_2() {
    let dir = tempfile::tempdir().expect("tmp");
    let f = dir.path().join("fail.yaml");
    std::fs::write(
        &f,
        "version: 1\nname: f\noutcomes: [ok, failed]\nsuccess: [ok]\ninitial: a\nstates:\n  a: {skill: Fail, transitions: {error: failed}}\n",
    )
    .expect("write");
    let j = dir.path().join("j.jsonl");
    let out = mission_cmd()
        .arg("run")
        .arg(&f)
        .arg("--journal")
        .arg(&j)
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(1));
    let bad = mission_out(&["run", "tests/missions/invalid-params.yaml"]);
    assert_eq!(bad.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&bad.stderr).contains("nothing was run"));
    let bad_set = mission_cmd()
        .args(["run", "missions/demo.yaml", "--set", "no_equals_sign", "--journal"])
        .arg(dir.path().join("k.jsonl"))
        .output()
        .expect("run");
    assert_eq!(bad_set.status.code(), Some(2));
}

#[test]
fn ctrl_c_halts_the_skills_and_exits_130() {
    let dir = tempfile::tempdir().expect("tmp");
    let f = dir.path().join("long.yaml");
    std::fs::write(
        &f,
        "version: 1\nname: long\noutcomes: [ok]\nsuccess: [ok]\ninitial: a\nstates:\n  a: {skill: Sleep, params: {seconds: 60}, transitions: {done: ok}}\n",
    )
    .expect("write");
    let j = dir.path().join("j.jsonl");
    let mut child = mission_cmd()
        .arg("run")
        .arg(&f)
        .arg("--journal")
        .arg(&j)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .expect("spawn");
    let t = Instant::now();
    while !std::fs::read_to_string(&j)
        .unwrap_or_default()
        .contains("state_entered")
    {
        assert!(t.elapsed() < Duration::from_secs(20), "mission did not start");
        std::thread::sleep(Duration::from_millis(20));
    }
    let kill = std::process::Command::new("kill")
        .args(["-INT", &child.id().to_string()])
        .status()
        .expect("kill");
    assert!(kill.success());
    let t = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().expect("wait") {
            break s;
        }
        if t.elapsed() > Duration::from_secs(10) {
            let _ = child.kill();
            panic!("mission did not stop after SIGINT");
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    assert_eq!(status.code(), Some(130));
    let ev = read_journal(&j).expect("journal");
    assert!(
        ev.iter()
            .any(|e| e.event == Kind::StateExited && e.halted == Some(true))
    );
    assert_eq!(ev.last().and_then(|e| e.outcome.as_deref()), Some("interrupted"));
}

#[test]
fn graph_prints_dot_with_clusters_and_labelled_transitions() {
    let out = mission_out(&["graph", "missions/demo.yaml"]);
    assert_eq!(out.status.code(), Some(0));
    let dot = String::from_utf8_lossy(&out.stdout);
    assert!(dot.starts_with("digraph \"demo\""), "{dot}");
    assert!(dot.contains("subgraph \"cluster_demo/drive\""), "{dot}");
    assert!(dot.contains("(concurrent, first)"), "{dot}");
    assert!(
        dot.contains("\"demo/drive/plan\" -> \"demo/drive/move/__entry\" [label=\"done\"]"),
        "{dot}"
    );
}

#[test]
fn schema_describes_the_format_and_each_skill() {
    let out = mission_out(&["schema"]);
    assert_eq!(out.status.code(), Some(0));
    let s: serde_json::Value = serde_json::from_slice(&out.stdout).expect("schema is JSON");
    assert_eq!(s["properties"]["version"]["const"], 1);
    let skills = &s["definitions"]["state"]["properties"]["skill"]["enum"];
    assert!(skills.as_array().expect("enum").iter().any(|v| v == "Sleep"));
    let conds = s["definitions"]["state"]["allOf"].as_array().expect("conditions");
    let sleep = conds
        .iter()
        .find(|c| c["if"]["properties"]["skill"]["const"] == "Sleep")
        .expect("Sleep condition");
    assert!(sleep["then"]["properties"]["params"]["properties"]["seconds"].is_object());
    // The robot interface's messages, by the names the page uses.
    let out = mission_out(&["schema", "--robot-interface"]);
    assert_eq!(out.status.code(), Some(0));
    let ri: serde_json::Value = serde_json::from_slice(&out.stdout).expect("schemas are JSON");
    assert_eq!(ri.as_object().map(|o| o.len()), Some(robot_interface::schemas().len()));
    assert!(ri["Twist"]["properties"]["v"].is_object() && ri["HandState"]["properties"]["joints"].is_object());
    // The editor schema and the validator agree on which results exist.
    let random = conds
        .iter()
        .find(|c| c["if"]["properties"]["skill"]["const"] == "Random")
        .expect("Random condition");
    assert_eq!(
        random["then"]["properties"]["results"]["propertyNames"]["enum"],
        serde_json::json!(["value"])
    );
}

/// With nothing running, `mission ls` says so and succeeds, at once; it
/// used to wait 3 s for zenoh and exit 2 with a connection timeout.
#[test]
fn ls_with_nothing_running_says_no_runs() {
    let port = mission_e2e::free_port();
    let t0 = std::time::Instant::now();
    let out = mission_e2e::mission_out(&["ls", "--connect", &format!("tcp/127.0.0.1:{port}")]);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(stdout.contains("no runs visible"), "{stdout}");
    assert!(t0.elapsed() < std::time::Duration::from_secs(2), "{:?}", t0.elapsed());
}

#[test]
fn concurrent_runs_on_one_machine_are_all_listed_and_each_drives_its_own_robot() {
    // Three real-time runs with the default network settings: the first on
    // 7447 (or an earlier test's run there), the others join it. Each has
    // its own embedded `robots/base`; none may drive another's.
    let dir = tempfile::tempdir().expect("tmp");
    let ids = ["concurrent-1", "concurrent-2", "concurrent-3"];
    let mut runs: Vec<mission_e2e::Proc> = ids
        .iter()
        .map(|id| {
            let p = mission_cmd()
                .args([
                    "run",
                    "missions/room.yaml",
                    "--sim-clock",
                    "realtime",
                    "-q",
                    "--run-id",
                    id,
                ])
                .arg("--journal")
                .arg(dir.path().join(format!("{id}.jsonl")))
                .stdout(Stdio::null())
                .stderr(Stdio::null())
                .spawn()
                .expect("run starts");
            std::thread::sleep(Duration::from_millis(300));
            mission_e2e::Proc(p)
        })
        .collect();
    let end = Instant::now() + Duration::from_secs(6);
    let listed = loop {
        let ls = String::from_utf8_lossy(&mission_out(&["ls"]).stdout).into_owned();
        if ids.iter().all(|id| ls.contains(&format!("{id}  mission room"))) || Instant::now() > end {
            break ls;
        }
        std::thread::sleep(Duration::from_millis(200));
    };
    for id in ids {
        assert!(
            listed.contains(&format!("{id}  mission room")),
            "{id} not listed:\n{listed}"
        );
    }
    for (p, id) in runs.iter_mut().zip(ids) {
        let code = mission_e2e::wait_exit(p, Duration::from_secs(40));
        let events = read_journal(&dir.path().join(format!("{id}.jsonl"))).expect("journal");
        let last = events.last().expect("events");
        assert_eq!(
            (code, last.outcome.as_deref()),
            (0, Some("done")),
            "{id}: each run pushes its own box to the goal"
        );
    }
}

#[test]
fn a_journal_that_cannot_be_written_is_said_last_and_in_the_exit_status() {
    // /dev/full: every write fails with "No space left on device".
    let listen = format!("tcp/127.0.0.1:{}", mission_e2e::free_port());
    let out = mission_e2e::mission_out(&[
        "run",
        "missions/examples/count.yaml",
        "--listen",
        &listen,
        "--journal",
        "/dev/full",
    ]);
    assert_eq!(out.status.code(), Some(3), "{}", String::from_utf8_lossy(&out.stderr));
    let stdout = String::from_utf8_lossy(&out.stdout);
    let last = stdout.lines().rev().find(|l| !l.trim().is_empty()).unwrap_or_default();
    assert!(
        last.contains("journal /dev/full is INCOMPLETE: a write failed (No space left on device"),
        "{last}"
    );
    assert!(last.contains("event(s) not written; the run was halted"), "{last}");
}

/// `mission run missions/examples/patrol.yaml` (a journal of about 18 KB)
/// with its journal's writes failing past 8 KiB, as on a full disk (the
/// runtime's test hook `MISSION_JOURNAL_FAULT_AFTER`: a tmpfs needs a
/// mount, and a file size limit stops the plugins' in-memory copies too).
fn run_with_journal_limit(journal: &std::path::Path, extra: &[&str]) -> std::process::Output {
    let listen = format!("tcp/127.0.0.1:{}", mission_e2e::free_port());
    let mut args = vec![
        "run",
        "missions/examples/patrol.yaml",
        "--listen",
        &listen,
        "--journal",
        journal.to_str().expect("utf8"),
    ];
    args.extend(extra);
    mission_e2e::mission_cmd()
        .args(&args)
        .env("MISSION_JOURNAL_FAULT_AFTER", "8192")
        .output()
        .expect("mission runs")
}

/// [`run_with_journal_limit`], which must exit 3 (an incomplete journal):
/// its standard output and last line.
fn incomplete_run(journal: &std::path::Path, extra: &[&str]) -> (String, String) {
    let out = run_with_journal_limit(journal, extra);
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    assert_eq!(
        out.status.code(),
        Some(3),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let last = stdout
        .lines()
        .rev()
        .find(|l| !l.trim().is_empty())
        .unwrap_or_default()
        .to_owned();
    (stdout, last)
}

/// Every line of the journal is a whole event, and there are `n` of them.
fn whole_lines(journal: &std::path::Path) -> usize {
    let text = std::fs::read_to_string(journal).expect("journal");
    assert!(
        text.is_empty() || text.ends_with('\n'),
        "a torn last line: {:?}",
        &text[text.len().saturating_sub(80)..]
    );
    for (i, line) in text.lines().enumerate() {
        serde_json::from_str::<serde_json::Value>(line).unwrap_or_else(|e| panic!("line {}: {e}: {line}", i + 1));
    }
    text.lines().count()
}

#[test]
fn a_disk_filling_mid_run_halts_it_and_leaves_whole_lines() {
    let dir = tempfile::tempdir().expect("tempdir");
    let journal = dir.path().join("patrol.jsonl");
    let (stdout, last) = incomplete_run(&journal, &[]);
    assert!(last.starts_with("patrol: aborted (failure); journal "), "{last}");
    assert!(
        last.contains("is INCOMPLETE: a write failed (No space left on device"),
        "{last}"
    );
    assert!(last.ends_with("event(s) not written; the run was halted"), "{last}");
    // The trace (and every monitor) was told, and the run halted.
    assert!(stdout.contains("FAULT: journal"), "{stdout}");
    assert!(stdout.contains("halting the run (--on-journal-error halt)"), "{stdout}");
    let lines = whole_lines(&journal);
    assert!(lines > 5, "{lines} lines");
    assert!(std::fs::metadata(&journal).expect("journal").len() <= 8192);
}

#[test]
fn on_journal_error_continue_goes_on_and_says_so() {
    let dir = tempfile::tempdir().expect("tempdir");
    let journal = dir.path().join("patrol.jsonl");
    let (stdout, last) = incomplete_run(&journal, &["--on-journal-error", "continue"]);
    assert!(last.starts_with("patrol: low_battery (success); journal "), "{last}");
    assert!(
        last.ends_with("event(s) not written; the run went on without it"),
        "{last}"
    );
    assert!(stdout.contains("the run goes on without a record"), "{stdout}");
    // The count on the last line is what the file lacks.
    let n: usize = last
        .split("; ")
        .find_map(|p| p.strip_suffix(" event(s) not written"))
        .and_then(|n| n.parse().ok())
        .expect("a count");
    let written = whole_lines(&journal);
    let full = {
        let j = dir.path().join("full.jsonl");
        let o = mission_e2e::mission_out(&[
            "run",
            "missions/examples/patrol.yaml",
            "--listen",
            &format!("tcp/127.0.0.1:{}", mission_e2e::free_port()),
            "--journal",
            j.to_str().expect("utf8"),
        ]);
        assert_eq!(o.status.code(), Some(0));
        whole_lines(&j)
    };
    // The run without a limit has the same events, plus none for the fault.
    assert_eq!(
        written + n,
        full + 1,
        "{written} written + {n} lost vs {full} in a whole run"
    );
}

#[test]
fn journal_reserve_finds_a_full_disk_before_anything_runs() {
    let dir = tempfile::tempdir().expect("tempdir");
    let journal = dir.path().join("r.jsonl");
    let listen = format!("tcp/127.0.0.1:{}", mission_e2e::free_port());
    let j = journal.to_str().expect("utf8");
    let out = mission_e2e::mission_out(&[
        "run",
        "missions/examples/count.yaml",
        "--listen",
        &listen,
        "--journal",
        j,
        "--journal-reserve",
        "1EiB",
    ]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("cannot reserve 1152921504606846976 bytes for the journal"),
        "{stderr}"
    );
    assert!(stderr.contains("nothing was run"), "{stderr}");
    assert!(!String::from_utf8_lossy(&out.stdout).contains("->"), "a state ran");
    // A reservation that fits: the run goes on, the file holds its lines
    // only, synced at every state.
    let out = mission_e2e::mission_out(&[
        "run",
        "missions/examples/count.yaml",
        "--listen",
        &listen,
        "--journal",
        j,
        "--journal-reserve",
        "1MiB",
        "--journal-sync",
        "state",
    ]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(whole_lines(&journal) > 5);
    assert!(std::fs::metadata(&journal).expect("journal").len() < 1 << 20);
}
