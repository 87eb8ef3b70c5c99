//! `hand-ch4`: Chapter 4's MPPI experiments of the BATA thesis, in
//! simulation: seeded trials per condition (radius 3-6 cm, mass 20-200 g,
//! the goal swap), each an episode of 1000 steps with MPPI at 20 Hz on the
//! hand world (in process, lockstep, the same controller `RollObject`
//! runs). Prints a table with the thesis' figures beside, writes every
//! trial as JSON and the figures as SVG: box plots of terminal error like
//! Figs. 4.9-4.10, error against step, and key frames of a baseline run
//! like Fig. 4.2.
//!
//! ```sh
//! cargo run --release -p mission-experiments --bin hand-ch4 -- --trials 5
//! # and MPPI against the PPO policies ppo-train wrote (the thesis' comparison):
//! cargo run --release -p mission-experiments --bin hand-ch4 -- --trials 5 --ppo models/ppo
//! ```

use std::path::PathBuf;
use std::time::Instant;

use clap::Parser;
use hand::episode::{Ending, Episode, EpisodeConfig, run, run_with};
use hand::mppi::{Model, MppiConfig};
use hand::params::{EPISODE_STEPS, Side};
use hand::task::{Goal, Weights};
use hand::world::{HandState, HandWorld, finger_points};
use plotters::prelude::*;
use ppo::env::observe;
use ppo::policy::Policy;
use sim::hand::{HandSim, hand_world};

#[derive(Parser)]
#[command(name = "hand-ch4", about = "Chapter 4's MPPI experiments on the simulated BATA hand")]
struct Args {
    /// Seeded trials per condition.
    #[arg(long, default_value_t = 5)]
    trials: u64,
    /// MPPI samples K.
    #[arg(long, default_value_t = MppiConfig::default().samples)]
    samples: usize,
    /// MPPI horizon T (0.01 s steps).
    #[arg(long, default_value_t = MppiConfig::default().horizon)]
    horizon: usize,
    /// MPPI temperature lambda.
    #[arg(long, default_value_t = MppiConfig::default().lambda)]
    lambda: f64,
    /// MPPI noise (normalised action).
    #[arg(long, default_value_t = MppiConfig::default().noise)]
    noise: f64,
    /// Roll the samples out on clones of the full rapier world instead of
    /// the reduced model (about 20 times slower; use about 48 samples).
    #[arg(long)]
    full: bool,
    /// Steps per episode.
    #[arg(long, default_value_t = EPISODE_STEPS)]
    steps: u32,
    /// Conditions (hand worlds) to run; default: the whole grid.
    #[arg(long, value_delimiter = ',')]
    conditions: Vec<String>,
    /// Also run the PPO policies in this directory (`seed-*.safetensors`,
    /// as `ppo-train` writes them) on every condition, one trial per
    /// policy, and print and plot MPPI against PPO (Figs. 4.4-4.7).
    #[arg(long)]
    ppo: Option<PathBuf>,
    /// Where the figures and `roll-ch4.json` go.
    #[arg(long, default_value = "docs/figures")]
    out: PathBuf,
}

/// What the thesis found for PPO (Section 4.1), per world.
const THESIS_PPO: &[(&str, &str)] = &[
    ("hand-r3", "links, not fingertips, move it"),
    ("hand-baseline", "3.8 cm, cumulative cost 51.08"),
    ("hand-r5", "good only near the trained radius"),
    ("hand-r6", "good only near the trained radius"),
    ("hand-m20", "drops the object"),
    ("hand-m50", "-"),
    ("hand-m150", "generalises well"),
    ("hand-m200", "generalises well"),
    ("hand-swap", "fails: repeats the memorised roll"),
];

/// The grid: world, label, the thesis' finding for it.
const GRID: &[(&str, &str, &str)] = &[
    ("hand-r3", "r 3 cm", "4.8 cm terminal error, pinch kept"),
    ("hand-baseline", "r 4 cm (baseline)", "tuned here; PPO 3.8 cm"),
    ("hand-r5", "r 5 cm", "smallest errors, below 15 mm at best"),
    ("hand-r6", "r 6 cm", "larger error and spread"),
    ("hand-m20", "m 20 g", "comparable or smaller error"),
    ("hand-m50", "m 50 g", "comparable or smaller error"),
    ("hand-m150", "m 150 g", "does not reach the goal in 1000 steps"),
    ("hand-m200", "m 200 g", "does not reach the goal in 1000 steps"),
    ("hand-swap", "goal swap", "as good as the baseline"),
];

