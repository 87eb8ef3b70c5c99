use pilco::cartpole::{self, CartPole};
use pilco::{Learner, Policy, Settings};
fn main() {
    let task = cartpole::task();
    let policy = Policy::rbf(
        50,
        vec![cartpole::MAX_FORCE],
        &[0.0, 0.0, 0.0, 0.0, -1.0],
        &[0.1, 0.1, 0.1, 0.1, 0.1],
        &[1.0, 1.0, 1.0, 0.7, 0.7],
        1,
    );
    let iters: u64 = std::env::args().nth(1).map(|a| a.parse().unwrap()).unwrap_or(30);
    let mut l = Learner::new(
        task,
        policy,
        Settings {
            policy_iterations: iters,
            ..Settings::default()
        },
    )
    .unwrap();
    let mut env = CartPole::new(1, 0.01);
    l.explore(&mut env).unwrap();
    for _ in 0..10 {
        let t = l.iterate(&mut env).unwrap();
        println!(
            "it {} data {} gp {:.1}s pol {:.1}s evals {} pred {:.2} obs {:.2} final d {:.3} up {}",
            t.iteration,
            t.data,
            t.gp_seconds,
            t.policy_seconds,
            t.evaluations,
            t.predicted_total(),
            t.observed_total(),
            cartpole::tip_distance(t.states.last().unwrap()),
            cartpole::swung_up(&t.states)
        );
    }
}
