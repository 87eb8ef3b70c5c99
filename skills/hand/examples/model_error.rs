//! How well MPPI's cheaper rollout models predict the rapier hand world.
//!
//! `cargo run --release -p hand --example model_error [-- WORLD...]`:
//! along a closed-loop episode (MPPI on the full world, seed 0) of each
//! condition (`baseline`, `r3`, `r5`, `r6`, `m20`, `m50`, `m150`, `m200`;
//! default all), at every 5th control period, 100 control sequences with
//! MPPI's noise are rolled out for the horizon (20 steps) on the full
//! world and on the reduced model. Printed: the error of the reduced
//! model's object position after the horizon, how often its fingertip
//! pinch at the end agrees with the full world's, and the time per
//! rollout; beside them, how far the perturbations move the object from
//! where the unperturbed sequence takes it (what the model must resolve).

use hand::episode::{EpisodeConfig, run};
use hand::mppi::MppiConfig;
use hand::params::{CONTROL_EVERY, HandParams, ObjectParams};
use hand::reduced::ReducedHand;
use hand::task::{Goal, Weights, pinched_world};
use hand::world::HandWorld;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};
use std::time::Instant;

const PROBES: usize = 100;

fn condition(name: &str) -> ObjectParams {
    let (mass, radius) = match name {
        "r3" => (0.1, 0.03),
        "r5" => (0.1, 0.05),
        "r6" => (0.1, 0.06),
        "m20" => (0.02, 0.04),
        "m50" => (0.05, 0.04),
        "m150" => (0.15, 0.04),
        "m200" => (0.2, 0.04),
        _ => (0.1, 0.04),
    };
    ObjectParams {
        mass,
        radius,
        ..ObjectParams::default()
    }
}

fn quantile(v: &mut [f64], f: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * f) as usize]
}

fn main() {
    let mut names: Vec<String> = std::env::args().skip(1).collect();
    if names.is_empty() {
        names = ["baseline", "r3", "r5", "r6", "m20", "m50", "m150", "m200"]
            .map(String::from)
            .to_vec();
    }
    println!(
        "| condition | probes | reduced: error median / p90 / max (mm) | pinch agrees | perturbations move the object median / p90 (mm) |"
    );
    println!("|---|---|---|---|---|");
    let (mut t_full, mut t_reduced, mut n_roll) = (0.0, 0.0, 0usize);
    for name in &names {
        let p = HandParams::default();
        let o = condition(name);
        let start = pinched_world(&p, &o, -0.015, [3.0, 3.0]);
        let s0 = start.state();
        let goal = Goal {
            position: [-s0.object[0], s0.object[1]],
            orientation: None,
        };
        let cfg = MppiConfig::default();
        let mut w = start.clone();
        let ep = run(
            &mut w,
            &goal,
            &Weights::default(),
            cfg,
            &EpisodeConfig::default(),
            |_| {},
        );
        let normal = Normal::new(0.0, cfg.noise).expect("a normal");
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let (mut red, mut moves) = (Vec::new(), Vec::new());
        let (mut agree, mut total) = (0usize, 0usize);
        let mut replay: HandWorld = start.clone();
        let knots = cfg.horizon.div_ceil(CONTROL_EVERY as usize);
        for s in &ep.samples {
            if s.step % (5 * CONTROL_EVERY) == 0 {
                let nominal = vec![s.pull.map(hand::params::action_of_pull); knots];
                let mut unperturbed = replay.clone();
                for t in 0..cfg.horizon {
                    unperturbed.set_action(nominal[t / CONTROL_EVERY as usize]);
                    unperturbed.step();
                }
                let base = unperturbed.state().object;
                let template = ReducedHand::from_world(&replay);
                for _ in 0..PROBES {
                    let u: Vec<[f64; 2]> = nominal
                        .iter()
                        .map(|u| {
                            [
                                (u[0] + normal.sample(&mut rng)).clamp(-1.0, 1.0),
                                (u[1] + normal.sample(&mut rng)).clamp(-1.0, 1.0),
                            ]
                        })
                        .collect();
                    let t0 = Instant::now();
                    let mut full = replay.clone();
                    for t in 0..cfg.horizon {
                        full.set_action(u[t / CONTROL_EVERY as usize]);
                        full.step();
                    }
                    let t1 = Instant::now();
                    let mut r = template.clone();
                    for t in 0..cfg.horizon {
                        r.set_action(u[t / CONTROL_EVERY as usize]);
                        r.step();
                    }
                    let t2 = Instant::now();
                    t_full += (t1 - t0).as_secs_f64();
                    t_reduced += (t2 - t1).as_secs_f64();
                    n_roll += 1;
                    let f = full.state().object;
                    let rs = r.state().object;
                    red.push((rs[0] - f[0]).hypot(rs[1] - f[1]) * 1e3);
                    moves.push((base[0] - f[0]).hypot(base[1] - f[1]) * 1e3);
                    total += 1;
                    if full.contacts().pinched() == r.contacts().pinched() {
                        agree += 1;
                    }
                }
            }
            replay.set_pull(s.pull);
            replay.step();
        }
        println!(
            "| {name} | {total} | {:.2} / {:.2} / {:.2} | {:.0}% | {:.2} / {:.2} |",
            quantile(&mut red, 0.5),
            quantile(&mut red, 0.9),
            quantile(&mut red, 1.0),
            100.0 * agree as f64 / total as f64,
            quantile(&mut moves, 0.5),
            quantile(&mut moves, 0.9),
        );
    }
    println!(
        "one rollout of {} steps: full world {:.0} us, reduced model {:.1} us ({:.0}x faster)",
        MppiConfig::default().horizon,
        t_full * 1e6 / n_roll as f64,
        t_reduced * 1e6 / n_roll as f64,
        t_full / t_reduced
    );
}
