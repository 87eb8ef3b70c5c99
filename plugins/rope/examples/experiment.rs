//! The seed's experiment (002, Section V) in process on the rope world: for
//! each seed, 160 random actions, then 25 iterations of 8 steps of the
//! ends-together task, with the same learning code the `ManipulateRope` skill
//! runs over zenoh. A line per iteration (with its wall time: the iteration
//! benchmark), then
//!
//! - `rope-learning.svg`: Fig. 6, the predicted long-term cost (mean over the
//!   seeds, its standard deviation shaded) and the observed cost per iteration;
//! - `rope-snapshots.svg`: Fig. 7, the rope after each step at iterations 1, 5
//!   and 25 (first seed);
//! - `rope-experiment.json`: every number behind them.
//!
//! `cargo run --release -p mission-plugin-rope --example experiment -- --out docs/figures`

use std::path::PathBuf;
use std::time::Instant;

use clap::Parser;
use mission_plugin_rope::learn::{self, Fault, Objective, Setup, ends_distance, predicted_spread};
use pilco::Env;
use plotters::prelude::*;
use rope::{Action, RopeParams, RopeWorld};
use serde::Serialize;

#[derive(Parser, Debug)]
struct Args {
    /// Seeds of the experiments (camera noise, random actions, policy start).
    #[arg(long, value_delimiter = ',', default_values_t = [1u64, 2, 3])]
    seeds: Vec<u64>,
    /// Random actions of the initial phase.
    #[arg(long, default_value_t = 160)]
    random_steps: usize,
    /// Learning iterations.
    #[arg(long, default_value_t = 25)]
    iterations: usize,
    /// Steps per iteration.
    #[arg(long, default_value_t = 8)]
    steps: usize,
    /// L-BFGS iterations per policy search.
    #[arg(long, default_value_t = 60)]
    policy_iterations: u64,
    /// RBF policy centres.
    #[arg(long, default_value_t = 30)]
    centres: usize,
    /// Iterations whose episodes are drawn (Fig. 7).
    #[arg(long, value_delimiter = ',', default_values_t = [1usize, 5, 25])]
    snapshots: Vec<usize>,
    /// Another target for the free end: `p_9 - p_0 = (X, Y)` (m) instead of the
    /// seed's ends together (0, 0).
    #[arg(long, num_args = 2, allow_negative_numbers = true)]
    end_at: Option<Vec<f64>>,
    /// `σ_c` of eq. (12), the target cost's width (the seed's 0.5).
    #[arg(long, default_value_t = 0.5)]
    sigma_c: f64,
    /// Where the figures and the numbers go.
    #[arg(long, default_value = "runs/rope-experiment")]
    out: PathBuf,
}

/// The rope world as the learner's arm; every episode starts from the straight
/// rope with fresh camera noise, and its rope shapes are kept.
struct WorldArm {
    params: RopeParams,
    world: RopeWorld,
    seed: u64,
    episodes: u64,
    frames: Vec<Vec<[f64; 2]>>,
    grippers: Vec<[f64; 3]>,
}

impl WorldArm {
    fn keep(&mut self) {
        self.frames.push(self.world.polyline());
        self.grippers.push(self.world.gripper());
    }
}

impl Env for WorldArm {
    type Error = Fault;

    fn reset(&mut self) -> Result<Vec<f64>, Fault> {
        self.episodes += 1;
        self.world = RopeWorld::new(&self.params, self.seed.wrapping_mul(1000).wrapping_add(self.episodes))?;
        self.frames.clear();
        self.grippers.clear();
        self.keep();
        Ok(self.world.observe())
    }

    fn step(&mut self, a: &[f64]) -> Result<Vec<f64>, Fault> {
        let a = Action::from_slice(a).ok_or_else(|| Fault::Failed(format!("not an action: {a:?}")))?;
        self.world.act(a);
        self.keep();
        Ok(self.world.observe())
    }
}

#[derive(Serialize)]
struct Iteration {
    iteration: usize,
    predicted: f64,
    predicted_std: f64,
    observed: f64,
    ends_distance: f64,
    /// How far `p_9 - p_0` is from its target (the ends distance for the seed's task).
    target_distance: f64,
    gp_seconds: f64,
    policy_seconds: f64,
    wall_seconds: f64,
}

/// A snapshot iteration, the rope's polylines and the gripper poses.
type Snapshot = (usize, Vec<Vec<[f64; 2]>>, Vec<[f64; 3]>);

#[derive(Serialize)]
struct Experiment {
    seed: u64,
    random_observed: f64,
    random_ends_distance: f64,
    iterations: Vec<Iteration>,
    /// Per snapshot iteration: the rope's polyline and the gripper after each step.
    snapshots: Vec<Snapshot>,
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = Args::parse();
    std::fs::create_dir_all(&args.out)?;
    let mut objective = Objective::ends_together();
    objective.sigma_c = args.sigma_c;
    if let Some(at) = &args.end_at {
        let d = objective.target.len();
        objective.target[d - 3] = at[0];
        objective.target[d - 2] = at[1];
    }
    let mut experiments = Vec::new();
    for &seed in &args.seeds {
        experiments.push(experiment(&args, &objective, seed)?);
        std::fs::write(
            args.out.join("rope-experiment.json"),
            serde_json::to_string_pretty(&experiments)?,
        )?;
    }
    summary(&experiments);
    learning_svg(&experiments, &args.out.join("rope-learning.svg"))?;
    if let Some(e) = experiments.first() {
        snapshots_svg(e, &args.out.join("rope-snapshots.svg"))?;
    }
    println!("wrote {}", args.out.display());
    Ok(())
}

