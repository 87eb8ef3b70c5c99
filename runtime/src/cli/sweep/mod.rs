//! `mission sweep`: one mission run many times, over seeds and worlds, in
//! lockstep, several runs at once (one `mission run` process each, on its
//! own loopback port), and a report of how reliable it is.
//!
//! - [`runs`]: the plan and its runs.
//! - [`report`]: `report.md`, with Wilson intervals.
//! - [`figure`]: the figure, `sweep.svg`.

pub mod figure;
pub mod report;
pub mod runs;

use std::path::{Path, PathBuf};

pub use figure::figure;
pub use report::{report, wilson};
pub use runs::{RunRecord, SweepPlan, run_all};

use super::context::{Context, parse_set};
use super::error::EXIT_OK;
use super::error::{CliError, CliResult};
use crate::model::mission::load_file;
use crate::plugins::plugin::Isolation;

/// `mission sweep`'s arguments.
#[derive(Debug, clap::Args)]
pub struct SweepCmd {
    /// Mission file.
    pub file: PathBuf,
    /// Seeds: a count N (0..N), a range A..B, or a list A,B,C.
    #[arg(long, default_value = "10")]
    pub seeds: String,
    /// Worlds for the embedded simulator (comma-separated names or
    /// scenario files; default: the mission's `simulator:`).
    #[arg(long, value_delimiter = ',')]
    pub worlds: Vec<String>,
    /// Every scenario file (`*.yaml`) in this directory is a world too.
    #[arg(long, value_name = "DIR")]
    pub worlds_dir: Option<PathBuf>,
    /// Runs at a time (default: the cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Where `report.md`, `sweep.svg`, `runs.json` and the journals go.
    #[arg(long, default_value = "sweep")]
    pub out: PathBuf,
    /// Override an initial blackboard value in every run (YAML), repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    /// Where skills run (passed to every run).
    #[arg(long, value_enum)]
    pub isolation: Option<Isolation>,
    /// Keep the journals of successful runs too.
    #[arg(long)]
    pub keep_all: bool,
}

fn fail(m: impl Into<String>) -> CliError {
    CliError::failed("mission sweep", m)
}

/// Parses `N` (0..N), `A..B` or `A,B,C`.
fn parse_seeds(s: &str) -> Result<Vec<u64>, String> {
    let bad = || format!("--seeds `{s}`: give a count N, a range A..B or a list A,B,C");
    let num = |t: &str| t.trim().parse::<u64>().map_err(|_| bad());
    let v: Vec<u64> = if let Some((a, b)) = s.split_once("..") {
        (num(a)?..num(b)?).collect()
    } else if s.contains(',') {
        s.split(',').map(num).collect::<Result<_, _>>()?
    } else {
        (0..num(s)?).collect()
    };
    if v.is_empty() || v.len() > 100_000 {
        return Err(format!("--seeds `{s}` gives {} seeds; give 1-100000", v.len()));
    }
    Ok(v)
}

/// The scenario files of `--worlds-dir`, in name order.
fn scenario_files(dir: &Path) -> Result<Vec<String>, CliError> {
    let mut files: Vec<String> = std::fs::read_dir(dir)
        .map_err(|e| fail(format!("--worlds-dir {}: {e}", dir.display())))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "yaml" || x == "yml"))
        .map(|p| p.display().to_string())
        .collect();
    if files.is_empty() {
        return Err(fail(format!(
            "--worlds-dir {}: no *.yaml scenario files",
            dir.display()
        )));
    }
    files.sort();
    Ok(files)
}

impl SweepCmd {
    /// The worlds, each checked (`None`: the mission's own).
    fn worlds(&self) -> Result<Vec<Option<String>>, CliError> {
        let mut worlds: Vec<Option<String>> = self.worlds.iter().map(|w| Some(w.clone())).collect();
        if let Some(dir) = &self.worlds_dir {
            worlds.extend(scenario_files(dir)?.into_iter().map(Some));
        }
        for w in worlds.iter().flatten() {
            super::embedded::check(w).map_err(|e| fail(format!("world `{w}`: {e}")))?;
        }
        if worlds.is_empty() {
            worlds.push(None);
        }
        Ok(worlds)
    }

