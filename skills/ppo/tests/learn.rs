//! PPO on the rolling task, short and seeded: it learns (the cost falls by
//! a clear margin from the untrained policy's), a checkpoint reloads to the
//! same actions, and a bad checkpoint is an error that names the file.

use hand::task::Condition;
use ppo::env::RollEnv;
use ppo::policy::Policy;
use ppo::train::{PpoConfig, Trainer, evaluate};

fn baseline() -> RollEnv {
    RollEnv::of(Condition::named("hand-baseline").expect("the baseline"))
}

/// Episodes of 3 s (the trained roll takes under 1 s) so that a short run
/// sees many of them.
fn short() -> (RollEnv, PpoConfig) {
    let cfg = PpoConfig {
        rollout: 120,
        ..PpoConfig::default()
    };
    (baseline().with_steps(300), cfg)
}

#[test]
fn a_short_training_run_lowers_the_cost_clearly() {
    let (env, cfg) = short();
    let mut tr = Trainer::new(env.clone(), cfg, 3).expect("a trainer");
    // The untrained policy's mean holds the start pinch (3 N on both
    // tendons): the object stays where it is, about 27 mm from the goal.
    let (untrained, _, untrained_error) = evaluate(&tr.policy, &mut env.clone()).expect("an episode");
    for _ in 0..40 {
        tr.update().expect("an update");
    }
    let curve = tr.curve();
    let first = curve[..2].iter().map(|c| c.cost).sum::<f64>() / 2.0;
    let last = curve[curve.len() - 2..].iter().map(|c| c.cost).sum::<f64>() / 2.0;
    let (trained, dropped, error) = evaluate(&tr.policy, &mut env.clone()).expect("an episode");
    eprintln!(
        "training cost {first:.1} -> {last:.1}; deterministic {untrained:.1} -> {trained:.1}, error {:.1} -> {:.1} mm",
        untrained_error * 1e3,
        error * 1e3
    );
    // 192 k steps (about 9 s): the stochastic policy's cost falls to well
    // under half (seed 3: 230 -> 83), and its mean now rolls the object
    // towards the goal instead of holding it.
    assert!(last < 0.5 * first, "training cost {first:.1} -> {last:.1}");
    assert!(
        trained < untrained && !dropped,
        "deterministic cost {untrained:.1} -> {trained:.1}"
    );
    assert!(
        error < 0.5 * untrained_error,
        "terminal error {:.1} -> {:.1} mm",
        untrained_error * 1e3,
        error * 1e3
    );
}

#[test]
fn a_saved_checkpoint_reloads_to_the_same_actions() {
    let (env, cfg) = short();
    let mut tr = Trainer::new(env.clone(), PpoConfig { rollout: 16, ..cfg }, 1).expect("a trainer");
    tr.update().expect("an update");
    let dir = tempfile::tempdir().expect("a temp dir");
    let path = dir.path().join("p.safetensors");
    tr.policy.save(&path).expect("saved");
    let back = Policy::load(&path).expect("loaded");
    assert_eq!(back.norm, tr.policy.norm);
    assert_eq!(back.info, tr.policy.info);
    let mut e = env.clone();
    let mut obs = e.reset();
    let mut seen = Vec::new();
    for _ in 0..30 {
        let a = tr.policy.act(&obs).expect("an action");
        assert_eq!(a, back.act(&obs).expect("an action"));
        seen.push(a[0]);
        obs = e.step(a).obs;
    }
    // The actions follow the observations (not only the output bias), so
    // the comparison covers every layer and the normalisation.
    let spread =
        seen.iter().copied().fold(f64::NEG_INFINITY, f64::max) - seen.iter().copied().fold(f64::INFINITY, f64::min);
    assert!(spread > 1e-6, "the policy's actions did not change over 30 decisions");
}

#[test]
fn a_bad_checkpoint_is_an_error_naming_the_file() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let missing = dir.path().join("none.safetensors");
    let e = Policy::load(&missing).expect_err("missing").to_string();
    assert!(e.contains("none.safetensors") && e.contains("ppo-train"), "{e}");
    let junk = dir.path().join("junk.safetensors");
    std::fs::write(&junk, b"not a checkpoint").expect("written");
    let e = Policy::load(&junk).expect_err("junk").to_string();
    assert!(
        e.contains("junk.safetensors") && e.contains("not a safetensors file"),
        "{e}"
    );
}