/// One seed's experiment: the random actions, then the learning
/// iterations, a line each.
fn experiment(args: &Args, objective: &Objective, seed: u64) -> Result<Experiment, Box<dyn std::error::Error>> {
    let target_distance = |s: &[f64]| {
        let d = s.len();
        (s[d - 3] - objective.target[d - 3]).hypot(s[d - 2] - objective.target[d - 2])
    };
    let params = RopeParams::default();
    let mut arm = WorldArm {
        world: RopeWorld::new(&params, seed)?,
        params: params.clone(),
        seed,
        episodes: 0,
        frames: Vec::new(),
        grippers: Vec::new(),
    };
    let setup = Setup {
        random_steps: args.random_steps,
        steps: args.steps,
        policy_iterations: args.policy_iterations,
        centres: args.centres,
        seed,
        ..Setup::default()
    };
    let start = arm.reset().map_err(|e| format!("{e:?}"))?;
    let mut learner = learn::learner(objective, &setup, &start, params.detection_noise)?;
    learner.explore(&mut arm).map_err(|e| format!("{e:?}"))?;
    let n = learner.trials.len().max(1) as f64;
    let random_observed = learner.trials.iter().map(|t| t.observed_total()).sum::<f64>() / n;
    let random_ends = learner
        .trials
        .iter()
        .filter_map(|t| t.states.last())
        .map(|s| ends_distance(s))
        .sum::<f64>()
        / n;
    println!(
        "seed {seed}: {} random actions, mean observed cost {random_observed:.2} per episode, ends {random_ends:.3} m apart",
        learner.inputs.len()
    );
    let mut exp = Experiment {
        seed,
        random_observed,
        random_ends_distance: random_ends,
        iterations: Vec::new(),
        snapshots: Vec::new(),
    };
    for _ in 0..args.iterations {
        let t0 = Instant::now();
        let t = learner.iterate(&mut arm).map_err(|e| format!("{e:?}"))?.clone();
        let wall = t0.elapsed().as_secs_f64();
        let s = t.states.last().ok_or("an empty episode")?;
        let it = Iteration {
            iteration: t.iteration,
            predicted: t.predicted_total(),
            predicted_std: predicted_spread(&t),
            observed: t.observed_total(),
            ends_distance: ends_distance(s),
            target_distance: target_distance(s),
            gp_seconds: t.gp_seconds,
            policy_seconds: t.policy_seconds,
            wall_seconds: wall,
        };
        println!(
            "seed {seed} iteration {:2}: {} points, GP {:4.1} s, policy {:5.1} s, wall {:5.1} s; predicted J {:5.2} ± {:4.2}, observed J {:5.2}, ends {:.3} m apart ({:.3} m from the target)",
            it.iteration,
            t.data,
            it.gp_seconds,
            it.policy_seconds,
            it.wall_seconds,
            it.predicted,
            it.predicted_std,
            it.observed,
            it.ends_distance,
            it.target_distance
        );
        if args.snapshots.contains(&t.iteration) {
            exp.snapshots
                .push((t.iteration, arm.frames.clone(), arm.grippers.clone()));
        }
        exp.iterations.push(it);
    }
    Ok(exp)
}

/// The final distances from the target, and per seed when it was first
/// within 5 cm and how long the iterations took.
fn summary(experiments: &[Experiment]) {
    let finals: Vec<f64> = experiments
        .iter()
        .filter_map(|e| e.iterations.last().map(|i| i.target_distance))
        .collect();
    println!(
        "final distance from the target (the rope's ends for the seed's task): {} (mean {:.3} m)",
        finals
            .iter()
            .map(|d| format!("{d:.3} m"))
            .collect::<Vec<_>>()
            .join(", "),
        finals.iter().sum::<f64>() / finals.len().max(1) as f64
    );
    let within = |e: &Experiment| {
        e.iterations
            .iter()
            .find(|i| i.target_distance <= 0.05)
            .map(|i| i.iteration)
    };
    for e in experiments {
        let worst = e.iterations.iter().map(|i| i.wall_seconds).fold(0.0, f64::max);
        let mean = e.iterations.iter().map(|i| i.wall_seconds).sum::<f64>() / e.iterations.len().max(1) as f64;
        println!(
            "seed {}: within 5 cm of the target first at iteration {}; iteration wall time mean {mean:.1} s, longest {worst:.1} s",
            e.seed,
            within(e).map_or("never".to_string(), |i| i.to_string())
        );
    }
}

