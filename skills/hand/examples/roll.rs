use hand::episode::*;
use hand::mppi::MppiConfig;
use hand::params::*;
use hand::task::*;
fn main() {
    let a: Vec<f64> = std::env::args().skip(1).map(|a| a.parse().unwrap()).collect();
    let (x0, gx, k, pull, lambda, noise) = (a[0], a[1], a[2] as usize, a[3], a[4], a[5]);
    let p = HandParams::default();
    let o = ObjectParams::default();
    let mut w = pinched_world(&p, &o, x0, [pull, pull]);
    let st = w.state();
    println!(
        "start ({:.4},{:.4}) contacts {:?}",
        st.object[0],
        st.object[1],
        w.contacts().links
    );
    let goal = Goal {
        position: [gx, st.object[1]],
        orientation: None,
    };
    let cfg = MppiConfig {
        samples: k,
        lambda,
        noise,
        ..Default::default()
    };
    let t0 = std::time::Instant::now();
    let ep = run(
        &mut w,
        &goal,
        &Weights::default(),
        cfg,
        &EpisodeConfig {
            steps: 1000,
            tolerance: 0.005,
            stop_at_goal: false,
        },
        |s| {
            if s.step % 100 == 0 {
                println!(
                    "step {} err {:.4} obj ({:.4},{:.4}) pull [{:.2},{:.2}] pinched {} F {:.2}",
                    s.step, s.error, s.object[0], s.object[1], s.pull[0], s.pull[1], s.pinched, s.pinch_force
                );
            }
        },
    );
    println!(
        "{:?} terminal {:.4} steps {} cost {:.2} in {:?}",
        ep.ending,
        ep.terminal_error,
        ep.steps,
        ep.cumulative_cost,
        t0.elapsed()
    );
}
