//! PILCO's costs at the cart-pole's and the rope task's sizes (seed 002: 21 state
//! and 3 action dimensions, 160 to 360 training points, 8-step horizons).
//!
//! `cargo bench -p pilco --bench pilco`

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::DMatrix;
use pilco::cascade::{Task, dynamics_tensors, value_and_gradient};
use pilco::cost::{Cost, Saturating};
use pilco::{Gp, Policy, Training, cartpole};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use std::time::Duration;

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    Distribution::<f64>::sample(&StandardNormal, rng)
}

/// A rope-sized data set: 24 inputs, 21 smooth outputs of them, with noise.
fn rope_data(n: usize) -> (DMatrix<f64>, DMatrix<f64>) {
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let x = DMatrix::from_fn(n, 24, |_, _| 0.3 * gauss(&mut rng));
    let y = DMatrix::from_fn(n, 21, |i, a| {
        0.1 * (x[(i, a)] + 0.5 * x[(i, 21 + a % 3)]).sin() + 0.02 * x[(i, (a + 1) % 24)] + 0.002 * gauss(&mut rng)
    });
    (x, y)
}

/// The rope task's shape: 21 state values, the ends-together cost, an 8-step horizon.
fn rope_task() -> Task {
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

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("pilco");
    g.sample_size(10)
        .measurement_time(Duration::from_secs(20))
        .warm_up_time(Duration::from_secs(1));
    for n in [160, 360] {
        let (x, y) = rope_data(n);
        let cold = Training {
            restarts: 0,
            ..Training::default()
        };
        let gp = Gp::train(x.clone(), y.clone(), None, &cold).expect("trains");
        // Warm-started from the last iteration's hyper-parameters, as in the learning loop.
        g.bench_function(format!("gp_training/rope_{n}"), |b| {
            b.iter(|| Gp::train(x.clone(), y.clone(), Some(&gp.hyp), &cold).expect("trains"))
        });
        let task = rope_task();
        let dynamics = dynamics_tensors(&gp).expect("tensors");
        let policy = Policy::rbf(
            30,
            vec![0.09, 1.0, std::f64::consts::FRAC_PI_2],
            &[0.0; 21],
            &[0.1; 21],
            &[1.0; 21],
            2,
        );
        g.bench_function(format!("policy_evaluation/rope_{n}"), |b| {
            b.iter(|| value_and_gradient(&task, &dynamics, &policy, &policy.params).expect("J"))
        });
    }
    let task = cartpole::task();
    for n in [40, 200] {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut inputs = Vec::new();
        let mut targets = Vec::new();
        for _ in 0..n {
            let s = [
                0.5 * gauss(&mut rng),
                gauss(&mut rng),
                2.0 * gauss(&mut rng),
                3.0 * gauss(&mut rng),
            ];
            let u = 5.0 * gauss(&mut rng);
            let next = cartpole::advance(&s, u);
            inputs.push(task.gp_input(&s, &[u]));
            targets.push((0..4).map(|i| next[i] - s[i]).collect::<Vec<_>>());
        }
        let x = DMatrix::from_fn(n, 6, |i, j| inputs[i][j]);
        let y = DMatrix::from_fn(n, 4, |i, j| targets[i][j]);
        let gp = Gp::train(
            x,
            y,
            None,
            &Training {
                restarts: 0,
                ..Training::default()
            },
        )
        .expect("trains");
        let dynamics = dynamics_tensors(&gp).expect("tensors");
        let policy = cartpole::policy(10, 1);
        g.bench_function(format!("policy_evaluation/cartpole_{n}"), |b| {
            b.iter(|| value_and_gradient(&task, &dynamics, &policy, &policy.params).expect("J"))
        });
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
