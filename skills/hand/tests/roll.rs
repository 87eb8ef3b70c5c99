//! MPPI (its defaults: 1000 samples on the reduced model) rolls the object
//! between the fingertips of the rapier hand world (closed loop, lockstep,
//! seeded): the baseline, the goal swap, a drop,
//! and the same seed giving the same run.

use hand::episode::{Ending, EpisodeConfig, run};
use hand::mppi::MppiConfig;
use hand::params::{HandParams, ObjectParams};
use hand::task::{Goal, Weights, pinched_world};

fn episode(start_x: f64, goal: [f64; 2], steps: u32, seed: u64, weights: Weights) -> hand::episode::Episode {
    let p = HandParams::default();
    let o = ObjectParams::default();
    let mut w = pinched_world(&p, &o, start_x, [3.0, 3.0]);
    let y = w.state().object[1];
    let goal = Goal {
        position: [goal[0], if goal[1].is_nan() { y } else { goal[1] }],
        orientation: None,
    };
    let cfg = MppiConfig {
        seed,
        ..MppiConfig::default()
    };
    let ep = EpisodeConfig { steps, tolerance: 0.01 };
    run(&mut w, &goal, &weights, cfg, &ep, |_| {})
}

#[test]
fn baseline_rolls_left_to_right() {
    let ep = episode(-0.015, [0.013, f64::NAN], 1000, 1, Weights::default());
    let first = ep.samples[0].error;
    assert!(first > 0.02, "the task starts 2+ cm away, got {first}");
    assert_eq!(ep.ending, Ending::Reached, "terminal error {}", ep.terminal_error);
    assert!(ep.terminal_error < 0.01);
    let pinched = ep.samples.iter().filter(|s| s.pinched).count() as f64 / ep.samples.len() as f64;
    assert!(
        pinched > 0.9,
        "both fingertips touch the object {:.0}% of the time",
        pinched * 100.0
    );
}

#[test]
fn goal_swap_rolls_right_to_left() {
    let ep = episode(0.015, [-0.013, f64::NAN], 1000, 2, Weights::default());
    assert_eq!(ep.ending, Ending::Reached, "terminal error {}", ep.terminal_error);
}

#[test]
fn a_goal_outside_the_hand_drops_the_object() {
    // Told to take the object out past the fingertips, with no reward for
    // keeping the pinch, MPPI pushes it out of the hand.
    let w = Weights {
        no_contact: 0.0,
        ..Weights::default()
    };
    let ep = episode(-0.015, [0.0, -0.3], 1000, 3, w);
    assert_eq!(ep.ending, Ending::Dropped);
    assert!(ep.steps < 1000);
}

#[test]
fn the_same_seed_gives_the_same_run() {
    let a = episode(-0.015, [0.013, f64::NAN], 60, 7, Weights::default());
    let b = episode(-0.015, [0.013, f64::NAN], 60, 7, Weights::default());
    assert_eq!(a.samples, b.samples);
    let c = episode(-0.015, [0.013, f64::NAN], 60, 8, Weights::default());
    assert_ne!(a.samples, c.samples, "another seed samples other perturbations");
}
