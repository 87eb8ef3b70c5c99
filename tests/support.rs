//! Helpers shared by the end-to-end tests: where the binary and the
//! plugins are, and how to run missions in-process. Reading a NAMO journal
//! back and the headless browser are in `mission_experiments` (a
//! dev-dependency), shared with the experiments.

#[path = "schemas.rs"]
pub mod schemas;

#[path = "proxy.rs"]
pub mod proxy;

use std::path::{Path, PathBuf};
use std::process::Output;

pub use mission_experiments::{free_port, mission_bin, mission_cmd, root, target_dir};
use mission_runtime::engine::events::{Bus, Event, Memory, Sink};
use mission_runtime::engine::executor::{Executor, RunOptions, RunSummary};
use mission_runtime::model::mission::{Mission, load_str};
use mission_runtime::plugins::plugin::{Registry, Search};

/// The `sim` binary built with this test run.
pub fn sim_bin() -> PathBuf {
    let p = target_dir().join(format!("sim{}", std::env::consts::EXE_SUFFIX));
    assert!(p.is_file(), "{} is not built", p.display());
    p
}

/// Newest copy of a workspace cdylib (`lib{name}.so`) in the build output.
pub fn cdylib(name: &str) -> PathBuf {
    let file = format!("{}{name}{}", std::env::consts::DLL_PREFIX, std::env::consts::DLL_SUFFIX);
    let t = target_dir();
    [t.join(&file), t.join("deps").join(&file)]
        .into_iter()
        .filter(|p| p.is_file())
        .max_by_key(|p| p.metadata().and_then(|m| m.modified()).ok())
        .unwrap_or_else(|| panic!("{file} is not built in {}", t.display()))
}

/// The example plugin's library.
pub fn example_plugin() -> PathBuf {
    cdylib("mission_plugin_example")
}

/// A registry with just the example plugin.
pub fn registry() -> Registry {
    let mut reg = Registry::load(&Search {
        paths: vec![example_plugin()],
        workspace: false,
    });
    reg.worlds = mission_runtime::cli::embedded::world_names();
    assert!(reg.problems.is_empty(), "{:?}", reg.problems);
    assert!(reg.skills.contains_key("Sleep"), "example plugin not loaded");
    reg
}

/// Loads a mission from text, panicking with the rendered report if invalid.
pub fn mission(reg: &Registry, yaml: &str) -> Mission {
    match load_str(Path::new("test.yaml"), yaml, Some(reg)) {
        Ok(l) => l.mission,
        Err(r) => panic!("invalid test mission:\n{r}"),
    }
}

/// An executor for `m` whose events are collected in memory, so a test
/// can drive it through its handle and read what happened.
pub fn recorded<'a>(reg: &'a Registry, m: &'a Mission, seed: u64) -> (Executor<'a>, Memory) {
    let mem = Memory::default();
    let sinks: Vec<Box<dyn Sink>> = vec![Box::new(mem.clone())];
    (Executor::new(m, reg, Bus::new(sinks), options(seed)), mem)
}

/// Runs a mission in-process, returning its summary and every event.
pub fn run(reg: &Registry, m: &Mission, seed: u64) -> (RunSummary, Vec<Event>) {
    let (exec, mem) = recorded(reg, m, seed);
    let s = exec.run();
    (s, mem.events())
}

/// A registry with every plugin of this workspace (what the shipped
/// missions use).
pub fn full_registry() -> Registry {
    let mut reg = Registry::load(&Search {
        paths: vec![
            example_plugin(),
            cdylib("mission_plugin_base"),
            cdylib("mission_plugin_namo"),
            cdylib("mission_plugin_hand"),
            cdylib("mission_plugin_rope"),
        ],
        workspace: false,
    });
    assert!(reg.problems.is_empty(), "{:?}", reg.problems);
    assert!(reg.skills.contains_key("ManipulateRope"), "rope plugin not loaded");
    assert!(reg.skills.contains_key("DriveTo"), "base plugin not loaded");
    assert!(reg.skills.contains_key("Clear"), "NAMO plugin not loaded");
    assert!(reg.skills.contains_key("RollObject"), "hand plugin not loaded");
    reg.worlds = mission_runtime::cli::embedded::world_names();
    reg
}

