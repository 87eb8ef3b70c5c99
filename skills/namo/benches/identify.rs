//! Identification benchmark: 50 randomly drawn hidden constraints (class,
//! joint position on the table, coefficients, mass 20-60 kg), each learned
//! from 4 s of push or pull data, printed as a table; then criterion times
//! one estimate and one planning rollout.
//!
//! The data come from a richer world than the robot's belief
//! (`namo::synth`: corner casters beside the hidden joint, impedance
//! controlled grippers, noisy poses and forces, 100 Hz).
//!
//! Run: `cargo bench -p namo --bench identify`. Harder conditions:
//! `IDENTIFY_FORCE_NOISE=5 IDENTIFY_SECS=1.5 cargo bench -p namo --bench
//! identify` (force noise in N, seconds of data; the turns come at the
//! same fractions of it). Other draws of the 50 cases: `IDENTIFY_SEED=N`
//! (default 2024).

use std::time::Instant;

use criterion::Criterion;
use namo::learn::{Options, identify};
use namo::model::{Body, Class, Joint};
use namo::synth::{Case as Truth, Conditions, record};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

struct Case {
    truth: Truth,
    class: Class,
}

fn draw(rng: &mut ChaCha8Rng, i: usize) -> Case {
    let half = if rng.random_bool(0.5) { (0.4, 0.4) } else { (0.6, 0.4) };
    let mass = rng.random_range(20.0..60.0);
    let class = [
        Class::Static,
        Class::Unconstrained,
        Class::Anisotropic,
        Class::FixedPoint,
    ][i % 4];
    let mut big = || rng.random_range(0.6..2.5);
    let (a, b, c) = (big(), big(), big());
    let mut small = || rng.random_range(0.0..0.1);
    let (d, e, f) = (small(), small(), small());
    let (mu_x, mu_y, mu_theta) = match class {
        Class::Static => (a, b, c),
        Class::Unconstrained => (d, e, f),
        Class::Anisotropic if rng.random_bool(0.5) => (a, e, f),
        Class::Anisotropic => (d, b, f),
        Class::FixedPoint => (a, b, f),
    };
    let wx = rng.random_range(-0.9..0.9) * half.0;
    let wy = rng.random_range(-0.9..0.9) * half.1;
    Case {
        truth: Truth {
            body: Body { half, mass },
            joint: Joint {
                wx,
                wy,
                mu_x,
                mu_y,
                mu_theta,
            },
            push: rng.random_bool(0.5),
        },
        class,
    }
}

/// The defaults (3 N, 4 s), or `IDENTIFY_FORCE_NOISE` and `IDENTIFY_SECS`.
fn conditions() -> Conditions {
    let var = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .map(|v| v.parse::<f64>().unwrap_or_else(|_| panic!("{k}={v} is not a number")))
            .unwrap_or(d)
    };
    Conditions {
        force_noise: var("IDENTIFY_FORCE_NOISE", 3.0),
        secs: var("IDENTIFY_SECS", 4.0),
    }
}

/// Error of the joint position that the data can determine: both
/// coordinates for a fixed point; for a wheel, the coordinate that sets the
/// lever of its constrained axis (a wheel resisting y fixes `wx`, and a
/// wheel resisting x fixes `wy`).
fn position_error(truth: &Joint, est: &Joint, class: Class) -> Option<f64> {
    match class {
        Class::FixedPoint => Some((est.wx - truth.wx).hypot(est.wy - truth.wy)),
        Class::Anisotropic if truth.mu_y > truth.mu_x => Some((est.wx - truth.wx).abs()),
        Class::Anisotropic => Some((est.wy - truth.wy).abs()),
        _ => None,
    }
}

