//! MPPI's cost per control period and the physics step behind it.
//!
//! `cargo bench -p hand --bench mppi`: `hand/step` is one MDP step (0.01 s,
//! two physics substeps) of the hand world, `hand/clone` a copy of it;
//! `mppi/full/K/threads` is one control period of Algorithm 2 (K rollouts
//! of 20 steps, each on a clone of the world) on a rayon pool of 1 or 2
//! threads; `mppi/linearized/K-T/threads` the same with the linearised
//! model (horizon T).

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use hand::mppi::{Model, Mppi, MppiConfig};
use hand::params::{HandParams, ObjectParams};
use hand::task::{Goal, Weights, pinched_world};

fn bench(c: &mut Criterion) {
    let p = HandParams::default();
    let o = ObjectParams::default();
    let world = pinched_world(&p, &o, -0.015, [3.0, 3.0]);
    let st = world.state();
    let goal = Goal {
        position: [0.013, st.object[1]],
        orientation: None,
    };
    c.bench_function("hand/step", |b| {
        let mut w = world.clone();
        b.iter(|| w.step())
    });
    c.bench_function("hand/clone", |b| b.iter(|| std::hint::black_box(world.clone())));
    let mut g = c.benchmark_group("mppi");
    g.sample_size(10);
    let runs = [
        ("full", Model::Full, 48usize, 20usize),
        ("full", Model::Full, 256, 20),
        ("linearized", Model::Linearized, 1000, 20),
        ("linearized", Model::Linearized, 1000, 40),
    ];
    for (name, model, k, horizon) in runs {
        for threads in [1usize, 2] {
            let pool = rayon::ThreadPoolBuilder::new()
                .num_threads(threads)
                .build()
                .expect("a pool");
            let id = BenchmarkId::new(format!("{name}/{k}x{horizon}"), threads);
            g.bench_function(id, |b| {
                let mut model_world = world.clone();
                let mut ctl = Mppi::new(
                    MppiConfig {
                        samples: k,
                        horizon,
                        model,
                        ..MppiConfig::default()
                    },
                    [-0.4, -0.4],
                );
                b.iter(|| pool.install(|| ctl.plan(&mut model_world, &st, &goal, &Weights::default())))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
