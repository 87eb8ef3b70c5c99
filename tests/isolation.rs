//! Skills that cannot take the runtime down: a fixture plugin whose skills
//! segfault, abort, exit, run out of memory or ignore their halt, run
//! through the `mission` binary. Every run must end with
//! `mission_finished`, a gapless journal naming the cause, and the
//! documented exit status; sibling branches go on; `retry` works; plugin
//! files that crash the loader are skipped with their reason.

use std::path::{Path, PathBuf};
use std::process::Output;
use std::time::{Duration, Instant};

use mission_e2e::{cdylib, example_plugin, mission_cmd};
use serde_json::Value;

fn crash_plugin() -> PathBuf {
    cdylib("crash_plugin")
}

/// Runs `yaml` with the crash and example plugins; returns the output and
/// the journal.
fn run(dir: &Path, yaml: &str, extra: &[&str]) -> (Output, Vec<Value>) {
    let file = dir.join("m.yaml");
    std::fs::write(&file, yaml).unwrap();
    let journal = dir.join("j.jsonl");
    let out = command(&[crash_plugin(), example_plugin()], &file, &journal, extra)
        .output()
        .expect("run mission");
    (out, journal_of(&journal))
}

/// `mission run FILE` with only `plugins`, journaling to `journal`.
fn command(plugins: &[PathBuf], file: &Path, journal: &Path, extra: &[&str]) -> std::process::Command {
    let _ = std::fs::remove_file(journal);
    let mut c = mission_cmd();
    c.arg("--no-workspace-plugins");
    for p in plugins {
        c.arg("--plugins").arg(p);
    }
    c.arg("run")
        .arg(file)
        .args(["-q", "--journal"])
        .arg(journal)
        .args(["--listen", &format!("tcp/127.0.0.1:{}", mission_e2e::free_port())])
        .args(extra);
    c
}

/// Starts `mission run FILE` with `plugins` in the background.
fn spawn(plugins: &[PathBuf], file: &Path, journal: &Path, extra: &[&str]) -> std::process::Child {
    command(plugins, file, journal, extra)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("start mission")
}

/// Waits until the run has entered its first state.
fn wait_started(journal: &Path) {
    let end = Instant::now() + Duration::from_secs(20);
    while !std::fs::read_to_string(journal)
        .unwrap_or_default()
        .contains("state_entered")
    {
        assert!(Instant::now() < end, "the run never started");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Waits for `child` to end by itself, at most `within`.
fn wait_exit(child: &mut std::process::Child, within: Duration, what: &str) -> std::process::ExitStatus {
    let t = Instant::now();
    loop {
        if let Some(s) = child.try_wait().expect("wait") {
            return s;
        }
        assert!(t.elapsed() < within, "{what} did not end the run");
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn journal_of(path: &Path) -> Vec<Value> {
    let text = std::fs::read_to_string(path).unwrap_or_default();
    let events: Vec<Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).expect("journal line"))
        .collect();
    for (i, e) in events.iter().enumerate() {
        assert_eq!(e["seq"], i as u64, "journal has a gap at {i}: {text}");
    }
    events
}

fn finished(events: &[Value]) -> &Value {
    let last = events.last().expect("a journal");
    assert_eq!(
        last["event"], "mission_finished",
        "the journal ends without mission_finished: {events:?}"
    );
    last
}

fn exit_of<'a>(events: &'a [Value], state: &str) -> &'a Value {
    events
        .iter()
        .rev()
        .find(|e| e["event"] == "state_exited" && e["state"] == state)
        .unwrap_or_else(|| panic!("{state} never exited: {events:?}"))
}

fn crash_beside_sibling(skill: &str) -> String {
    format!(
        r#"version: 1
name: crash
outcomes: [survived, failed]
success: [survived]
initial: both
states:
  both:
    concurrent:
      mode: all
      branches:
        crash: {{skill: {skill}}}
        sibling: {{skill: Sleep, params: {{seconds: 0.3}}}}
      outcome_map:
        survived: {{crash: error, sibling: done}}
      otherwise: failed
    transitions: {{survived: survived, failed: failed}}
"#
    )
}

