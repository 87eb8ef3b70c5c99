//! How well the linearised rollout model predicts the rapier hand world.
//!
//! `cargo run --release -p hand --example model_error`: along a baseline
//! episode (MPPI, seed 0), at every 10th control period, 200 perturbed
//! control sequences (MPPI's noise) are rolled out on the full world and
//! predicted by the linearisation; the error of the predicted object
//! position after the horizon (20 steps) is compared with how far the
//! perturbations move the object.

use hand::episode::{EpisodeConfig, run};
use hand::mppi::{Linearization, MppiConfig};
use hand::params::{CONTROL_EVERY, HandParams, ObjectParams};
use hand::task::{Goal, Weights, pinched_world};
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

fn main() {
    let p = HandParams::default();
    let o = ObjectParams::default();
    let start = pinched_world(&p, &o, -0.015, [3.0, 3.0]);
    let y = start.state().object[1];
    let goal = Goal {
        position: [-start.state().object[0], y],
        orientation: None,
    };
    let mut w = start.clone();
    let cfg = MppiConfig::default();
    let ep = run(
        &mut w,
        &goal,
        &Weights::default(),
        cfg,
        &EpisodeConfig {
            steps: 1000,
            tolerance: 0.01,
        },
        |_| {},
    );
    // Replay to the probed states.
    let mut replay = start.clone();
    let normal = Normal::new(0.0, cfg.noise).expect("a normal");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let (mut errs, mut moves) = (Vec::new(), Vec::new());
    let mut lin_time = 0.0;
    for s in &ep.samples {
        if s.step % (10 * CONTROL_EVERY) == 0 {
            // The nominal sequence holds the action being applied.
            let nominal = vec![s.pull.map(hand::params::action_of_pull); cfg.horizon.div_ceil(CONTROL_EVERY as usize)];
            let t1 = std::time::Instant::now();
            let lin = Linearization::new(&replay, &nominal, cfg.horizon);
            lin_time += t1.elapsed().as_secs_f64();
            let base = lin.final_object(&vec![[0.0; 2]; nominal.len()]);
            for _ in 0..200 {
                let deltas: Vec<[f64; 2]> = nominal
                    .iter()
                    .map(|u| {
                        let d = [normal.sample(&mut rng), normal.sample(&mut rng)];
                        [
                            (u[0] + d[0]).clamp(-1.0, 1.0) - u[0],
                            (u[1] + d[1]).clamp(-1.0, 1.0) - u[1],
                        ]
                    })
                    .collect();
                let pred = lin.final_object(&deltas);
                let mut full = replay.clone();
                for t in 0..cfg.horizon {
                    let i = t / CONTROL_EVERY as usize;
                    full.set_action([nominal[i][0] + deltas[i][0], nominal[i][1] + deltas[i][1]]);
                    full.step();
                }
                let f = full.state().object;
                errs.push((pred[0] - f[0]).hypot(pred[1] - f[1]) * 1e3);
                moves.push((base[0] - f[0]).hypot(base[1] - f[1]) * 1e3);
            }
        }
        replay.set_pull(s.pull);
        replay.step();
    }
    errs.sort_by(f64::total_cmp);
    moves.sort_by(f64::total_cmp);
    let q = |v: &[f64], f: f64| v[((v.len() - 1) as f64 * f) as usize];
    println!(
        "{} predictions over {} states: object position error after {} steps: median {:.2} mm, p90 {:.2} mm, max {:.2} mm; \
         the perturbations move the object by median {:.2} mm, p90 {:.2} mm (from the nominal); {:.1} ms per linearisation",
        errs.len(),
        errs.len() / 200,
        cfg.horizon,
        q(&errs, 0.5),
        q(&errs, 0.9),
        q(&errs, 1.0),
        q(&moves, 0.5),
        q(&moves, 0.9),
        lin_time * 1e3 / (errs.len() / 200) as f64
    );
}
