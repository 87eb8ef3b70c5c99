//! The runs of a sweep: each a `mission run` process in lockstep on its
//! own loopback port, `jobs` at a time, read back from its journal.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use serde::Serialize;

use crate::engine::events::{Kind, read_journal};

/// What to sweep.
#[derive(Debug, Clone)]
pub struct SweepPlan {
    /// The mission file.
    pub file: PathBuf,
    /// Seeds, each run once per world.
    pub seeds: Vec<u64>,
    /// Worlds for the embedded simulator (`None`: the mission's own).
    pub worlds: Vec<Option<String>>,
    /// Runs at a time.
    pub jobs: usize,
    /// Where the report, the figure and the journals go.
    pub out: PathBuf,
    /// Arguments passed to every `mission run` (plugins, `--set`,
    /// isolation), before the subcommand's own.
    pub global_args: Vec<String>,
    /// Arguments passed after `run FILE` (`--set`, `--isolation`).
    pub run_args: Vec<String>,
    /// Keep the journals of the successful runs too.
    pub keep_all: bool,
}

/// One run of the sweep, as its journal tells it.
#[derive(Debug, Clone, Serialize)]
pub struct RunRecord {
    /// The world (`None`: the mission's own).
    pub world: Option<String>,
    /// The seed.
    pub seed: u64,
    /// The mission's outcome, if it finished.
    pub outcome: Option<String>,
    /// Whether that outcome is a success.
    pub success: bool,
    /// The run's duration (s, from its journal).
    pub duration: f64,
    /// Every state's exit, in order: (path, outcome).
    pub exits: Vec<(String, String)>,
    /// The journal, while it is kept.
    pub journal: PathBuf,
    /// Why the run has no outcome (its exit status and last lines).
    pub problem: Option<String>,
}

fn safe(s: &str) -> String {
    s.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || c == '-' || c == '_' {
                c
            } else {
                '_'
            }
        })
        .collect()
}

fn one_run(plan: &SweepPlan, exe: &Path, world: Option<&str>, seed: u64) -> RunRecord {
    let name = format!(
        "{}seed-{seed}",
        world.map_or(String::new(), |w| format!("{}-", safe(w)))
    );
    let journal = plan.out.join("journals").join(format!("{name}.jsonl"));
    let mut cmd = Command::new(exe);
    cmd.args(&plan.global_args)
        .arg("run")
        .arg(&plan.file)
        .args(["-q", "--linger", "0s", "--seed", &seed.to_string()])
        .arg("--journal")
        .arg(&journal)
        .args(&plan.run_args)
        .env("MISSION_NO_BUILD", "1");
    if let Some(w) = world {
        cmd.args(["--sim", w]);
    }
    let mut record = RunRecord {
        world: world.map(str::to_owned),
        seed,
        outcome: None,
        success: false,
        duration: f64::NAN,
        exits: Vec::new(),
        journal: journal.clone(),
        problem: None,
    };
    let out = match mission_bus::free_loopback_port() {
        Ok(port) => cmd.args(["--listen", &format!("tcp/127.0.0.1:{port}")]).output(),
        Err(e) => Err(e),
    };
    let out = match out {
        Ok(o) => o,
        Err(e) => {
            record.problem = Some(format!("could not start `{}`: {e}", exe.display()));
            return record;
        }
    };
    match read_journal(&journal) {
        Ok(events) => {
            for e in &events {
                match e.event {
                    Kind::StateExited => record.exits.push((
                        e.state.clone().unwrap_or_default(),
                        e.outcome.clone().unwrap_or_default(),
                    )),
                    Kind::MissionFinished => {
                        record.outcome = e.outcome.clone();
                        record.success = e.success.unwrap_or(false);
                        record.duration = e.elapsed;
                    }
                    _ => {}
                }
            }
            if record.outcome.is_none() {
                record.duration = events.last().map_or(f64::NAN, |e| e.elapsed);
            }
        }
        Err(e) => record.problem = Some(e.to_string()),
    }
    if record.outcome.is_none() {
        let stderr = String::from_utf8_lossy(&out.stderr);
        let tail: Vec<&str> = stderr.lines().rev().take(3).collect();
        let tail: Vec<&str> = tail.into_iter().rev().collect();
        let why = format!("exit status {:?}: {}", out.status.code(), tail.join(" / "));
        record.problem = Some(record.problem.map_or(why.clone(), |p| format!("{p}; {why}")));
    }
    record
}

/// Runs the plan; every run's record, in plan order. `progress` sees each
/// run as it ends, with how many have ended.
pub fn run_all(plan: &SweepPlan, exe: &Path, progress: impl Fn(usize, usize, &RunRecord) + Sync) -> Vec<RunRecord> {
    let cases: Vec<(Option<&str>, u64)> = plan
        .worlds
        .iter()
        .flat_map(|w| plan.seeds.iter().map(move |s| (w.as_deref(), *s)))
        .collect();
    let next = AtomicUsize::new(0);
    let done = AtomicUsize::new(0);
    let results: Mutex<Vec<Option<RunRecord>>> = Mutex::new(vec![None; cases.len()]);
    std::thread::scope(|scope| {
        for _ in 0..plan.jobs.clamp(1, cases.len().max(1)) {
            scope.spawn(|| {
                loop {
                    let i = next.fetch_add(1, Ordering::Relaxed);
                    let Some(&(world, seed)) = cases.get(i) else { break };
                    let r = one_run(plan, exe, world, seed);
                    let n = done.fetch_add(1, Ordering::Relaxed) + 1;
                    progress(n, cases.len(), &r);
                    if r.success && !plan.keep_all {
                        let _ = std::fs::remove_file(&r.journal);
                    }
                    results.lock().unwrap_or_else(|p| p.into_inner())[i] = Some(r);
                }
            });
        }
    });
    results
        .into_inner()
        .unwrap_or_else(|p| p.into_inner())
        .into_iter()
        .flatten()
        .collect()
}