#[test]
fn a_skill_that_dies_fails_its_state_and_nothing_else() {
    let dir = tempfile::tempdir().unwrap();
    for (skill, cause) in [
        ("Segfault", "SIGSEGV"),
        ("Abort", "SIGABRT"),
        ("Oom", "out of memory"),
        ("Exit, params: {code: 3}", "exit 3"),
        ("Exit, params: {code: 0}", "exit 0"),
    ] {
        let (out, events) = run(dir.path(), &crash_beside_sibling(skill), &[]);
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{skill}: {stderr}");
        let crash = exit_of(&events, "crash/both/crash");
        assert_eq!(crash["outcome"], "error", "{skill}");
        let msg = crash["message"].as_str().unwrap_or_default();
        assert!(
            msg.contains("host process died") && msg.contains(cause),
            "{skill}: {msg}"
        );
        assert_eq!(exit_of(&events, "crash/both/sibling")["outcome"], "done", "{skill}");
        let end = finished(&events);
        assert_eq!(end["outcome"], "survived", "{skill}");
    }
}

#[test]
fn a_crashed_state_is_retried_with_a_fresh_host() {
    let dir = tempfile::tempdir().unwrap();
    let yaml = r#"version: 1
name: retry
outcomes: [ok, failed]
success: [ok]
initial: flaky
states:
  flaky:
    skill: CrashOnce
    retry: 1
    transitions: {done: ok, error: failed}
"#;
    let (out, events) = run(dir.path(), yaml, &[]);
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let exits: Vec<&Value> = events.iter().filter(|e| e["event"] == "state_exited").collect();
    assert_eq!(exits.len(), 2, "{events:?}");
    assert_eq!(exits[0]["outcome"], "error");
    assert!(exits[0]["message"].as_str().unwrap_or_default().contains("SIGSEGV"));
    assert_eq!(exits[1]["outcome"], "done");
    assert_eq!(exits[1]["attempt"], 1);
    assert_eq!(finished(&events)["outcome"], "ok");
}

const SPIN: &str = r#"version: 1
name: spin
outcomes: [recovered, failed]
success: [recovered]
initial: stuck
states:
  stuck:
    skill: Spin
    timeout: 0.3
    transitions: {done: failed, timeout: after}
  after:
    skill: Sleep
    params: {seconds: 0.05}
    transitions: {done: recovered}
"#;

#[test]
fn a_skill_that_ignores_its_timeout_is_killed_and_the_mission_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let t = Instant::now();
    let (out, events) = run(dir.path(), SPIN, &["--halt-grace", "300ms"]);
    assert!(t.elapsed() < Duration::from_secs(10), "took {:?}", t.elapsed());
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let stuck = exit_of(&events, "spin/stuck");
    assert_eq!(stuck["outcome"], "timeout");
    assert!(
        stuck["message"].as_str().unwrap_or_default().contains("killed"),
        "{stuck}"
    );
    assert_eq!(exit_of(&events, "spin/after")["outcome"], "done");
    assert_eq!(finished(&events)["outcome"], "recovered");
}

#[test]
fn an_inline_skill_that_ignores_its_halt_is_abandoned_and_the_run_still_ends() {
    let dir = tempfile::tempdir().unwrap();
    let t = Instant::now();
    let (out, events) = run(dir.path(), SPIN, &["--halt-grace", "300ms", "--isolation", "inline"]);
    // The skill would spin for 30 s; the run ends after timeout + grace.
    assert!(t.elapsed() < Duration::from_secs(10), "took {:?}", t.elapsed());
    assert_eq!(out.status.code(), Some(1), "{}", String::from_utf8_lossy(&out.stderr));
    let stuck = exit_of(&events, "spin/stuck");
    assert_eq!(stuck["outcome"], "timeout");
    assert!(
        stuck["message"].as_str().unwrap_or_default().contains("abandoned"),
        "{stuck}"
    );
    let end = finished(&events);
    assert_eq!(end["outcome"], "error");
    assert_eq!(end["success"], false);
}

#[test]
fn ctrl_c_ends_a_run_whose_skill_ignores_it_within_the_grace() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("m.yaml");
    std::fs::write(&file, SPIN.replace("timeout: 0.3", "timeout: 60")).unwrap();
    let journal = dir.path().join("j.jsonl");
    for isolation in ["process", "inline"] {
        let plugins = [crash_plugin(), example_plugin()];
        let mut child = spawn(
            &plugins,
            &file,
            &journal,
            &["--halt-grace", "300ms", "--isolation", isolation],
        );
        // Wait until the skill runs, then press Ctrl-C once.
        wait_started(&journal);
        let ok = std::process::Command::new("kill")
            .args(["-INT", &child.id().to_string()])
            .status()
            .expect("kill")
            .success();
        assert!(ok);
        let status = wait_exit(&mut child, Duration::from_secs(10), "Ctrl-C");
        assert_eq!(status.code(), Some(130), "{isolation}");
        let events = journal_of(&journal);
        assert!(
            events
                .iter()
                .any(|e| e["event"] == "command" && e["message"] == "interrupt"),
            "{isolation}: the Ctrl-C is journaled"
        );
        let stuck = exit_of(&events, "spin/stuck");
        assert_eq!(stuck["halted"], true, "{isolation}");
        let why = if isolation == "process" { "killed" } else { "abandoned" };
        assert!(
            stuck["message"].as_str().unwrap_or_default().contains(why),
            "{isolation}: {stuck}"
        );
        assert_eq!(finished(&events)["outcome"], "interrupted", "{isolation}");
    }
}

