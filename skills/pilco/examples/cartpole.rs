//! PILCO learns the cart-pole swing-up: one random episode, then learning
//! iterations of 4 s each, with a line per iteration, the learning curve as an SVG
//! (like the seed's Fig. 6) and every trial as JSON.
//!
//! `cargo run --release -p pilco --example cartpole -- --seed 1`

use clap::Parser;
use pilco::cartpole::{self, CartPole};
use pilco::{Learner, Settings, Squash, Trial};
use plotters::prelude::*;
use std::path::PathBuf;
use std::time::Instant;

#[derive(Parser, Debug)]
struct Args {
    /// Seed of the system, the random episode and the policy's initialisation.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Learning iterations after the random episode.
    #[arg(long, default_value_t = 10)]
    iterations: usize,
    /// L-BFGS iterations per policy optimisation.
    #[arg(long, default_value_t = 150)]
    policy_iterations: u64,
    /// RBF basis functions of the policy.
    #[arg(long, default_value_t = 10)]
    centers: usize,
    /// Squashing of the policy's output: `sat` (PILCO's gSat) or `sin`.
    #[arg(long, default_value = "sat", value_parser = ["sat", "sin"])]
    squash: String,
    /// Stop after this many consecutive swung-up trials (0: never).
    #[arg(long, default_value_t = 2)]
    stop_after: usize,
    /// Where the SVG and JSON go.
    #[arg(long, default_value = "docs/figures")]
    out: PathBuf,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    let task = cartpole::task();
    let policy = cartpole::policy(args.centers, args.seed).with_squash(if args.squash == "sin" {
        Squash::Sin
    } else {
        Squash::Sat
    });
    let settings = Settings {
        policy_iterations: args.policy_iterations,
        ..cartpole::settings(args.seed)
    };
    let mut learner = Learner::new(task, policy, settings)?;
    let mut env = CartPole::new(args.seed, 0.01);
    let start = Instant::now();
    learner.explore(&mut env)?;
    let mut streak = 0;
    let mut first_success = None;
    for _ in 0..args.iterations {
        let t = learner.iterate(&mut env)?;
        let up = cartpole::swung_up(&t.states);
        println!(
            "iteration {:2}: {:3} points, GP {:5.1} s, policy {:6.1} s ({} evaluations), predicted J {:6.2}, observed J {:6.2}, final tip distance {:.3} m{}",
            t.iteration,
            t.data,
            t.gp_seconds,
            t.policy_seconds,
            t.evaluations,
            t.predicted_total(),
            t.observed_total(),
            cartpole::tip_distance(t.states.last().expect("states")),
            if up { ", swung up" } else { "" }
        );
        if up {
            streak += 1;
            first_success.get_or_insert(learner.trials.len());
        } else {
            streak = 0;
        }
        if args.stop_after > 0 && streak >= args.stop_after {
            break;
        }
    }
    let wall = start.elapsed().as_secs_f64();
    match first_success {
        Some(n) => println!(
            "swung up after {n} trials = {:.1} s of interaction; {wall:.0} s of computation",
            n as f64 * cartpole::DT * learner.settings.episode_steps as f64
        ),
        None => println!(
            "not swung up within {} trials; {wall:.0} s of computation",
            learner.trials.len()
        ),
    }
    std::fs::create_dir_all(&args.out)?;
    std::fs::write(
        args.out.join("pilco-cartpole.json"),
        serde_json::to_string(&learner.trials)?,
    )?;
    plot(&learner.trials, &args.out.join("pilco-cartpole.svg"))?;
    println!("wrote {}", args.out.join("pilco-cartpole.svg").display());
    Ok(())
}

/// Per trial: the predicted cost per step (mean, ±2 σ averaged over the steps) and the observed one.
fn plot(trials: &[Trial], path: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    let root = SVGBackend::new(path, (720, 420)).into_drawing_area();
    root.fill(&WHITE)?;
    let n = trials.len();
    let mut chart = ChartBuilder::on(&root)
        .caption("PILCO cart-pole swing-up: cost per step", ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(48)
        .build_cartesian_2d(0.5f64..n as f64 + 0.5, 0.0f64..1.05)?;
    chart
        .configure_mesh()
        .x_desc("trial (1 = random actions)")
        .y_desc("mean cost per step")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .draw()?;
    let predicted: Vec<(f64, f64, f64)> = trials
        .iter()
        .enumerate()
        .filter(|(_, t)| !t.predicted.is_empty())
        .map(|(i, t)| {
            let h = t.predicted.len() as f64;
            let m = t.predicted.iter().map(|p| p.0).sum::<f64>() / h;
            let s = t.predicted.iter().map(|p| p.1).sum::<f64>() / h;
            (i as f64 + 1.0, m, s)
        })
        .collect();
    let blue = RGBColor(31, 119, 180);
    for &(x, m, s) in &predicted {
        chart.draw_series(std::iter::once(PathElement::new(
            vec![(x, (m - 2.0 * s).max(0.0)), (x, (m + 2.0 * s).min(1.05))],
            blue.stroke_width(2),
        )))?;
    }
    chart
        .draw_series(LineSeries::new(
            predicted.iter().map(|p| (p.0, p.1)),
            blue.stroke_width(2),
        ))?
        .label("predicted (±2σ)")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], blue.stroke_width(2)));
    let red = RGBColor(214, 39, 40);
    let observed: Vec<(f64, f64)> = trials
        .iter()
        .enumerate()
        .map(|(i, t)| (i as f64 + 1.0, t.observed_total() / t.observed.len() as f64))
        .collect();
    chart
        .draw_series(LineSeries::new(observed.clone(), red.stroke_width(2)))?
        .label("observed")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], red.stroke_width(2)));
    chart.draw_series(observed.iter().map(|&p| Circle::new(p, 4, red.filled())))?;
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE)
        .draw()?;
    root.present()?;
    Ok(())
}
