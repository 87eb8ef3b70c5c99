//! `ppo-train`: trains PPO on a rolling condition with several seeds, as
//! Fig. 4.1 a) does (8 seeds, 1 M steps on the baseline). Prints a line per
//! update and seed, writes a checkpoint per seed
//! (`OUT/seed-N.safetensors`, refreshed every `--checkpoint-every`
//! updates), the learning curves as JSON and as an SVG (mean and the range
//! over seeds of the cumulative cost against timesteps).
//!
//! ```sh
//! cargo run --release -p ppo --bin ppo-train -- --seeds 8 --steps 1000000 --out models/ppo
//! ```

use std::path::{Path, PathBuf};
use std::time::Instant;

use clap::Parser;
use hand::task::{CONDITIONS, Condition};
use plotters::prelude::*;
use ppo::env::RollEnv;
use ppo::train::{CurvePoint, PpoConfig, Trainer, evaluate};
use rayon::prelude::*;

#[derive(Parser)]
#[command(name = "ppo-train", about = "Trains PPO on the simulated BATA hand's rolling task")]
struct Args {
    /// Seeds to train, 0..N (Fig. 4.1: 8).
    #[arg(long, default_value_t = 8)]
    seeds: u64,
    /// MDP steps (0.01 s) of experience per seed (the thesis: 1 M).
    #[arg(long, default_value_t = 1_000_000)]
    steps: u64,
    /// Conditions trained on (hand worlds, comma-separated): the thesis
    /// trains on the baseline only; with several, the environments are
    /// shared out among them in turn.
    #[arg(long, default_value = "hand-baseline", value_delimiter = ',')]
    condition: Vec<String>,
    /// Environments per seed.
    #[arg(long, default_value_t = PpoConfig::default().envs)]
    envs: usize,
    /// Decisions per environment per update.
    #[arg(long, default_value_t = PpoConfig::default().rollout)]
    rollout: usize,
    /// Adam learning rate.
    #[arg(long, default_value_t = PpoConfig::default().lr)]
    lr: f64,
    /// Initial log standard deviation of the actions.
    #[arg(long, default_value_t = PpoConfig::default().log_std_init, allow_negative_numbers = true)]
    log_std: f64,
    /// Write the checkpoints every this many updates (and at the end).
    #[arg(long, default_value_t = 10)]
    checkpoint_every: usize,
    /// Print a progress line every this many updates per seed.
    #[arg(long, default_value_t = 5)]
    log_every: usize,
    /// Where the checkpoints, `curves.json` and `learning-curves.svg` go.
    #[arg(long, default_value = "models/ppo")]
    out: PathBuf,
}

#[derive(serde::Serialize)]
struct SeedRun {
    seed: u64,
    wall_s: f64,
    steps_per_s: f64,
    /// Deterministic evaluation of the final policy on the first
    /// condition: cumulative cost, dropped, terminal error (m).
    eval_cost: f64,
    eval_dropped: bool,
    eval_terminal_error: f64,
    /// MDP steps at which the mean training cost first came within 5 % of
    /// the final plateau (the mean of the last tenth of the curve).
    steps_to_plateau: Option<u64>,
    curve: Vec<CurvePoint>,
}