#[test]
fn plugin_files_that_crash_the_loader_are_skipped_with_their_reason() {
    let dir = tempfile::tempdir().unwrap();
    let good = std::fs::read(example_plugin()).unwrap();
    std::fs::write(dir.path().join("libtruncated_1k.so"), &good[..1024]).unwrap();
    std::fs::write(dir.path().join("libtruncated_64k.so"), &good[..65_536]).unwrap();
    let mut corrupt = good.clone();
    for b in corrupt.iter_mut().skip(64).step_by(7).take(4096) {
        *b ^= 0x5a;
    }
    std::fs::write(dir.path().join("libcorrupt.so"), &corrupt).unwrap();
    std::fs::write(dir.path().join("libnoise.so"), b"not an ELF file at all").unwrap();
    std::fs::copy(crash_plugin(), dir.path().join("libcrash.so")).unwrap();
    for args in [&["skills"][..], &["validate", "missions/demo.yaml"][..]] {
        let out = mission_cmd()
            .arg("--no-workspace-plugins")
            .arg("--plugins")
            .arg(dir.path())
            .arg("--plugins")
            .arg(example_plugin())
            .args(args)
            .output()
            .expect("run mission");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_eq!(out.status.code(), Some(0), "{args:?}: {stderr}");
        for f in ["libtruncated_1k.so", "libtruncated_64k.so", "libnoise.so"] {
            let line = stderr
                .lines()
                .find(|l| l.contains(f))
                .unwrap_or_else(|| panic!("{f} not reported: {stderr}"));
            assert!(
                line.contains("SIGBUS") || line.contains("SIGSEGV") || line.contains("not a loadable"),
                "{line}"
            );
        }
        let noise = stderr.lines().find(|l| l.contains("libnoise.so")).unwrap_or_default();
        assert!(
            noise
                .split("dlopen failed:")
                .nth(1)
                .is_some_and(|why| why.trim().len() > 10),
            "the dlerror text is shown: {noise}"
        );
        if args[0] == "skills" {
            let stdout = String::from_utf8_lossy(&out.stdout);
            assert!(stdout.contains("Segfault") && stdout.contains("Sleep"), "{stdout}");
        }
    }
}

#[test]
fn overwriting_a_plugin_in_place_does_not_crash_a_run_that_holds_it() {
    let dir = tempfile::tempdir().unwrap();
    let plugin = dir.path().join("libmine.so");
    let yaml = dir.path().join("m.yaml");
    std::fs::write(
        &yaml,
        r#"version: 1
name: hold
outcomes: [ok]
success: [ok]
initial: a
states:
  a: {skill: Sleep, params: {seconds: 0.8}, transitions: {done: b}}
  b: {skill: Sleep, params: {seconds: 0.1}, transitions: {done: ok}}
"#,
    )
    .unwrap();
    let good = std::fs::read(example_plugin()).unwrap();
    for isolation in ["process", "inline"] {
        std::fs::write(&plugin, &good).unwrap();
        let journal = dir.path().join(format!("{isolation}.jsonl"));
        let mut child = spawn(
            std::slice::from_ref(&plugin),
            &yaml,
            &journal,
            &["--isolation", isolation],
        );
        wait_started(&journal);
        // What `cp` does: open the same file, truncate it, write new bytes.
        {
            use std::io::Write;
            let mut f = std::fs::OpenOptions::new()
                .write(true)
                .truncate(true)
                .open(&plugin)
                .unwrap();
            f.write_all(&good[..4096]).unwrap();
        }
        let status = wait_exit(&mut child, Duration::from_secs(20), "the run");
        assert_eq!(status.code(), Some(0), "{isolation}");
        let events = journal_of(&journal);
        assert_eq!(finished(&events)["outcome"], "ok", "{isolation}");
    }
}