/// Fig. 6: predicted long-term cost (mean over seeds, ± its standard
/// deviation shaded) and observed cost, per iteration.
fn learning_svg(exps: &[Experiment], path: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    let n = exps.iter().map(|e| e.iterations.len()).min().unwrap_or(0);
    let mean = |f: &dyn Fn(&Iteration) -> f64, k: usize| {
        exps.iter().map(|e| f(&e.iterations[k])).sum::<f64>() / exps.len() as f64
    };
    let rows: Vec<(f64, f64, f64, f64)> = (0..n)
        .map(|k| {
            (
                (k + 1) as f64,
                mean(&|i| i.predicted, k),
                mean(&|i| i.predicted_std, k),
                mean(&|i| i.observed, k),
            )
        })
        .collect();
    let top = rows.iter().map(|r| (r.1 + r.2).max(r.3)).fold(1.0, f64::max) * 1.1;
    let root = SVGBackend::new(path, (760, 440)).into_drawing_area();
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!(
                "PILCO on the rope: the two ends together (mean of {} seed{})",
                exps.len(),
                if exps.len() == 1 { "" } else { "s" }
            ),
            ("sans-serif", 20),
        )
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(52)
        .build_cartesian_2d(0.5f64..n as f64 + 0.5, 0.0f64..top)?;
    chart
        .configure_mesh()
        .x_desc("learning iteration")
        .y_desc("long-term cost (8 steps)")
        .x_label_formatter(&|x| format!("{x:.0}"))
        .draw()?;
    let red = RGBColor(214, 39, 40);
    let blue = RGBColor(31, 119, 180);
    let band: Vec<(f64, f64)> = rows
        .iter()
        .map(|r| (r.0, r.1 + r.2))
        .chain(rows.iter().rev().map(|r| (r.0, (r.1 - r.2).max(0.0))))
        .collect();
    chart.draw_series(std::iter::once(Polygon::new(band, red.mix(0.2).filled())))?;
    chart
        .draw_series(LineSeries::new(rows.iter().map(|r| (r.0, r.1)), red.stroke_width(2)))?
        .label("predicted (± standard deviation)")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], red.stroke_width(2)));
    chart
        .draw_series(LineSeries::new(rows.iter().map(|r| (r.0, r.3)), blue.stroke_width(2)))?
        .label("observed")
        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], blue.stroke_width(2)));
    chart.draw_series(rows.iter().map(|r| Circle::new((r.0, r.3), 3, blue.filled())))?;
    chart
        .configure_series_labels()
        .border_style(BLACK)
        .background_style(WHITE)
        .draw()?;
    root.present()?;
    Ok(())
}

/// Fig. 7: the rope at the start and after each step (darker later), one panel
/// per snapshot iteration; the handle drawn from the gripper to `p_0` (green),
/// the free end red.
fn snapshots_svg(e: &Experiment, path: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    let panels = e.snapshots.len().max(1);
    let root = SVGBackend::new(path, (300 * panels as u32, 340)).into_drawing_area();
    root.fill(&WHITE)?;
    let areas = root.split_evenly((1, panels));
    for (area, (iteration, frames, grippers)) in areas.iter().zip(&e.snapshots) {
        let last = frames.len();
        let ends = frames
            .get(last.saturating_sub(1))
            .and_then(|f| Some((f.first()?[0] - f.last()?[0]).hypot(f.first()?[1] - f.last()?[1])))
            .unwrap_or(f64::NAN);
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!(
                    "iteration {iteration}: ends {:.0} cm after step {}",
                    ends * 100.0,
                    last - 1
                ),
                ("sans-serif", 15),
            )
            .margin(8)
            .x_label_area_size(24)
            .y_label_area_size(32)
            .build_cartesian_2d(-0.4f64..1.6, -0.9f64..1.1)?;
        chart.configure_mesh().disable_mesh().draw()?;
        // The working area of the gripper (Fig. 4): a disc of 0.3 m about home.
        let disc: Vec<(f64, f64)> = (0..=48)
            .map(|k| {
                let a = k as f64 / 48.0 * std::f64::consts::TAU;
                (0.3 * a.cos(), 0.3 * a.sin())
            })
            .collect();
        chart.draw_series(std::iter::once(Polygon::new(disc, GREEN.mix(0.12).filled())))?;
        for (k, (f, g)) in frames.iter().zip(grippers).take(last).enumerate() {
            let shade = 0.25 + 0.75 * k as f64 / (last.max(2) - 1) as f64;
            let colour = RGBColor(31, 119, 180).mix(shade);
            chart.draw_series(LineSeries::new(f.iter().map(|p| (p[0], p[1])), colour.stroke_width(2)))?;
            let p0 = f[0];
            chart.draw_series(LineSeries::new(
                [(g[0], g[1]), (p0[0], p0[1])],
                RGBColor(120, 120, 120).mix(shade).stroke_width(1),
            ))?;
            if let Some(end) = f.last() {
                chart.draw_series(std::iter::once(Circle::new(
                    (end[0], end[1]),
                    3,
                    RED.mix(shade).filled(),
                )))?;
            }
            chart.draw_series(std::iter::once(Circle::new(
                (p0[0], p0[1]),
                3,
                GREEN.mix(shade).filled(),
            )))?;
        }
    }
    root.present()?;
    Ok(())
}
