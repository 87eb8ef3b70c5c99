//! PILCO learns the seed's rope task in process, on the rope world: bring the
//! rope's two ends together (`W` on `p_9 - p_0`, `σ_c = 0.5`) with the robot cost
//! of eq. (15) on `(θ_0, d)` weighted by `α = 0.2`; 160 random actions (20 episodes
//! of 8 steps from the straight rope), then iterations of 8 steps, each starting
//! from the straight rope again. A line per iteration: the model's size, the time
//! of GP training and of policy optimisation, predicted and observed J, and the
//! final distance between the rope's ends.
//!
//! `cargo run --release -p rope --example learn -- --seed 1`

use clap::Parser;
use pilco::cost::{Cost, Saturating};
use pilco::{Covariance, Env, Learner, Policy, Settings, Task, Training};
use rope::{Action, RopeParams, RopeWorld};
use std::f64::consts::FRAC_PI_2;

#[derive(Parser, Debug)]
struct Args {
    /// Seed of the camera noise, the random actions and the policy's initialisation.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Learning iterations after the random actions.
    #[arg(long, default_value_t = 10)]
    iterations: usize,
    /// L-BFGS iterations per policy optimisation.
    #[arg(long, default_value_t = 60)]
    policy_iterations: u64,
    /// Use the full output covariance instead of the diagonal residual.
    #[arg(long)]
    full: bool,
}

/// The rope world as PILCO's system: every episode starts from the straight rope.
struct Rope {
    world: RopeWorld,
    params: RopeParams,
    episodes: u64,
    seed: u64,
}

impl Env for Rope {
    fn reset(&mut self) -> Vec<f64> {
        self.episodes += 1;
        self.world = RopeWorld::new(&self.params, self.seed.wrapping_mul(1000).wrapping_add(self.episodes))
            .expect("valid parameters");
        self.world.observe()
    }

    fn step(&mut self, action: &[f64]) -> Vec<f64> {
        if let Some(a) = Action::from_slice(action) {
            self.world.act(a);
        }
        self.world.observe()
    }
}

fn main() -> Result<(), String> {
    let args = Args::parse();
    let params = RopeParams::default();
    let start = RopeWorld::new(
        &RopeParams {
            detection_noise: 0.0,
            ..params.clone()
        },
        0,
    )?
    .observe();
    let d = start.len();
    let mut start_cov = vec![0.0; d * d];
    for i in 0..d {
        start_cov[i * d + i] = params.detection_noise.powi(2).max(1e-6);
    }
    let task = Task {
        state_dim: d,
        angles: vec![],
        policy_inputs: (0..d).collect(),
        dynamics_inputs: (0..d).collect(),
        horizon: 8,
        start_mean: start.clone(),
        start_cov,
        cost: Cost {
            terms: vec![
                Saturating {
                    dims: vec![d - 3, d - 2],
                    target: vec![0.0, 0.0],
                    w: vec![1.0, 0.0, 0.0, 1.0],
                    width: 0.5,
                    weight: 1.0,
                },
                Saturating {
                    dims: vec![1, d - 1],
                    target: vec![0.0, 0.0],
                    w: vec![1.0, 0.0, 0.0, 1.0],
                    width: 0.5,
                    weight: 0.2,
                },
            ],
        },
    };
    let bounds = vec![params.max_translation, FRAC_PI_2, params.max_rotation];
    let policy = Policy::rbf(30, bounds, &start, &[0.05; 21], &[1.0; 21], args.seed);
    let settings = Settings {
        random_rollouts: 20,
        episode_steps: 8,
        policy_iterations: args.policy_iterations,
        gp: Training {
            seed: args.seed,
            ..Training::default()
        },
        seed: args.seed,
        covariance: if args.full {
            Covariance::Full
        } else {
            Covariance::Diagonal
        },
    };
    let mut learner = Learner::new(task, policy, settings)?;
    let mut env = Rope {
        world: RopeWorld::new(&params, args.seed)?,
        params,
        episodes: 0,
        seed: args.seed,
    };
    learner.explore(&mut env)?;
    let random = learner.trials.iter().map(|t| t.observed_total()).sum::<f64>() / learner.trials.len() as f64;
    println!("random actions: mean observed J {random:.2} per 8 steps");
    for _ in 0..args.iterations {
        let t = learner.iterate(&mut env)?;
        let last = t.states.last().ok_or("an empty episode")?;
        println!(
            "iteration {:2}: {} points, GP {:4.1} s, policy {:5.1} s ({} evaluations), predicted J {:5.2}, observed J {:5.2}, ends {:.3} m apart",
            t.iteration,
            t.data,
            t.gp_seconds,
            t.policy_seconds,
            t.evaluations,
            t.predicted_total(),
            t.observed_total(),
            last[d - 3].hypot(last[d - 2])
        );
    }
    Ok(())
}