/// One trial's record.
#[derive(serde::Serialize)]
struct Trial {
    world: String,
    /// `mppi`, or `ppo` (then `seed` is the policy's training seed).
    method: &'static str,
    seed: u64,
    ending: Ending,
    terminal_error: f64,
    pinched_at_end: bool,
    success: bool,
    cumulative_cost: f64,
    wall_s: f64,
    /// Distance to the goal at every step (m); written every 10th, in mm.
    #[serde(rename = "error_mm_every_10_steps", serialize_with = "every_10")]
    errors: Vec<f64>,
    /// Cumulative cost after every step.
    #[serde(skip)]
    cumulative: Vec<f64>,
}

impl Trial {
    fn of(world: &str, method: &'static str, seed: u64, ep: &Episode, wall: f64) -> Self {
        let pinched = ep.samples.last().is_some_and(|s| s.pinched);
        let mut total = 0.0;
        Trial {
            world: world.to_string(),
            method,
            seed,
            ending: ep.ending,
            terminal_error: ep.terminal_error,
            pinched_at_end: pinched,
            // Reached: within 1 cm at the end, both fingertips on the object, never dropped.
            success: ep.ending == Ending::Reached,
            cumulative_cost: ep.cumulative_cost,
            wall_s: wall,
            errors: ep.samples.iter().map(|s| s.error).collect(),
            cumulative: ep
                .samples
                .iter()
                .map(|s| {
                    total += s.cost;
                    total
                })
                .collect(),
        }
    }
}

fn median(mut v: Vec<f64>) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn every_10<S: serde::Serializer>(errors: &[f64], s: S) -> Result<S::Ok, S::Error> {
    use serde::ser::SerializeSeq;
    let mut seq = s.serialize_seq(None)?;
    for e in errors.iter().step_by(10) {
        seq.serialize_element(&((e * 1e4).round() / 10.0))?;
    }
    seq.end()
}

