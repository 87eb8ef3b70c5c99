//! MPPI's cost per control period and the physics step behind it.
//!
//! `cargo bench -p hand --bench mppi`: `hand/step` is one MDP step (0.01 s,
//! two physics substeps) of the rapier hand world, `hand/clone` a copy of
//! it, `reduced/step` one step of the reduced model; `mppi/MODEL/KxT/N` is
//! one control period of Algorithm 2 (K rollouts of T steps, each on a copy
//! of the model, costs and the update included) on a rayon pool of N
//! threads. The target: 1000 x 20 within the 50 ms period.

use criterion::{BenchmarkId, Criterion, criterion_group, criterion_main};
use hand::mppi::{Model, Mppi, MppiConfig};
use hand::params::{HandParams, ObjectParams};
use hand::reduced::ReducedHand;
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
    c.bench_function("reduced/step", |b| {
        let mut r = ReducedHand::from_world(&world);
        b.iter(|| r.step())
    });
    let mut g = c.benchmark_group("mppi");
    g.sample_size(10);
    let runs = [
        ("full", Model::Full, 48usize, 20usize),
        ("reduced", Model::Reduced, 1000, 20),
        ("reduced", Model::Reduced, 1000, 40),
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