fn main() -> anyhow::Result<()> {
    let a = Args::parse();
    let conditions = a
        .condition
        .iter()
        .map(|name| {
            Condition::named(name).ok_or_else(|| {
                anyhow::anyhow!(
                    "unknown condition `{name}`; known: {}",
                    CONDITIONS.iter().map(|c| c.name).collect::<Vec<_>>().join(", ")
                )
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let names = conditions.iter().map(|c| c.name).collect::<Vec<_>>().join(",");
    let cfg = PpoConfig {
        envs: a.envs,
        rollout: a.rollout,
        lr: a.lr,
        log_std_init: a.log_std,
        ..PpoConfig::default()
    };
    if cfg.envs == 0 || cfg.rollout == 0 || !cfg.lr.is_finite() || cfg.lr <= 0.0 || conditions.is_empty() {
        anyhow::bail!("--envs and --rollout must be at least 1, --lr positive, and a --condition given");
    }
    std::fs::create_dir_all(&a.out)?;
    let tasks: Vec<RollEnv> = conditions.iter().map(|c| RollEnv::of(c)).collect();
    let envs: Vec<RollEnv> = (0..cfg.envs).map(|i| tasks[i % tasks.len()].clone()).collect();
    let t0 = Instant::now();
    println!(
        "training {} seeds on {} for {} steps each: {} envs x {} decisions per update, {} cores",
        a.seeds,
        names,
        a.steps,
        cfg.envs,
        cfg.rollout,
        rayon::current_num_threads()
    );
    let runs: Vec<anyhow::Result<SeedRun>> = (0..a.seeds)
        .into_par_iter()
        .map(|seed| {
            let started = Instant::now();
            let mut tr = Trainer::on(envs.clone(), cfg, seed)?;
            tr.policy.info.condition = names.clone();
            let path = a.out.join(format!("seed-{seed}.safetensors"));
            let mut last = None;
            while tr.timesteps() < a.steps {
                let s = tr.update()?;
                if s.update % a.log_every.max(1) == 0 || tr.timesteps() >= a.steps {
                    println!(
                        "[seed {seed}] update {:>4}  steps {:>8}  cost {:>7.1}  dropped {:>3.0}%  value loss {:.4}  kl {:.4}  clip {:.2}  std {:.3}  {:.0} steps/s",
                        s.update,
                        s.timesteps,
                        s.cost,
                        s.dropped * 100.0,
                        s.value_loss,
                        s.approx_kl,
                        s.clip_fraction,
                        s.std,
                        s.steps_per_s
                    );
                }
                if s.update % a.checkpoint_every.max(1) == 0 {
                    tr.policy.save(&path)?;
                }
                last = Some(s);
            }
            tr.policy.save(&path)?;
            let (eval_cost, eval_dropped, eval_terminal_error) = evaluate(&tr.policy, &mut tasks[0].clone())?;
            let curve = tr.curve().to_vec();
            Ok(SeedRun {
                seed,
                wall_s: started.elapsed().as_secs_f64(),
                steps_per_s: last.map_or(0.0, |s| s.steps_per_s),
                eval_cost,
                eval_dropped,
                eval_terminal_error,
                steps_to_plateau: plateau(&curve),
                curve,
            })
        })
        .collect();
    let runs = runs.into_iter().collect::<anyhow::Result<Vec<_>>>()?;
    let wall = t0.elapsed().as_secs_f64();
    println!();
    println!(
        "| seed | cumulative cost (deterministic) | dropped | terminal error (mm) | steps to plateau | wall (s) |"
    );
    println!("|---|---|---|---|---|---|");
    for r in &runs {
        println!(
            "| {} | {:.1} | {} | {:.1} | {} | {:.0} |",
            r.seed,
            r.eval_cost,
            if r.eval_dropped { "yes" } else { "no" },
            r.eval_terminal_error * 1e3,
            r.steps_to_plateau.map_or("-".into(), |s| s.to_string()),
            r.wall_s
        );
    }
    let total_steps = a.steps * a.seeds;
    println!(
        "\n{} seeds x {} steps in {:.0} s: {:.0} environment steps per second over all seeds",
        a.seeds,
        a.steps,
        wall,
        total_steps as f64 / wall
    );
    std::fs::write(a.out.join("curves.json"), serde_json::to_string(&runs)?)?;
    plot(&a.out.join("learning-curves.svg"), &names, &runs)?;
    println!(
        "wrote {}/seed-*.safetensors, curves.json and learning-curves.svg",
        a.out.display()
    );
    Ok(())
}

/// First MDP step at which the curve came within 5 % of its plateau (the
/// mean of its last tenth).
fn plateau(curve: &[CurvePoint]) -> Option<u64> {
    let tail = (curve.len() / 10).max(1);
    let p = curve[curve.len().checked_sub(tail)?..]
        .iter()
        .map(|c| c.cost)
        .sum::<f64>()
        / tail as f64;
    curve.iter().find(|c| c.cost <= p * 1.05).map(|c| c.timesteps)
}

/// Mean and range over seeds of the cumulative cost against timesteps.
fn plot(path: &Path, condition: &str, runs: &[SeedRun]) -> anyhow::Result<()> {
    let n = runs.iter().map(|r| r.curve.len()).min().unwrap_or(0);
    if n == 0 {
        return Ok(());
    }
    let pts: Vec<(f64, f64, f64, f64)> = (0..n)
        .map(|i| {
            let c: Vec<f64> = runs.iter().map(|r| r.curve[i].cost).collect();
            let m = c.iter().sum::<f64>() / c.len() as f64;
            let lo = c.iter().copied().fold(f64::INFINITY, f64::min);
            let hi = c.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            (runs[0].curve[i].timesteps as f64, m, lo, hi)
        })
        .collect();
    let top = pts.iter().map(|p| p.3).fold(1.0, f64::max) * 1.05;
    let right = pts.last().map_or(1.0, |p| p.0);
    let root = SVGBackend::new(path, (760, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("PPO on {condition}: cumulative cost per episode, {} seeds", runs.len()),
            ("sans-serif", 18),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(52)
        .build_cartesian_2d(0.0..right, 0.0..top)?;
    chart
        .configure_mesh()
        .x_desc("timesteps (0.01 s)")
        .y_desc("cumulative cost")
        .light_line_style(WHITE)
        .draw()?;
    let band: Vec<(f64, f64)> = pts
        .iter()
        .map(|p| (p.0, p.3))
        .chain(pts.iter().rev().map(|p| (p.0, p.2)))
        .collect();
    chart
        .draw_series(std::iter::once(Polygon::new(band, BLUE.mix(0.15).filled())))?
        .label("range over seeds")
        .legend(|(x, y)| Rectangle::new([(x, y - 4), (x + 16, y + 4)], BLUE.mix(0.15).filled()));
    chart
        .draw_series(LineSeries::new(pts.iter().map(|p| (p.0, p.1)), BLUE.stroke_width(2)))?
        .label("mean")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 16, y)], BLUE.stroke_width(2)));
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .draw()?;
    root.present()?;
    Ok(())
}