    /// The arguments every `mission run` of the sweep gets, after `run FILE`.
    fn run_args(&self) -> Vec<String> {
        let mut run_args = Vec::new();
        for s in &self.set {
            run_args.push("--set".to_string());
            run_args.push(s.clone());
        }
        if let Some(i) = self.isolation {
            run_args.push("--isolation".into());
            run_args.push(
                clap::ValueEnum::to_possible_value(&i).map_or_else(|| "process".into(), |v| v.get_name().to_string()),
            );
        }
        run_args
    }

    /// The plan, checked before anything runs: the mission once (rather
    /// than fail it in every run), the seeds, the `--set` values, the worlds.
    fn plan(&self, cx: &Context<'_>) -> Result<SweepPlan, CliError> {
        let seeds = parse_seeds(&self.seeds).map_err(fail)?;
        let reg = cx.registry();
        load_file(&self.file, Some(&reg)).map_err(|report| CliError::Mission {
            report,
            file: self.file.clone(),
            ran_nothing: true,
        })?;
        for s in &self.set {
            parse_set(s).map_err(fail)?;
        }
        let jobs = self
            .jobs
            .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from))
            .max(1);
        Ok(SweepPlan {
            file: self.file.clone(),
            seeds,
            worlds: self.worlds()?,
            jobs,
            out: self.out.clone(),
            global_args: cx.global_args(),
            run_args: self.run_args(),
            keep_all: self.keep_all,
        })
    }

    /// Runs the sweep and writes its report.
    pub fn execute(&self, cx: &Context<'_>) -> CliResult {
        let plan = self.plan(cx)?;
        let exe = std::env::current_exe().map_err(|e| fail(format!("cannot find this executable: {e}")))?;
        std::fs::create_dir_all(plan.out.join("journals")).map_err(|e| fail(format!("{}: {e}", plan.out.display())))?;
        let total = plan.seeds.len() * plan.worlds.len();
        println!(
            "sweeping {} over {} seeds x {} worlds ({total} runs, {} at a time) into {}",
            plan.file.display(),
            plan.seeds.len(),
            plan.worlds.len(),
            plan.jobs,
            plan.out.display()
        );
        let t0 = std::time::Instant::now();
        let runs = run_all(&plan, &exe, |n, total, r| {
            println!(
                "[{n}/{total}] {}seed {}: {}{} ({:.1} s)",
                r.world.as_deref().map_or(String::new(), |w| format!("{w} ")),
                r.seed,
                r.outcome.as_deref().unwrap_or("no outcome"),
                if r.success { "" } else { " (failure)" },
                r.duration
            );
            if let Some(p) = &r.problem {
                println!("    {p}");
            }
        });
        let md = report(&plan, &runs, t0.elapsed().as_secs_f64());
        std::fs::write(plan.out.join("report.md"), &md)
            .and_then(|()| std::fs::write(plan.out.join("sweep.svg"), figure(&plan, &runs)))
            .and_then(|()| {
                std::fs::write(
                    plan.out.join("runs.json"),
                    serde_json::to_string_pretty(&runs).unwrap_or_default(),
                )
            })
            .map_err(|e| fail(format!("{}: {e}", plan.out.display())))?;
        let k = runs.iter().filter(|r| r.success).count();
        let (lo, hi) = wilson(k, runs.len());
        println!(
            "success {k} of {} ({:.1}%, 95% interval {:.1}-{:.1}%); report {}",
            runs.len(),
            100.0 * k as f64 / runs.len().max(1) as f64,
            100.0 * lo,
            100.0 * hi,
            plan.out.join("report.md").display()
        );
        Ok(EXIT_OK)
    }
}
