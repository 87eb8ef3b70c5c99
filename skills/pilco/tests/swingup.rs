//! PILCO's standard benchmark, seeded: from one episode of random forces, PILCO
//! learns to swing the cart-pole up and hold it upright within a handful of 4 s
//! trials, and the model foresaw it.

use pilco::Learner;
use pilco::cartpole::{self, CartPole};

#[test]
fn a_seeded_run_swings_the_cart_pole_up_in_a_handful_of_trials() {
    let seed = 1;
    let mut learner =
        Learner::new(cartpole::task(), cartpole::policy(10, seed), cartpole::settings(seed)).expect("a valid task");
    let mut env = CartPole::new(seed, 0.01);
    learner.explore(&mut env).expect("random episode");
    let random = learner.trials[0].observed_total();
    assert!(!cartpole::swung_up(&learner.trials[0].states));
    for _ in 0..6 {
        let t = learner.iterate(&mut env).expect("an iteration");
        if cartpole::swung_up(&t.states) {
            let (observed, predicted) = (t.observed_total(), t.predicted_total());
            assert!(
                observed < 0.4 * random,
                "swung up, but the cost {observed:.1} is not far below the random episode's {random:.1}"
            );
            assert!(
                (predicted - observed).abs() < 0.3 * observed.max(predicted),
                "the model predicted J = {predicted:.1} for a trial that cost {observed:.1}"
            );
            return;
        }
    }
    let costs: Vec<String> = learner
        .trials
        .iter()
        .map(|t| format!("{:.1}", t.observed_total()))
        .collect();
    panic!(
        "no swing-up in 6 learning trials (observed J per trial: {})",
        costs.join(", ")
    );
}