fn main() {
    let seed = std::env::var("IDENTIFY_SEED").map_or(2024, |v| {
        v.parse::<u64>()
            .unwrap_or_else(|_| panic!("IDENTIFY_SEED={v} is not a whole number"))
    });
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let opts = Options::default();
    let cond = conditions();
    println!(
        "{:.1} s of data per case, force noise {:.1} N, poses 2 mm / 3 mrad",
        cond.secs, cond.force_noise
    );
    println!(
        "  # | class (true)  | class (learned) | data | mass true/est | joint true (x,y)  | joint est (x,y)   | mu true (x,y,th) | mu est (x,y,th)  | pos err | time"
    );
    let (mut right, mut pos_ok, mut pos_n, mut worst_t, mut total_t) = (0, 0, 0, 0.0f64, 0.0);
    let mut example = None;
    for i in 0..50 {
        let case = draw(&mut rng, i);
        let rec = record(&case.truth, cond, &mut rng);
        let t0 = Instant::now();
        let e = identify(&rec, &opts).expect("identify");
        let t = t0.elapsed().as_secs_f64();
        total_t += t;
        worst_t = worst_t.max(t);
        if e.class == case.class {
            right += 1;
        }
        let perr = position_error(&case.truth.joint, &e.joint, case.class);
        if let Some(p) = perr {
            pos_n += 1;
            if p < 0.05 {
                pos_ok += 1;
            }
        }
        let j = &case.truth.joint;
        println!(
            "{:>3} | {:<13} | {:<15} | {:<4} | {:>5.1} / {:>5.1} | ({:>6.3},{:>6.3}) | ({:>6.3},{:>6.3}) | ({:.2},{:.2},{:.2}) | ({:.2},{:.2},{:.2}) | {:>7} | {:.2} s{}",
            i + 1,
            case.class.name(),
            e.class.name(),
            if case.truth.push { "push" } else { "pull" },
            case.truth.body.mass,
            e.mass,
            j.wx,
            j.wy,
            e.joint.wx,
            e.joint.wy,
            j.mu_x,
            j.mu_y,
            j.mu_theta,
            e.joint.mu_x,
            e.joint.mu_y,
            e.joint.mu_theta,
            perr.map_or("-".to_string(), |p| format!("{:.1} cm", p * 100.0)),
            t,
            if e.class == case.class { "" } else { "  <- wrong class" }
        );
        if std::env::var_os("IDENTIFY_DEBUG").is_some()
            && (e.class != case.class || case.class == Class::FixedPoint || case.class == Class::Anisotropic)
        {
            let p0 = rec.poses[0];
            let moved = rec
                .poses
                .iter()
                .map(|p| (p.0 - p0.0).hypot(p.1 - p0.1))
                .fold(0.0, f64::max);
            let turned = rec.poses.iter().map(|p| (p.2 - p0.2).abs()).fold(0.0, f64::max);
            let j = case.truth.joint;
            let eq = Joint {
                mu_x: 0.8 * j.mu_x + 0.005,
                mu_y: 0.8 * j.mu_y + 0.005,
                mu_theta: 0.8 * j.mu_theta + 0.02,
                ..j
            };
            let at_truth = namo::learn::trajectory_loss(&rec, case.truth.body.mass, eq);
            println!("      still point {:?}", namo::learn::still_point(&rec.poses));
            println!(
                "      moved {moved:.3} m, turned {turned:.3} rad, loss {:.2e} (at the truth {at_truth:.2e}), spread {:?}",
                e.loss, e.spread
            );
        }
        if case.class == Class::FixedPoint && example.is_none() {
            example = Some(rec);
        }
    }
    println!(
        "\nclass right: {right}/50 (target >= 48); joint position within 5 cm: {pos_ok}/{pos_n} fixed-point and anisotropic cases; time per estimate: mean {:.2} s, worst {:.2} s (target < 1 s, one core)",
        total_t / 50.0,
        worst_t
    );
    let rec = example.expect("a fixed-point case");
    let mut c = Criterion::default().sample_size(10).configure_from_args();
    c.bench_function("identify/fixed_point_4s", |b| {
        b.iter(|| identify(&rec, &opts).expect("identify"))
    });
    // One belief-world rollout of a 3 s manipulation with the controller:
    // the planner's inner loop.
    let m = namo::plan::Manipulation {
        body: Body {
            half: (0.7, 0.35),
            mass: 38.0,
        },
        joint: Joint {
            wx: -0.6,
            wy: 0.3,
            mu_x: 2.5,
            mu_y: 2.5,
            mu_theta: 0.1,
        },
        object: namo::control::Pose::new(1.25, 0.0, 0.0),
        base: namo::control::Pose::default(),
        grasp: [(-0.7, 0.3), (-0.7, -0.3)],
        plan: vec![[-0.2, 0.05, 0.1]; 150],
        dt: 0.02,
        max_force: 150.0,
        config: namo::control::Config::default(),
    };
    c.bench_function("plan/rollout_3s", |b| b.iter(|| namo::plan::rollout(&m)));
    c.final_summary();
}
