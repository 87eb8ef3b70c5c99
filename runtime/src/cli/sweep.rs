//! `mission sweep`: one mission run many times, over seeds and worlds, in
//! lockstep, several runs at once (one `mission run` process each, on its
//! own loopback port), and a report of how reliable it is: the success
//! rate with a confidence interval (per world too), the outcome counts of
//! every state, the durations, and the journals of the failures kept.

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
        Err(e) => record.problem = Some(e),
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

/// Wilson score interval of `k` successes in `n` at 95%.
pub fn wilson(k: usize, n: usize) -> (f64, f64) {
    if n == 0 {
        return (0.0, 1.0);
    }
    let (k, n, z) = (k as f64, n as f64, 1.959_964);
    let p = k / n;
    let d = 1.0 + z * z / n;
    let c = (p + z * z / (2.0 * n)) / d;
    let h = z * (p * (1.0 - p) / n + z * z / (4.0 * n * n)).sqrt() / d;
    ((c - h).max(0.0), (c + h).min(1.0))
}

fn quantile(sorted: &[f64], q: f64) -> f64 {
    if sorted.is_empty() {
        return f64::NAN;
    }
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// The report as Markdown.
pub fn report(plan: &SweepPlan, runs: &[RunRecord], wall: f64) -> String {
    use std::fmt::Write as _;
    let mut md = String::new();
    let n = runs.len();
    let k = runs.iter().filter(|r| r.success).count();
    let (lo, hi) = wilson(k, n);
    let _ = writeln!(md, "# Sweep of `{}`\n", plan.file.display());
    let _ = writeln!(
        md,
        "{n} runs ({} worlds x {} seeds), {} at a time, {wall:.1} s of wall time.\n",
        plan.worlds.len(),
        plan.seeds.len(),
        plan.jobs
    );
    let _ = writeln!(
        md,
        "**Success: {k} of {n} ({:.1}%), 95% interval {:.1}-{:.1}% (Wilson).**\n",
        100.0 * k as f64 / n.max(1) as f64,
        100.0 * lo,
        100.0 * hi
    );
    let _ = writeln!(md, "![outcomes and durations](sweep.svg)\n");
    if plan.worlds.len() > 1 {
        let _ = writeln!(
            md,
            "| world | runs | successes | rate | 95% interval |\n|---|---|---|---|---|"
        );
        for w in &plan.worlds {
            let rs: Vec<&RunRecord> = runs.iter().filter(|r| &r.world == w).collect();
            let k = rs.iter().filter(|r| r.success).count();
            let (lo, hi) = wilson(k, rs.len());
            let _ = writeln!(
                md,
                "| {} | {} | {k} | {:.1}% | {:.1}-{:.1}% |",
                w.as_deref().unwrap_or("(the mission's)"),
                rs.len(),
                100.0 * k as f64 / rs.len().max(1) as f64,
                100.0 * lo,
                100.0 * hi
            );
        }
        let _ = writeln!(md);
    }
    let _ = writeln!(md, "## Mission outcomes\n\n| outcome | runs |\n|---|---|");
    for (o, c) in counts(
        runs.iter()
            .map(|r| r.outcome.clone().unwrap_or_else(|| "(none)".into())),
    ) {
        let _ = writeln!(md, "| {o} | {c} |");
    }
    let _ = writeln!(
        md,
        "\n## Outcomes per state\n\n| state | outcome | times |\n|---|---|---|"
    );
    for (so, c) in counts(
        runs.iter()
            .flat_map(|r| r.exits.iter().map(|(s, o)| format!("{s}\u{1f}{o}"))),
    ) {
        let (s, o) = so.split_once('\u{1f}').unwrap_or((&so, ""));
        let _ = writeln!(md, "| {s} | {o} | {c} |");
    }
    let mut d: Vec<f64> = runs.iter().map(|r| r.duration).filter(|d| d.is_finite()).collect();
    d.sort_by(f64::total_cmp);
    let _ = writeln!(
        md,
        "\n## Durations\n\nmedian {:.2} s, p90 {:.2} s, max {:.2} s of wall time per run (the journal's `elapsed` at its end).",
        quantile(&d, 0.5),
        quantile(&d, 0.9),
        d.last().copied().unwrap_or(f64::NAN)
    );
    let failures: Vec<&RunRecord> = runs.iter().filter(|r| !r.success).collect();
    let _ = writeln!(md, "\n## Failures ({})\n", failures.len());
    if !failures.is_empty() {
        let _ = writeln!(
            md,
            "Each failure's journal is kept beside this report under the name in the last column \
             (`mission replay` or `mission web --journal` opens it).\n"
        );
        let _ = writeln!(
            md,
            "| world | seed | outcome | last states | journal |\n|---|---|---|---|---|"
        );
        for r in failures {
            let last: Vec<String> = r
                .exits
                .iter()
                .rev()
                .take(3)
                .rev()
                .map(|(s, o)| format!("{s}: {o}"))
                .collect();
            let journal = r
                .journal
                .strip_prefix(&plan.out)
                .unwrap_or(&r.journal)
                .display()
                .to_string();
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | `{journal}` |",
                r.world.as_deref().unwrap_or("-"),
                r.seed,
                r.outcome.as_deref().unwrap_or("(none)"),
                if last.is_empty() {
                    r.problem.clone().unwrap_or_default()
                } else {
                    last.join(" → ")
                },
            );
        }
    }
    md
}