fn main() -> anyhow::Result<()> {
    let a = Args::parse();
    let mppi = MppiConfig {
        samples: a.samples,
        horizon: a.horizon,
        lambda: a.lambda,
        noise: a.noise,
        seed: 0,
        model: if a.full { Model::Full } else { Model::Reduced },
    };
    let grid: Vec<_> = GRID
        .iter()
        .filter(|g| a.conditions.is_empty() || a.conditions.iter().any(|c| c == g.0))
        .collect();
    if grid.is_empty() {
        anyhow::bail!(
            "no such condition; known: {}",
            GRID.iter().map(|g| g.0).collect::<Vec<_>>().join(", ")
        );
    }
    std::fs::create_dir_all(&a.out)?;
    // Read the policies first: a bad checkpoint fails before the MPPI trials.
    let policies = a.ppo.as_deref().map(load_policies).transpose()?;
    let total = grid.len() as u64 * a.trials;
    let mut trials = Vec::new();
    let mut frames_run: Option<(HandSim, Episode)> = None;
    let mut n = 0;
    for (world, _, _) in &grid {
        for seed in 0..a.trials {
            n += 1;
            let (hs, mut w, goal, cfg) = start(world, a.steps)?;
            let t0 = Instant::now();
            let ep = run(
                &mut w,
                &goal,
                &Weights::default(),
                MppiConfig { seed, ..mppi },
                &cfg,
                |_| {},
            );
            let wall = t0.elapsed().as_secs_f64();
            let trial = Trial::of(world, "mppi", seed, &ep, wall);
            println!(
                "[{n}/{total}] {world} seed {seed}: {:?}, terminal error {:.1} mm, pinch at the end {}, {:.1} s",
                ep.ending,
                ep.terminal_error * 1e3,
                if trial.pinched_at_end { "kept" } else { "lost" },
                wall
            );
            if *world == "hand-baseline" && seed == 0 {
                frames_run = Some((hs, ep.clone()));
            }
            trials.push(trial);
        }
    }
    if let Some(policies) = &policies {
        for (world, _, _) in &grid {
            for (seed, policy) in policies {
                let (_, mut w, goal, cfg) = start(world, a.steps)?;
                let t0 = Instant::now();
                let mut failed = None;
                let ep = run_with(
                    &mut w,
                    &goal,
                    &Weights::default(),
                    &cfg,
                    |st| {
                        policy.act(&observe(st)).unwrap_or_else(|e| {
                            failed.get_or_insert(e);
                            [-1.0, -1.0]
                        })
                    },
                    |_| {},
                );
                if let Some(e) = failed {
                    anyhow::bail!("policy seed {seed}: {e}");
                }
                let trial = Trial::of(world, "ppo", *seed, &ep, t0.elapsed().as_secs_f64());
                println!(
                    "[ppo] {world} policy {seed}: {:?}, terminal error {:.1} mm, cumulative cost {:.1}",
                    ep.ending,
                    ep.terminal_error * 1e3,
                    ep.cumulative_cost
                );
                trials.push(trial);
            }
        }
    }
    println!();
    println!(
        "| condition | trials | reached (1 cm, pinch kept) | terminal error median / max (mm) | thesis (Chapter 4) |"
    );
    println!("|---|---|---|---|---|");
    for (world, label, thesis) in &grid {
        let mut e: Vec<f64> = trials
            .iter()
            .filter(|t| t.world == *world && t.method == "mppi")
            .map(|t| t.terminal_error * 1e3)
            .collect();
        e.sort_by(f64::total_cmp);
        if e.is_empty() {
            continue;
        }
        let ok = trials
            .iter()
            .filter(|t| t.world == *world && t.method == "mppi" && t.success)
            .count();
        println!(
            "| {label} | {} | {ok} | {:.1} / {:.1} | {thesis} |",
            e.len(),
            e[e.len() / 2],
            e[e.len() - 1]
        );
    }
    let mppi_trials = trials.iter().filter(|t| t.method == "mppi").count();
    let ok = trials.iter().filter(|t| t.method == "mppi" && t.success).count();
    println!(
        "\nall: {ok} of {mppi_trials} MPPI trials reached the goal within 1 cm with the pinch kept ({:.0}%)",
        100.0 * ok as f64 / mppi_trials.max(1) as f64
    );
    if a.ppo.is_some() {
        compare(&a.out, &grid, &trials)?;
    }
    let json = a.out.join("roll-ch4.json");
    std::fs::write(&json, serde_json::to_string(&trials)?)?;
    let radius = ["hand-r3", "hand-baseline", "hand-r5", "hand-r6"];
    let mass = [
        "hand-m20",
        "hand-m50",
        "hand-baseline",
        "hand-m150",
        "hand-m200",
        "hand-swap",
    ];
    boxes(
        &a.out.join("roll-radius.svg"),
        "Terminal error by object radius (100 g)",
        &radius,
        &trials,
    )?;
    boxes(
        &a.out.join("roll-mass.svg"),
        "Terminal error by object mass (4 cm), and the goal swap",
        &mass,
        &trials,
    )?;
    curves(
        &a.out.join("roll-error-steps.svg"),
        &grid.iter().map(|g| g.0).collect::<Vec<_>>(),
        &trials,
    )?;
    if let Some((hs, ep)) = frames_run {
        frames(&a.out.join("roll-frames.svg"), &hs, &ep)?;
    }
    println!(
        "wrote {} and the figures roll-*.svg in {}",
        json.display(),
        a.out.display()
    );
    Ok(())
}

/// A trial's start: the served world, its physics, the goal and the
/// episode (`steps` long, reached within 1 cm).
fn start(world: &str, steps: u32) -> anyhow::Result<(HandSim, HandWorld, Goal, EpisodeConfig)> {
    let spec = hand_world(world).ok_or_else(|| anyhow::anyhow!("unknown world {world}"))?;
    let hs = HandSim::new(spec);
    let w = hs.world().clone();
    let goal = Goal {
        position: hs.goal(),
        orientation: None,
    };
    Ok((hs, w, goal, EpisodeConfig { steps, tolerance: 0.01 }))
}

