//! A seeded PILCO run on a small system learns: a point mass on a line, pushed by a
//! bounded force, must go from x = -1 to x = 0 and stay. From one episode of random
//! pushes, two learning iterations with a linear policy bring it there.

use pilco::cost::{Cost, Saturating};
use pilco::{Env, Learner, Policy, Settings, Task, Training};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

const DT: f64 = 0.1;

struct PointMass {
    s: [f64; 2],
    rng: ChaCha8Rng,
}

impl Env for PointMass {
    type Error = String;

    fn reset(&mut self) -> Result<Vec<f64>, String> {
        let n = Normal::new(0.0, 0.05).expect("valid");
        self.s = [-1.0 + n.sample(&mut self.rng), n.sample(&mut self.rng)];
        Ok(self.s.to_vec())
    }

    fn step(&mut self, action: &[f64]) -> Result<Vec<f64>, String> {
        // Unit mass with viscous friction 0.5 N s/m.
        let u = action[0].clamp(-1.0, 1.0);
        for _ in 0..10 {
            let h = DT / 10.0;
            let a = u - 0.5 * self.s[1];
            self.s[0] += h * self.s[1];
            self.s[1] += h * a;
        }
        let n = Normal::new(0.0, 0.005).expect("valid");
        Ok(vec![
            self.s[0] + n.sample(&mut self.rng),
            self.s[1] + n.sample(&mut self.rng),
        ])
    }
}

#[test]
fn a_seeded_run_learns_to_reach_the_target() {
    let task = Task {
        state_dim: 2,
        angles: vec![],
        policy_inputs: vec![0, 1],
        dynamics_inputs: vec![0, 1],
        horizon: 25,
        start_mean: vec![-1.0, 0.0],
        start_cov: vec![0.0025, 0.0, 0.0, 0.0025],
        cost: Cost {
            terms: vec![Saturating {
                dims: vec![0],
                target: vec![0.0],
                w: vec![1.0],
                width: 0.3,
                weight: 1.0,
            }],
        },
    };
    let policy = Policy::linear(2, vec![1.0], 7);
    let settings = Settings {
        random_rollouts: 1,
        episode_steps: 25,
        policy_iterations: 40,
        gp: Training {
            restarts: 1,
            seed: 7,
            ..Training::default()
        },
        seed: 7,
        ..Settings::default()
    };
    let mut learner = Learner::new(task, policy, settings).expect("learner");
    let mut env = PointMass {
        s: [0.0; 2],
        rng: ChaCha8Rng::seed_from_u64(7),
    };
    learner.explore(&mut env).expect("explore");
    let random = learner.trials[0].observed_total();
    for _ in 0..2 {
        learner.iterate(&mut env).expect("iterate");
    }
    let last = learner.trials.last().expect("trials");
    let x = last.states.last().expect("states")[0];
    assert!(
        last.observed_total() < 0.6 * random,
        "observed cost {} vs random {random}",
        last.observed_total()
    );
    assert!(x.abs() < 0.15, "the mass ends at x = {x}, not near 0");
    // The model's prediction for the learned policy is in line with what happened.
    let predicted = last.predicted_total();
    assert!(
        (predicted - last.observed_total()).abs() < 0.25 * random,
        "predicted {predicted}, observed {}",
        last.observed_total()
    );
}