/// Each distinct value with how often it occurs, most frequent first
/// (ties in name order).
fn counts(items: impl Iterator<Item = String>) -> Vec<(String, usize)> {
    let mut m = std::collections::BTreeMap::new();
    for i in items {
        *m.entry(i).or_insert(0usize) += 1;
    }
    let mut v: Vec<(String, usize)> = m.into_iter().collect();
    v.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
    v
}

/// The figure: success rate per world with its interval (left), and the
/// durations of successful and failed runs as a histogram (right).
pub fn figure(plan: &SweepPlan, runs: &[RunRecord]) -> String {
    use std::fmt::Write as _;
    let (w, h) = (820.0, 320.0);
    let mut s = format!(
        "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{w}\" height=\"{h}\" viewBox=\"0 0 {w} {h}\" font-family=\"sans-serif\" font-size=\"11\">\n<rect width=\"{w}\" height=\"{h}\" fill=\"white\"/>\n"
    );
    // Left: rates.
    let (x0, y0, pw, ph) = (50.0, 30.0, 300.0, 240.0);
    let _ = writeln!(
        s,
        "<text x=\"{}\" y=\"18\" font-size=\"13\">success rate, 95% interval</text>",
        x0
    );
    let _ = writeln!(
        s,
        "<line x1=\"{x0}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"black\"/>",
        y0 + ph,
        x0 + pw,
        y0 + ph
    );
    for t in [0.0, 0.5, 1.0] {
        let y = y0 + ph * (1.0 - t);
        let _ = writeln!(
            s,
            "<text x=\"{}\" y=\"{}\" text-anchor=\"end\">{:.0}%</text><line x1=\"{x0}\" y1=\"{y}\" x2=\"{}\" y2=\"{y}\" stroke=\"#ddd\"/>",
            x0 - 4.0,
            y + 4.0,
            t * 100.0,
            x0 + pw
        );
    }
    // One bar per world; past 12 worlds (a generated family) one bar for
    // them all, the per-world rates being in the report's table.
    let groups: Vec<(String, Vec<&RunRecord>)> = if plan.worlds.len() > 12 {
        vec![(format!("all {} worlds", plan.worlds.len()), runs.iter().collect())]
    } else {
        plan.worlds
            .iter()
            .map(|world| {
                let label = world.as_deref().unwrap_or("mission's world");
                let label = label.rsplit('/').next().unwrap_or(label).to_string();
                (label, runs.iter().filter(|r| &r.world == world).collect())
            })
            .collect()
    };
    let bw = pw / groups.len().max(1) as f64;
    for (i, (label, rs)) in groups.iter().enumerate() {
        let k = rs.iter().filter(|r| r.success).count();
        let p = k as f64 / rs.len().max(1) as f64;
        let (lo, hi) = wilson(k, rs.len());
        let (bx, bwidth) = if groups.len() == 1 {
            (x0 + pw * 0.35, pw * 0.3)
        } else {
            (x0 + bw * i as f64 + bw * 0.2, bw * 0.6)
        };
        let _ = writeln!(
            s,
            "<rect x=\"{bx:.1}\" y=\"{:.1}\" width=\"{bwidth:.1}\" height=\"{:.1}\" fill=\"#4a7bd0\"/>",
            y0 + ph * (1.0 - p),
            ph * p
        );
        let cx = bx + bwidth * 0.5;
        let _ = writeln!(
            s,
            "<line x1=\"{cx:.1}\" y1=\"{:.1}\" x2=\"{cx:.1}\" y2=\"{:.1}\" stroke=\"black\" stroke-width=\"1.5\"/>",
            y0 + ph * (1.0 - lo),
            y0 + ph * (1.0 - hi)
        );
        let _ = writeln!(
            s,
            "<text x=\"{cx:.1}\" y=\"{}\" text-anchor=\"middle\">{}</text>",
            y0 + ph + 14.0,
            xml(label)
        );
    }
    // Right: durations.
    let (x1, pw2) = (440.0, 350.0);
    let d: Vec<(f64, bool)> = runs
        .iter()
        .filter(|r| r.duration.is_finite())
        .map(|r| (r.duration, r.success))
        .collect();
    let _ = writeln!(
        s,
        "<text x=\"{x1}\" y=\"18\" font-size=\"13\">durations (s): successes blue, failures red</text>"
    );
    let top = d.iter().map(|x| x.0).fold(0.0, f64::max).max(1e-3);
    let bins = 20usize;
    let mut hist = vec![(0usize, 0usize); bins];
    for (t, ok) in &d {
        let b = ((t / top) * bins as f64).floor().min(bins as f64 - 1.0) as usize;
        if *ok {
            hist[b].0 += 1;
        } else {
            hist[b].1 += 1;
        }
    }
    let most = hist.iter().map(|h| h.0 + h.1).max().unwrap_or(1).max(1) as f64;
    let bw2 = pw2 / bins as f64;
    for (i, (ok, bad)) in hist.iter().enumerate() {
        let x = x1 + bw2 * i as f64;
        let hs = ph * *ok as f64 / most;
        let hf = ph * *bad as f64 / most;
        let _ = writeln!(
            s,
            "<rect x=\"{x:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{hs:.1}\" fill=\"#4a7bd0\"/><rect x=\"{x:.1}\" y=\"{:.1}\" width=\"{:.1}\" height=\"{hf:.1}\" fill=\"#d04a4a\"/>",
            y0 + ph - hs,
            bw2 * 0.9,
            y0 + ph - hs - hf,
            bw2 * 0.9
        );
    }
    let _ = writeln!(
        s,
        "<line x1=\"{x1}\" y1=\"{}\" x2=\"{}\" y2=\"{}\" stroke=\"black\"/><text x=\"{x1}\" y=\"{}\">0</text><text x=\"{}\" y=\"{}\" text-anchor=\"end\">{top:.2}</text><text x=\"{}\" y=\"{}\" text-anchor=\"end\">{most} runs</text>",
        y0 + ph,
        x1 + pw2,
        y0 + ph,
        y0 + ph + 14.0,
        x1 + pw2,
        y0 + ph + 14.0,
        x1 - 4.0,
        y0 + 8.0
    );
    s.push_str("</svg>\n");
    s
}

fn xml(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn wilson_intervals_match_the_textbook() {
        let (lo, hi) = wilson(5, 10);
        assert!((lo - 0.2366).abs() < 1e-3 && (hi - 0.7634).abs() < 1e-3, "{lo} {hi}");
        let (lo, hi) = wilson(12, 12);
        assert!((lo - 0.7575).abs() < 1e-3 && hi == 1.0, "{lo} {hi}");
        assert_eq!(wilson(0, 0), (0.0, 1.0));
    }

    #[test]
    fn counts_are_most_frequent_first() {
        let c = counts(["b", "a", "b", "c", "a", "b"].iter().map(|s| s.to_string()));
        assert_eq!(c, [("b".into(), 3), ("a".into(), 2), ("c".into(), 1)]);
    }
}
