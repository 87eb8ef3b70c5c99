use hand::episode::{EpisodeConfig, run};
use hand::mppi::MppiConfig;
use hand::params::{HandParams, ObjectParams, CONTROL_EVERY};
use hand::task::{Goal, Weights, pinched_world};
fn main() {
    let p = HandParams::default();
    let o = ObjectParams::default();
    let seed: u64 = std::env::args().nth(1).and_then(|a| a.parse().ok()).unwrap_or(1);
    let pf: f64 = std::env::var("PF").ok().and_then(|v| v.parse().ok()).unwrap_or(3.0);
    let mut w = pinched_world(&p, &o, -0.015, [pf, pf]);
    let s0 = w.state();
    let goal = Goal { position: [-s0.object[0], s0.object[1]], orientation: None };
    // roll right with the skill's stopping rule
    let mut ctl = hand::mppi::Mppi::new(MppiConfig { seed, ..MppiConfig::default() }, w.pull().map(hand::params::action_of_pull));
    let mut model = w.clone();
    for step in 0..1000u32 {
        let st = w.state();
        let e = (goal.position[0]-st.object[0]).hypot(goal.position[1]-st.object[1]);
        if step % CONTROL_EVERY == 0 {
            if e <= 0.01 && w.contacts().pinched() && st.object_vel[0].hypot(st.object_vel[1]) < 0.01 && step > 0 { println!("reached at {step}: ({:.4},{:.4}) e {:.1}", st.object[0], st.object[1], e*1e3); break; }
            let plan = ctl.plan(&mut model, &st, &goal, &Weights::default());
            w.set_action(plan.action);
        }
        w.step();
    }
    let st = w.state();
    let start = w.clone();
    for r in [2.0, 2.5, 3.0, 3.5, 4.0, 5.0] {
        let mut line = format!("right {r}:");
        for l in [0.5, 1.0, 1.5, 2.0, 2.5, 3.0] {
        let mut w = start.clone();
        w.set_pull([r, l]);
        let mut lost = 0;
        for _ in 0..100 { w.step(); if !w.contacts().pinched() { lost += 1; } }
        let s = w.state();
        line += &format!(" L{l}:({:+.1},{:+.1}{})", (s.object[0]-st.object[0])*1000.0, (s.object[1]-st.object[1])*1000.0, if lost > 0 {"!"} else {""});
        }
        println!("{line}");
    }
    let back = Goal { position: [s0.object[0], st.object[1]], orientation: None };
    let w4: f64 = std::env::args().nth(2).and_then(|a| a.parse().ok()).unwrap_or(0.5);
    let noise: f64 = std::env::args().nth(3).and_then(|a| a.parse().ok()).unwrap_or(0.1);
    let lambda: f64 = std::env::args().nth(4).and_then(|a| a.parse().ok()).unwrap_or(0.03);
    let ep = run(&mut w, &back, &Weights { no_contact: w4, ..Weights::default() }, MppiConfig { seed, noise, lambda, ..MppiConfig::default() }, &EpisodeConfig { steps: 1000, tolerance: 0.01 }, |s| if s.step % 100 == 0 { println!("back {}: ({:.4},{:.4}) e {:.1} pulls {:.2?} pinched {}", s.step, s.object[0], s.object[1], s.error*1e3, s.pull, s.pinched) });
    println!("{:?} {:.1}", ep.ending, ep.terminal_error*1e3);
}
