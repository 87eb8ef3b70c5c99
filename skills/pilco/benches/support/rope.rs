//! The rope task's sizes (seed 002: 21 state and 3 action dimensions, 8-step
//! horizons) as a synthetic model and task, shared by the benchmark and the
//! `rope_iteration` example.

use nalgebra::DMatrix;
use pilco::Policy;
use pilco::cascade::Task;
use pilco::cost::{Cost, Saturating};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

pub fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    Distribution::<f64>::sample(&StandardNormal, rng)
}

/// A rope-sized data set: 24 inputs, 21 smooth outputs of them, with noise.
pub fn rope_data(n: usize) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let x = DMatrix::from_fn(n, 24, |_, _| 0.3 * gauss(&mut rng));
    let y = DMatrix::from_fn(n, 21, |i, a| {
        0.1 * (x[(i, a)] + 0.5 * x[(i, 21 + a % 3)]).sin() + 0.02 * x[(i, (a + 1) % 24)] + 0.002 * gauss(&mut rng)
    });
    (x, y)
}

/// The rope task's shape: 21 state values, the ends-together cost, an 8-step horizon.
pub fn rope_task() -> Task {
    let d = 21;
    let mut start_cov = vec![0.0; d * d];
    for i in 0..d {
        start_cov[i * d + i] = 1e-4;
    }
    Task {
        state_dim: d,
        angles: vec![],
        policy_inputs: (0..d).collect(),
        dynamics_inputs: (0..d).collect(),
        horizon: 8,
        start_mean: vec![0.0; d],
        start_cov,
        cost: Cost {
            terms: vec![Saturating {
                dims: vec![18, 19],
                target: vec![0.0, 0.0],
                w: vec![1.0, 0.0, 0.0, 1.0],
                width: 0.5,
                weight: 1.0,
            }],
        },
    }
}

/// The rope policy's shape: an RBF network of 30 centres on the 21 state values,
/// bounds `r ≤ 0.09 m`, a unit direction range and `φ ≤ π/2`.
pub fn rope_policy() -> Policy {
    Policy::rbf(
        30,
        vec![0.09, 1.0, std::f64::consts::FRAC_PI_2],
        &[0.0; 21],
        &[0.1; 21],
        &[1.0; 21],
        2,
    )
}
