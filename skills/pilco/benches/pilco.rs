//! PILCO's costs at the cart-pole's and the rope task's sizes (seed 002: 21 state
//! and 3 action dimensions, 160 to 360 training points, 8-step horizons).
//!
//! `cargo bench -p pilco --bench pilco`

#[path = "support/rope.rs"]
mod rope;

use criterion::{Criterion, criterion_group, criterion_main};
use nalgebra::DMatrix;
use pilco::cascade::{dynamics_tensors, dynamics_tensors_with, value_and_gradient};
use pilco::{Covariance, Gp, Training, cartpole};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rope::{gauss, rope_data, rope_policy, rope_task};
use std::time::Duration;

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
        let policy = rope_policy();
        g.bench_function(format!("policy_evaluation/rope_{n}"), |b| {
            b.iter(|| value_and_gradient(&task, &dynamics, &policy, &policy.params).expect("J"))
        });
        let diagonal = dynamics_tensors_with(&gp, Covariance::Diagonal).expect("tensors");
        g.bench_function(format!("policy_evaluation_diagonal/rope_{n}"), |b| {
            b.iter(|| value_and_gradient(&task, &diagonal, &policy, &policy.params).expect("J"))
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
