//! One rolling episode in process, with a line of progress every 0.5 s.
//!
//! `cargo run --release -p hand --example roll -- START_X GOAL_X K PULL LAMBDA NOISE HORIZON [full] [RADIUS MASS]`,
//! e.g. `-- -0.015 0.013 1000 3 0.5 0.25 20`: the object pinched with
//! PULL N near START_X, rolled to GOAL_X at the same height by MPPI.

use hand::episode::{EpisodeConfig, run};
use hand::mppi::{Model, MppiConfig};
use hand::params::{HandParams, ObjectParams};
use hand::task::{Goal, Weights, pinched_world};

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let num = |i: usize, d: f64| args.get(i).and_then(|a| a.parse().ok()).unwrap_or(d);
    let (x0, gx, pull) = (num(0, -0.015), num(1, 0.013), num(3, 3.0));
    let cfg = MppiConfig {
        samples: num(2, 1000.0) as usize,
        lambda: num(4, 0.5),
        noise: num(5, 0.25),
        horizon: num(6, 20.0) as usize,
        model: if args.get(7).is_some_and(|m| m == "full") {
            Model::Full
        } else {
            Model::Reduced
        },
        ..MppiConfig::default()
    };
    let o = ObjectParams {
        radius: num(8, 0.04),
        mass: num(9, 0.1),
        ..ObjectParams::default()
    };
    let mut w = pinched_world(&HandParams::default(), &o, x0, [pull, pull]);
    let st = w.state();
    println!("start ({:.4}, {:.4}), {cfg:?}", st.object[0], st.object[1]);
    let goal = Goal {
        position: [gx, st.object[1]],
        orientation: None,
    };
    let t0 = std::time::Instant::now();
    let ep = run(
        &mut w,
        &goal,
        &Weights::default(),
        cfg,
        &EpisodeConfig::default(),
        |s| {
            if s.step % 50 == 0 && std::env::var_os("QUIET").is_none() {
                println!(
                    "step {:4}: error {:5.1} mm, object ({:.4}, {:.4}), pulls {:.2} / {:.2} N, pinched {}",
                    s.step,
                    s.error * 1e3,
                    s.object[0],
                    s.object[1],
                    s.pull[0],
                    s.pull[1],
                    s.pinched
                );
            }
        },
    );
    println!(
        "{:?}: terminal error {:.1} mm after {} steps, cumulative cost {:.1}, {:.1} s",
        ep.ending,
        ep.terminal_error * 1e3,
        ep.steps,
        ep.cumulative_cost,
        t0.elapsed().as_secs_f64()
    );
}