/// Run options with a seed.
pub fn options(seed: u64) -> RunOptions {
    RunOptions {
        seed,
        run_id: "test-run".to_owned(),
        overrides: Vec::new(),
        net: None,
        halt_grace: None,
        resume: None,
        world: None,
        map: None,
        robots: None,
        clock: None,
        link_grace: None,
    }
}

/// A child process that is killed, if still running, when dropped (a
/// failed assertion must not leave it behind).
#[derive(Debug)]
pub struct Proc(pub std::process::Child);

impl Drop for Proc {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Runs `mission ARGS...` and returns its output.
pub fn mission_out(args: &[&str]) -> Output {
    mission_cmd().args(args).output().expect("run mission")
}

/// Each state's outcome from a journal's events, in order: `(path, outcome)`.
pub fn state_exits(events: &[serde_json::Value]) -> Vec<(String, String)> {
    events
        .iter()
        .filter(|e| e["event"] == "state_exited")
        .map(|e| {
            let s = e["state"].as_str().unwrap_or_default();
            (s.to_string(), e["outcome"].as_str().unwrap_or_default().to_string())
        })
        .collect()
}

/// A journal's lines as JSON, as far as they are written (a run still
/// going, or a line cut by a kill, reads as what parses).
pub fn journal_json(path: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(path)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str(l).ok())
        .collect()
}

/// Polls `f` every 20 ms until it is true; panics naming `what` after
/// `timeout`.
pub fn wait_for(what: &str, timeout: std::time::Duration, mut f: impl FnMut() -> bool) {
    let end = std::time::Instant::now() + timeout;
    while !f() {
        assert!(std::time::Instant::now() < end, "timed out waiting for {what}");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// Waits for `p` to exit; its exit code (-1 for a signal). Panics after
/// `timeout`.
pub fn wait_exit(p: &mut Proc, timeout: std::time::Duration) -> i32 {
    let end = std::time::Instant::now() + timeout;
    loop {
        if let Some(s) = p.0.try_wait().expect("wait") {
            return s.code().unwrap_or(-1);
        }
        assert!(std::time::Instant::now() < end, "process did not exit in {timeout:?}");
        std::thread::sleep(std::time::Duration::from_millis(20));
    }
}

/// A finished command's exit code (-1 for a signal) and its stdout and
/// stderr together, for asserting on what a user would see.
pub fn code_and_text(out: &Output) -> (i32, String) {
    (
        out.status.code().unwrap_or(-1),
        format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ),
    )
}

/// The errors of a mission that must not load (with the example plugin), as
/// `LINE:COL message`.
pub fn load_errors(yaml: &str) -> Vec<String> {
    let reg = registry();
    match load_str(Path::new("t.yaml"), yaml, Some(&reg)) {
        Ok(_) => Vec::new(),
        Err(r) => r
            .diagnostics
            .iter()
            .filter(|d| d.severity == mission_runtime::model::diag::Severity::Error)
            .map(|d| format!("{}:{} {}", d.pos.line, d.pos.col, d.message))
            .collect(),
    }
}

/// True when one of `errs` is at `at` (`LINE:COL`) and says `text`.
pub fn has_error(errs: &[String], at: &str, text: &str) -> bool {
    errs.iter()
        .any(|e| e.starts_with(&format!("{at} ")) && e.contains(text))
}

/// Asserts that every `(at, text)` is among `errs` ([`has_error`]).
pub fn assert_errors(errs: &[String], want: &[(&str, &str)]) {
    for (at, text) in want {
        assert!(has_error(errs, at, text), "no error at {at} saying {text:?}: {errs:#?}");
    }
}

/// `sim serve room` on `tcp/127.0.0.1:PORT` with `clock` (`lockstep` or
/// `realtime`), once it says it serves; it ends by itself after
/// `max_seconds`.
pub fn serve_room(port: u16, clock: &str, max_seconds: u32) -> Proc {
    use std::io::BufRead as _;
    let mut c = std::process::Command::new(sim_bin())
        .args([
            "serve",
            "room",
            "--clock",
            clock,
            "--max-seconds",
            &max_seconds.to_string(),
        ])
        .args(["--listen", &format!("tcp/127.0.0.1:{port}")])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("sim starts");
    let mut line = String::new();
    std::io::BufReader::new(c.stdout.take().expect("piped"))
        .read_line(&mut line)
        .expect("sim's first line");
    assert!(line.contains("serving"), "{line}");
    Proc(c)
}
