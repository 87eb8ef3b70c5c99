//! One PILCO iteration at the rope task's sizes (seed 002: 21 state and 3 action
//! dimensions, 8-step horizon, 30-centre RBF policy), on synthetic data: GP training
//! warm-started from the last model, then a policy optimisation of a fixed number of
//! L-BFGS iterations, timed, at 160 and 360 training points.
//!
//! `cargo run --release -p pilco --example rope_iteration -- --policy-iterations 100`

#[path = "../benches/support/rope.rs"]
mod rope;

use clap::Parser;
use pilco::cascade::{dynamics_tensors_with, value_and_gradient};
use pilco::optimize::minimize;
use pilco::{Covariance, Gp, Training};
use std::time::Instant;

#[derive(Parser, Debug)]
struct Args {
    /// L-BFGS iterations of the policy optimisation.
    #[arg(long, default_value_t = 100)]
    policy_iterations: u64,
    /// Training-set sizes.
    #[arg(long, value_delimiter = ',', default_values_t = [160, 360])]
    points: Vec<usize>,
    /// Also time the full output covariance (about 4-5 times slower per iteration).
    #[arg(long)]
    full: bool,
}

fn main() -> Result<(), String> {
    let args = Args::parse();
    let task = rope::rope_task();
    let mut kinds = vec![Covariance::Diagonal];
    if args.full {
        kinds.push(Covariance::Full);
    }
    for &n in &args.points {
        let (x, y) = rope::rope_data(n);
        let training = Training {
            restarts: 0,
            ..Training::default()
        };
        let previous = Gp::train(x.clone(), y.clone(), None, &training)?;
        for &covariance in &kinds {
            let t0 = Instant::now();
            let gp = Gp::train(x.clone(), y.clone(), Some(&previous.hyp), &training)?;
            let gp_seconds = t0.elapsed().as_secs_f64();
            let dynamics = dynamics_tensors_with(&gp, covariance).map_err(|e| e.to_string())?;
            let policy = rope::rope_policy();
            let f = |p: &[f64]| value_and_gradient(&task, &dynamics, &policy, p).map_err(|e| e.to_string());
            let t1 = Instant::now();
            let best = minimize(f, policy.params.clone(), args.policy_iterations)?;
            let policy_seconds = t1.elapsed().as_secs_f64();
            println!(
                "{n} points, {covariance:?} covariance: GP {gp_seconds:.1} s + policy {policy_seconds:.1} s ({} evaluations, {:.2} s each) = {:.1} s per iteration",
                best.evaluations,
                policy_seconds / best.evaluations as f64,
                gp_seconds + policy_seconds
            );
        }
    }
    Ok(())
}