fn label(world: &str) -> &'static str {
    GRID.iter().find(|g| g.0 == world).map_or("?", |g| g.1)
}

/// Box plots of MPPI's terminal error (mm) per condition.
fn boxes(path: &std::path::Path, title: &str, worlds: &[&str], trials: &[Trial]) -> anyhow::Result<()> {
    let groups: Vec<(String, Vec<f64>)> = worlds
        .iter()
        .map(|w| {
            let e = trials
                .iter()
                .filter(|t| t.world == *w && t.method == "mppi")
                .map(|t| t.terminal_error * 1e3)
                .collect();
            (label(w).to_string(), e)
        })
        .filter(|g: &(String, Vec<f64>)| !g.1.is_empty())
        .collect();
    box_plot(path, title, &groups)
}

/// Box plots of terminal error (mm), one per labelled group, with every
/// trial as a dot and the 1 cm line.
fn box_plot(path: &std::path::Path, title: &str, groups: &[(String, Vec<f64>)]) -> anyhow::Result<()> {
    let groups: Vec<&(String, Vec<f64>)> = groups.iter().filter(|g| !g.1.is_empty()).collect();
    if groups.is_empty() {
        return Ok(());
    }
    let labels: Vec<String> = groups.iter().map(|g| g.0.clone()).collect();
    let data: Vec<Vec<f64>> = groups.iter().map(|g| g.1.clone()).collect();
    let top = data.iter().flatten().copied().fold(10.0_f64, f64::max) * 1.1;
    let root = SVGBackend::new(path, (120 + 80 * labels.len() as u32, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(52)
        .build_cartesian_2d(labels.as_slice().into_segmented(), 0.0f32..top as f32)?;
    chart
        .configure_mesh()
        .y_desc("terminal error (mm)")
        .x_label_formatter(&|v| match v {
            SegmentValue::CenterOf(l) | SegmentValue::Exact(l) => l.to_string(),
            SegmentValue::Last => String::new(),
        })
        .light_line_style(WHITE)
        .draw()?;
    chart.draw_series(
        labels
            .iter()
            .zip(&data)
            .map(|(l, d)| Boxplot::new_vertical(SegmentValue::CenterOf(l), &Quartiles::new(d)).width(30)),
    )?;
    chart.draw_series(labels.iter().zip(&data).flat_map(|(l, d)| {
        d.iter()
            .map(move |&e| Circle::new((SegmentValue::CenterOf(l), e as f32), 2, BLUE.mix(0.6).filled()))
    }))?;
    // The 1 cm success line.
    chart.draw_series(std::iter::once(PathElement::new(
        vec![
            (SegmentValue::Exact(&labels[0]), 10.0f32),
            (SegmentValue::Last, 10.0f32),
        ],
        RED.mix(0.5),
    )))?;
    root.present()?;
    Ok(())
}

/// The PPO checkpoints of `dir` (`seed-N.safetensors`), by seed.
fn load_policies(dir: &std::path::Path) -> anyhow::Result<Vec<(u64, Policy)>> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).map_err(|e| anyhow::anyhow!("{}: {e}", dir.display()))? {
        let path = entry?.path();
        let seed = path
            .file_name()
            .and_then(|n| n.to_str())
            .and_then(|n| n.strip_prefix("seed-")?.strip_suffix(".safetensors")?.parse().ok());
        if let Some(seed) = seed {
            out.push((seed, Policy::load(&path)?));
        }
    }
    if out.is_empty() {
        anyhow::bail!(
            "{}: no seed-N.safetensors (train them with `cargo run --release -p ppo --bin ppo-train`)",
            dir.display()
        );
    }
    out.sort_by_key(|p| p.0);
    Ok(out)
}

