//! The sweep's report: success rates with Wilson intervals, outcome
//! counts, durations and the failures, as Markdown.

use std::fmt::Write as _;

use super::runs::{RunRecord, SweepPlan};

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
    let mut md = String::new();
    summary(&mut md, plan, runs, wall);
    per_world(&mut md, plan, runs);
    outcomes(&mut md, runs);
    durations(&mut md, runs);
    failures(&mut md, plan, runs);
    md
}

/// The title, the plan and the success rate.
fn summary(md: &mut String, plan: &SweepPlan, runs: &[RunRecord], wall: f64) {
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
}

/// The success rate of each world, when there are several.
fn per_world(md: &mut String, plan: &SweepPlan, runs: &[RunRecord]) {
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
}

/// How the runs ended, and how every state did.
fn outcomes(md: &mut String, runs: &[RunRecord]) {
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
}

/// The runs' durations.
fn durations(md: &mut String, runs: &[RunRecord]) {
    let mut d: Vec<f64> = runs.iter().map(|r| r.duration).filter(|d| d.is_finite()).collect();
    d.sort_by(f64::total_cmp);
    let _ = writeln!(
        md,
        "\n## Durations\n\nmedian {:.2} s, p90 {:.2} s, max {:.2} s of wall time per run (the journal's `elapsed` at its end).",
        quantile(&d, 0.5),
        quantile(&d, 0.9),
        d.last().copied().unwrap_or(f64::NAN)
    );
}

/// Each failure, its last states and its journal.
fn failures(md: &mut String, plan: &SweepPlan, runs: &[RunRecord]) {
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