#[test]
fn a_remote_abort_ends_a_run_whose_skill_ignores_it() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("m.yaml");
    std::fs::write(&file, SPIN.replace("timeout: 0.3", "timeout: 60")).unwrap();
    let journal = dir.path().join("j.jsonl");
    let endpoint = format!("tcp/127.0.0.1:{}", mission_e2e::free_port());
    let plugins = [crash_plugin(), example_plugin()];
    let extra = ["--halt-grace", "300ms", "--run-id", "spin-abort", "--listen", &endpoint];
    let mut child = spawn(&plugins, &file, &journal, &extra);
    wait_started(&journal);
    let out = mission_cmd()
        .args(["control", "spin-abort", "abort", "--connect", &endpoint])
        .output()
        .expect("mission control");
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let status = wait_exit(&mut child, Duration::from_secs(10), "the abort");
    assert_eq!(status.code(), Some(1));
    let events = journal_of(&journal);
    let stuck = exit_of(&events, "spin/stuck");
    assert!(
        stuck["message"].as_str().unwrap_or_default().contains("killed"),
        "{stuck}"
    );
    assert_eq!(finished(&events)["outcome"], "aborted");
}

#[test]
fn a_losing_branch_that_ignores_its_halt_is_killed_and_the_winner_decides() {
    let dir = tempfile::tempdir().unwrap();
    let yaml = r#"version: 1
name: race
outcomes: [won, lost]
success: [won]
initial: race
states:
  race:
    concurrent:
      mode: first
      branches:
        quick: {skill: Sleep, params: {seconds: 0.1}}
        stubborn: {skill: Spin}
    transitions: {done: won, error: lost}
"#;
    let t = Instant::now();
    let (out, events) = run(dir.path(), yaml, &["--halt-grace", "300ms"]);
    assert!(t.elapsed() < Duration::from_secs(10), "took {:?}", t.elapsed());
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let stubborn = exit_of(&events, "race/race/stubborn");
    assert_eq!(stubborn["halted"], true);
    assert!(
        stubborn["message"].as_str().unwrap_or_default().contains("killed"),
        "{stubborn}"
    );
    assert_eq!(finished(&events)["outcome"], "won");
}

#[test]
fn a_host_of_another_protocol_refuses_to_serve() {
    use mission_runtime::plugins::hosting::wire::{PROTOCOL, ToRuntime, read_to_runtime};
    let first_message = |protocol: &str| {
        let out = std::process::Command::new(mission_e2e::mission_bin())
            .arg("skill-host")
            .arg(protocol)
            .arg(example_plugin())
            .arg(example_plugin())
            .stdin(std::process::Stdio::null())
            .output()
            .expect("start a host");
        read_to_runtime(&mut out.stdout.as_slice())
    };
    match first_message("999") {
        Ok(Some(ToRuntime::Refused(why))) => assert!(why.contains("protocol"), "{why}"),
        other => panic!("expected a refusal, got {other:?}"),
    }
    // A matching host says hello with the plugin's manifest.
    match first_message(&PROTOCOL.to_string()) {
        Ok(Some(ToRuntime::Hello(m))) => assert!(String::from_utf8_lossy(&m).contains("\"Sleep\"")),
        other => panic!("expected a hello, got {other:?}"),
    }
}

/// A plugin snapshot that happens to be descriptor 3, the number hosts find
/// it on, still reaches its host (dup2 onto itself keeps close-on-exec; the
/// host then hung in dlopen of whatever took the number). Runs in a child
/// of this test binary, whose descriptor 3 it may take over.
#[test]
fn a_snapshot_on_descriptor_3_still_reaches_its_host() {
    const CHILD: &str = "ISOLATION_FD3_CHILD";
    if std::env::var_os(CHILD).is_some() {
        use mission_runtime::plugins::hosting::client::{Hosted, Snapshot};
        let snap = Snapshot::take(&example_plugin()).unwrap().renumber(3).unwrap();
        assert_eq!(snap.proc_path(), Path::new("/proc/self/fd/3"));
        let (_hosted, manifest) = Hosted::probe(&mission_e2e::mission_bin(), snap).expect("the host loads it");
        assert!(String::from_utf8_lossy(&manifest).contains("Noop"));
        return;
    }
    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .args([
            "--exact",
            "a_snapshot_on_descriptor_3_still_reaches_its_host",
            "--nocapture",
        ])
        .env(CHILD, "1")
        .spawn()
        .unwrap();
    let status = wait_exit(&mut child, Duration::from_secs(90), "the descriptor-3 child");
    assert!(status.success(), "the host did not get its plugin on descriptor 3");
}