/// MPPI against PPO: the table, terminal errors side by side
/// (`roll-compare-error.svg`) and the cumulative cost on the baseline
/// against the step (`roll-compare-cost.svg`, Fig. 4.7).
fn compare(out: &std::path::Path, grid: &[&(&str, &str, &str)], trials: &[Trial]) -> anyhow::Result<()> {
    let of = |w: &str, m: &str| -> Vec<&Trial> { trials.iter().filter(|t| t.world == w && t.method == m).collect() };
    println!(
        "\n| condition | MPPI reached | MPPI error (mm) | MPPI cost | MPPI pinch kept | PPO reached | PPO error (mm) | PPO cost | PPO pinch kept | thesis, PPO |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    let mut groups = Vec::new();
    for (world, label, _) in grid {
        let (m, p) = (of(world, "mppi"), of(world, "ppo"));
        let reached = |v: &[&Trial]| format!("{}/{}", v.iter().filter(|t| t.success).count(), v.len());
        let err = |v: &[&Trial]| median(v.iter().map(|t| t.terminal_error * 1e3).collect());
        let cost = |v: &[&Trial]| median(v.iter().map(|t| t.cumulative_cost).collect());
        // Kept: never dropped, both fingertips on the object at the end.
        let kept = |v: &[&Trial]| {
            let k = v
                .iter()
                .filter(|t| t.ending != Ending::Dropped && t.pinched_at_end)
                .count();
            format!("{k}/{}", v.len())
        };
        let thesis = THESIS_PPO.iter().find(|t| t.0 == *world).map_or("-", |t| t.1);
        println!(
            "| {label} | {} | {:.1} | {:.1} | {} | {} | {:.1} | {:.1} | {} | {thesis} |",
            reached(&m),
            err(&m),
            cost(&m),
            kept(&m),
            reached(&p),
            err(&p),
            cost(&p),
            kept(&p)
        );
        groups.push((
            format!("{label} MPPI"),
            m.iter().map(|t| t.terminal_error * 1e3).collect(),
        ));
        groups.push((
            format!("{label} PPO"),
            p.iter().map(|t| t.terminal_error * 1e3).collect(),
        ));
    }
    println!("(errors and costs are medians; cost: eq. 3.1 summed over the episode, which a drop ends)");
    box_plot(
        &out.join("roll-compare-error.svg"),
        "Terminal error, MPPI against PPO (trained on the baseline)",
        &groups,
    )?;
    let base = |m: &str| of("hand-baseline", m);
    let (m, p) = (base("mppi"), base("ppo"));
    if m.is_empty() || p.is_empty() {
        return Ok(());
    }
    let steps = trials.iter().map(|t| t.cumulative.len()).max().unwrap_or(1);
    let top = trials
        .iter()
        .filter(|t| t.world == "hand-baseline")
        .filter_map(|t| t.cumulative.last())
        .copied()
        .fold(1.0_f64, f64::max)
        * 1.05;
    let cost_svg = out.join("roll-compare-cost.svg");
    let root = SVGBackend::new(&cost_svg, (760, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            "Cumulative cost on the baseline (Fig. 4.7): every trial",
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(52)
        .build_cartesian_2d(0..steps, 0.0..top)?;
    chart
        .configure_mesh()
        .x_desc("step (0.01 s)")
        .y_desc("cumulative cost")
        .light_line_style(WHITE)
        .draw()?;
    for (runs, colour, name) in [(&m, BLUE, "MPPI"), (&p, RED, "PPO")] {
        for (i, t) in runs.iter().enumerate() {
            let series = chart.draw_series(LineSeries::new(
                t.cumulative.iter().copied().enumerate(),
                colour.mix(0.6).stroke_width(1),
            ))?;
            if i == 0 {
                series
                    .label(format!("{name} ({} trials)", runs.len()))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour));
            }
        }
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    println!(
        "wrote {} and {}",
        out.join("roll-compare-error.svg").display(),
        out.join("roll-compare-cost.svg").display()
    );
    Ok(())
}

/// Mean distance to the goal against the step, per condition.
fn curves(path: &std::path::Path, worlds: &[&str], trials: &[Trial]) -> anyhow::Result<()> {
    let steps = trials.iter().map(|t| t.errors.len()).max().unwrap_or(1);
    let top = trials
        .iter()
        .flat_map(|t| t.errors.iter())
        .copied()
        .fold(0.01_f64, f64::max)
        * 1e3;
    let root = SVGBackend::new(path, (760, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption("Distance to the goal, mean over trials", ("sans-serif", 18))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(52)
        .build_cartesian_2d(0..steps, 0.0..top)?;
    chart
        .configure_mesh()
        .x_desc("step (0.01 s)")
        .y_desc("error (mm)")
        .light_line_style(WHITE)
        .draw()?;
    for (i, w) in worlds.iter().enumerate() {
        let runs: Vec<&Trial> = trials.iter().filter(|t| t.world == *w).collect();
        if runs.is_empty() {
            continue;
        }
        let mean: Vec<(usize, f64)> = (0..steps)
            .filter_map(|s| {
                let v: Vec<f64> = runs.iter().filter_map(|t| t.errors.get(s)).copied().collect();
                (!v.is_empty()).then(|| (s, v.iter().sum::<f64>() / v.len() as f64 * 1e3))
            })
            .collect();
        let colour = Palette99::pick(i).to_rgba();
        chart
            .draw_series(LineSeries::new(mean, colour.stroke_width(2)))?
            .label(label(w))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], colour));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}

/// Six key frames of an episode: the fingers, the object, the goal and the
/// tendon forces, like Fig. 4.2.
fn frames(path: &std::path::Path, hs: &HandSim, ep: &Episode) -> anyhow::Result<()> {
    let picks: Vec<u32> = (0..6).map(|i| (ep.steps.saturating_sub(1)) * i / 5).collect();
    // The samples carry the pulls, not the joints: replaying the pulls on
    // a copy of the start gives the same run (the world is deterministic).
    let mut states: Vec<(u32, HandState, [f64; 2])> = Vec::new();
    let mut copy = hs.world().clone();
    for s in &ep.samples {
        copy.set_pull(s.pull);
        copy.step();
        if picks.contains(&s.step) {
            states.push((s.step, copy.state(), s.pull));
        }
    }
    let params = hs.world().params().clone();
    let r = hs.world().object().radius;
    // Panels of 200 x 240 px with ranges of the same aspect.
    let root = SVGBackend::new(path, (1200, 240)).into_drawing_area();
    root.fill(&WHITE)?;
    let panels = root.split_evenly((1, states.len().max(1)));
    for (panel, (step, st, pull)) in panels.iter().zip(&states) {
        let mut chart = ChartBuilder::on(panel)
            .caption(
                format!(
                    "t = {:.2} s, pulls {:.1} / {:.1} N",
                    f64::from(*step + 1) * 0.01,
                    pull[0],
                    pull[1]
                ),
                ("sans-serif", 12),
            )
            .margin(4)
            .build_cartesian_2d(-0.09..0.09, -0.175..0.03)?;
        chart.draw_series(std::iter::once(Rectangle::new(
            [(-0.075, 0.006), (0.075, 0.022)],
            RGBColor(120, 120, 120).filled(),
        )))?;
        // The disc as a polygon in metres, so it is true to scale.
        let disc: Vec<(f64, f64)> = (0..64)
            .map(|k| {
                let a = std::f64::consts::TAU * f64::from(k) / 64.0;
                (st.object[0] + r * a.cos(), st.object[1] + r * a.sin())
            })
            .collect();
        chart.draw_series(std::iter::once(Polygon::new(
            disc,
            RGBColor(240, 180, 60).mix(0.8).filled(),
        )))?;
        for side in Side::BOTH {
            let (p, _) = finger_points(&params, side, &st.q[side.index()]);
            let tension = pull[side.index()] / 10.0;
            let colour = RGBColor((60.0 + 190.0 * tension) as u8, 80, (200.0 - 150.0 * tension) as u8);
            chart.draw_series(std::iter::once(PathElement::new(
                p.iter().map(|q| (q[0], q[1])).collect::<Vec<_>>(),
                colour.stroke_width(9),
            )))?;
            chart.draw_series(p.iter().map(|q| Circle::new((q[0], q[1]), 3, BLACK.filled())))?;
        }
        let (c, s) = (st.object[2].cos(), st.object[2].sin());
        chart.draw_series(std::iter::once(PathElement::new(
            vec![
                (st.object[0], st.object[1]),
                (st.object[0] + r * c, st.object[1] + r * s),
            ],
            BLACK,
        )))?;
        let g = hs.goal();
        chart.draw_series(std::iter::once(Cross::new((g[0], g[1]), 6, RED.stroke_width(2))))?;
    }
    root.present()?;
    Ok(())
}
