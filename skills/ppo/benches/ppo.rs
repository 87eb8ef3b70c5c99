//! PPO's costs on these cores: one decision of 8 environments (the rapier
//! world, 5 MDP steps each, in parallel), one update (rollout and
//! optimisation) of the default configuration, and the policy's forward
//! pass as the skill runs it.
//!
//! ```sh
//! cargo bench -p ppo --bench ppo
//! ```

use criterion::{Criterion, criterion_group, criterion_main};
use hand::task::Condition;
use ppo::env::RollEnv;
use ppo::policy::Policy;
use ppo::train::{PpoConfig, Trainer};
use rayon::prelude::*;

fn bench(c: &mut Criterion) {
    let base = Condition::named("hand-baseline").expect("a condition");
    let env = RollEnv::of(base);
    let mut g = c.benchmark_group("ppo");
    g.sample_size(10);
    let mut envs = vec![env.clone(); 8];
    for e in &mut envs {
        e.reset();
    }
    g.bench_function("decision_8_envs", |b| {
        b.iter(|| {
            envs.par_iter_mut().for_each(|e| {
                let t = e.step([0.0, 0.1]);
                if t.truncated {
                    e.reset();
                }
            })
        })
    });
    let policy = Policy::new(0, -1.0, [-0.4, -0.4]).expect("a policy");
    let obs = env.clone().reset();
    g.bench_function("act", |b| b.iter(|| policy.act(&obs).expect("an action")));
    let mut tr = Trainer::new(env, PpoConfig::default(), 0).expect("a trainer");
    g.bench_function("update_2048_decisions", |b| b.iter(|| tr.update().expect("an update")));
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
