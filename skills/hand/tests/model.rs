//! The hand world obeys its own numbers, and the reduced model MPPI rolls
//! out predicts it.

use hand::params::{HandParams, ObjectParams, STEP};
use hand::reduced::ReducedHand;
use hand::task::pinched_world;
use hand::world::HandWorld;
use rand::SeedableRng;
use rand_distr::{Distribution, Normal};

/// Where a free finger pulled by `pull` comes to rest: each joint where its
/// spring balances the tendon, `K (q - rest) = r_j T`, within its limits.
fn balance(p: &HandParams, pull: f64) -> [f64; 3] {
    [0, 1, 2].map(|j| {
        let (lo, hi) = p.joint_limits[j];
        (p.spring_rest + p.moment_arm[j] * pull / p.spring_k).clamp(lo, hi)
    })
}

#[test]
fn a_free_finger_settles_where_tendon_and_springs_balance() {
    let p = HandParams::default();
    // The object far below the hand: nothing touches the fingers.
    let far = HandWorld::new(&p, &ObjectParams::default(), [[0.0; 3]; 2], [0.0, -0.5]);
    for pull in [1.0, 2.0] {
        let mut w = far.clone();
        let mut r = ReducedHand::from_world(&w);
        w.set_pull([pull, 0.0]);
        r.set_pull([pull, 0.0]);
        for _ in 0..(3.0 / STEP) as usize {
            w.step();
            r.step();
        }
        let want = balance(&p, pull);
        for (name, q) in [("world", w.state().q), ("reduced", r.state().q)] {
            for j in 0..3 {
                assert!(
                    (q[0][j] - want[j]).abs() < 0.02,
                    "{name}, {pull} N: joint {j} at {:.3} rad, balance at {:.3}",
                    q[0][j],
                    want[j]
                );
            }
            // The slack finger rests on its lower limits.
            for (j, lim) in p.joint_limits.iter().enumerate() {
                assert!(
                    (q[1][j] - lim.0).abs() < 0.02,
                    "{name}: slack joint {j} at {:.3}",
                    q[1][j]
                );
            }
        }
    }
}

#[test]
fn the_reduced_model_predicts_the_pinched_object() {
    let p = HandParams::default();
    let start = pinched_world(&p, &ObjectParams::default(), -0.015, [3.0, 3.0]);
    let template = ReducedHand::from_world(&start);
    let noise = Normal::new(0.0, 0.1).expect("a normal");
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    let (mut errors, mut moves, mut agree) = (Vec::new(), Vec::new(), 0);
    let mut still = start.clone();
    for _ in 0..20 {
        still.step();
    }
    let base = still.state().object;
    for _ in 0..40 {
        // MPPI's perturbations of the pinch's 3 N, one action per 0.05 s.
        let u: Vec<[f64; 2]> = (0..4)
            .map(|_| [-0.4 + noise.sample(&mut rng), -0.4 + noise.sample(&mut rng)])
            .collect();
        let (mut w, mut r) = (start.clone(), template.clone());
        for t in 0..20 {
            w.set_action(u[t / 5]);
            r.set_action(u[t / 5]);
            w.step();
            r.step();
        }
        let (a, b) = (w.state().object, r.state().object);
        errors.push((a[0] - b[0]).hypot(a[1] - b[1]));
        moves.push((a[0] - base[0]).hypot(a[1] - base[1]));
        agree += usize::from(w.contacts().pinched() == r.contacts().pinched());
    }
    assert!(agree >= 30, "the fingertip pinch at the end agrees in {agree} of 40");
    errors.sort_by(f64::total_cmp);
    moves.sort_by(f64::total_cmp);
    let (e, m) = (errors[errors.len() / 2], moves[moves.len() / 2]);
    assert!(
        e < 0.0005,
        "median error of the predicted object position {:.2} mm",
        e * 1e3
    );
    assert!(
        e < 0.5 * m,
        "the model's error ({:.2} mm) must be well below what the perturbations change ({:.2} mm)",
        e * 1e3,
        m * 1e3
    );
}
