//! Model Predictive Path Integral control, Algorithm 2 with eq. (3.9).
//!
//! The nominal control sequence holds one action per control period
//! (0.05 s, [`CONTROL_EVERY`] MDP steps), over a horizon of `horizon` MDP
//! steps. Each call samples `samples` perturbed sequences, rolls each out
//! on a copy of the model set to the observed state (the reduced model of
//! the hand by default, or the hand world itself, as the thesis rolls out
//! MuJoCo), scores them with eq. (3.1),
//! and moves the nominal sequence by the softmax-weighted mean of the
//! perturbations. Rollouts run in parallel (rayon); every rollout's noise
//! comes from its own stream of a generator seeded by `(seed, call)`, and
//! the weighted mean is summed in rollout order, so a run is the same for
//! a seed whatever the number of threads.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::params::{CONTROL_EVERY, HandParams, ObjectParams};
use crate::reduced::ReducedHand;
use crate::task::{DropWatch, Goal, Weights, cost};
use crate::world::{Contacts, HandState, HandWorld};

/// What a sample is rolled out on: the hand world or a model of it.
pub trait Rollout: Clone + Sync {
    /// Sets the normalised action (`[-1, 1]` per finger).
    fn set_action(&mut self, a: [f64; 2]);
    /// Advances one MDP step.
    fn step(&mut self);
    /// The state after the last step.
    fn state(&self) -> HandState;
    /// What touched the object during the last step.
    fn contacts(&self) -> &Contacts;
    /// The tendon pulls (N).
    fn pull(&self) -> [f64; 2];
    /// The hand.
    fn params(&self) -> &HandParams;
    /// The object.
    fn object(&self) -> &ObjectParams;
}

macro_rules! rollout_for {
    ($t:ty) => {
        impl Rollout for $t {
            fn set_action(&mut self, a: [f64; 2]) {
                <$t>::set_action(self, a)
            }
            fn step(&mut self) {
                <$t>::step(self)
            }
            fn state(&self) -> HandState {
                <$t>::state(self)
            }
            fn contacts(&self) -> &Contacts {
                <$t>::contacts(self)
            }
            fn pull(&self) -> [f64; 2] {
                <$t>::pull(self)
            }
            fn params(&self) -> &HandParams {
                <$t>::params(self)
            }
            fn object(&self) -> &ObjectParams {
                <$t>::object(self)
            }
        }
    };
}
rollout_for!(HandWorld);
rollout_for!(ReducedHand);

/// What the samples are rolled out on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Model {
    /// Every sample on its own clone of the rapier hand world (what the
    /// thesis does with MuJoCo): exact, about 35 us per 0.01 s step.
    Full,
    /// Every sample on the reduced model of the same hand
    /// ([`ReducedHand`]: joint coordinates, a contact solver for this one
    /// scene), about 1.3 us per step; its object position after a 20-step
    /// horizon is within 0.75 mm of the full world's nine times in ten
    /// (docs/rolling.md).
    #[default]
    Reduced,
}

/// MPPI settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MppiConfig {
    /// `K`: sampled control sequences per control period.
    pub samples: usize,
    /// `T`: horizon in MDP steps (0.01 s each), 20 as in the thesis.
    pub horizon: usize,
    /// `lambda`: softmax temperature, in units of the standard deviation
    /// of the sampled trajectory costs of the period (eq. 3.9's `lambda`
    /// is that times the spread). The spread changes by an order of
    /// magnitude across objects and along a roll (a heavy object moves
    /// less within a horizon, so its samples differ less): a fixed
    /// temperature was too greedy for light objects or too flat for heavy
    /// ones (docs/rolling.md, Chapter 4 in simulation).
    pub lambda: f64,
    /// `Sigma`: standard deviation of the perturbations, in normalised
    /// action units (1.0 is half the tendon range).
    pub noise: f64,
    /// Seed of the perturbations.
    pub seed: u64,
    /// What the samples are rolled out on.
    #[serde(default)]
    pub model: Model,
}

impl Default for MppiConfig {
    fn default() -> Self {
        Self {
            samples: 1000,
            horizon: 20,
            lambda: 0.03,
            noise: 0.1,
            seed: 0,
            model: Model::Reduced,
        }
    }
}

/// What one MPPI call produced.
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    /// The action to send now (normalised, `[right, left]`).
    pub action: [f64; 2],
    /// Lowest and mean trajectory cost among the samples.
    pub best_cost: f64,
    /// Mean trajectory cost.
    pub mean_cost: f64,
    /// Effective number of samples, `1 / sum(w^2)`.
    pub effective: f64,
}

/// The controller: its settings, the nominal sequence and a call count.
#[derive(Debug, Clone)]
pub struct Mppi {
    cfg: MppiConfig,
    nominal: Vec<[f64; 2]>,
    init: [f64; 2],
    calls: u64,
}

fn clamp_action(a: [f64; 2]) -> [f64; 2] {
    a.map(|x| x.clamp(-1.0, 1.0))
}

impl Mppi {
    /// A controller whose nominal sequence starts at, and is refilled
    /// with, `init` (Algorithm 2's `u_init`).
    pub fn new(cfg: MppiConfig, init: [f64; 2]) -> Self {
        let knots = cfg.horizon.div_ceil(CONTROL_EVERY as usize).max(1);
        Self {
            cfg,
            nominal: vec![clamp_action(init); knots],
            init: clamp_action(init),
            calls: 0,
        }
    }

    /// The settings.
    pub fn config(&self) -> &MppiConfig {
        &self.cfg
    }

    /// The nominal sequence, one action per control period.
    pub fn nominal(&self) -> &[[f64; 2]] {
        &self.nominal
    }

    /// One control period of Algorithm 2: `model` is set to `state`, the
    /// samples are rolled out from it, the nominal sequence is updated, its
    /// first action returned and the sequence shifted.
    pub fn plan(&mut self, model: &mut HandWorld, state: &HandState, goal: &Goal, weights: &Weights) -> Plan {
        model.set_state(state);
        let knots = self.nominal.len();
        let sigma = self.cfg.noise.max(1e-9);
        let normal = Normal::new(0.0, sigma).unwrap_or_else(|_| Normal::new(0.0, 1.0).expect("unit normal"));
        let seed = self.cfg.seed ^ self.calls.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        let template: &HandWorld = model;
        let nominal = &self.nominal;
        let horizon = self.cfg.horizon.max(1);
        let sample = |k: usize| -> Vec<[f64; 2]> {
            let mut rng = ChaCha8Rng::seed_from_u64(seed);
            rng.set_stream(k as u64);
            // Sample 0 is the nominal sequence itself.
            (0..knots)
                .map(|i| {
                    let d = if k == 0 {
                        [0.0; 2]
                    } else {
                        [normal.sample(&mut rng), normal.sample(&mut rng)]
                    };
                    let u = clamp_action([nominal[i][0] + d[0], nominal[i][1] + d[1]]);
                    [u[0] - nominal[i][0], u[1] - nominal[i][1]]
                })
                .collect()
        };
        let samples = self.cfg.samples.max(1);
        let rollouts: Vec<(f64, Vec<[f64; 2]>)> = match self.cfg.model {
            Model::Full => (0..samples)
                .into_par_iter()
                .map(|k| {
                    let deltas = sample(k);
                    (rollout(template, nominal, &deltas, horizon, goal, weights), deltas)
                })
                .collect(),
            Model::Reduced => {
                let mut reduced = ReducedHand::from_world(template);
                reduced.set_state(state);
                (0..samples)
                    .into_par_iter()
                    .map(|k| {
                        let deltas = sample(k);
                        (rollout(&reduced, nominal, &deltas, horizon, goal, weights), deltas)
                    })
                    .collect()
            }
        };
        let best = rollouts.iter().map(|r| r.0).fold(f64::INFINITY, f64::min);
        let mean = rollouts.iter().map(|r| r.0).sum::<f64>() / rollouts.len() as f64;
        // The temperature is relative to the spread of this period's costs.
        let spread = (rollouts.iter().map(|r| (r.0 - mean).powi(2)).sum::<f64>() / rollouts.len() as f64).sqrt();
        let lambda = self.cfg.lambda.max(1e-12) * spread.max(1e-12);
        let weights_k: Vec<f64> = rollouts.iter().map(|r| (-(r.0 - best) / lambda).exp()).collect();
        let total: f64 = weights_k.iter().sum();
        let mut effective = 0.0;
        for (w, (_, deltas)) in weights_k.iter().zip(&rollouts) {
            let w = w / total;
            effective += w * w;
            for (u, d) in self.nominal.iter_mut().zip(deltas) {
                u[0] += w * d[0];
                u[1] += w * d[1];
            }
        }
        for u in &mut self.nominal {
            *u = clamp_action(*u);
        }
        let action = self.nominal[0];
        self.nominal.rotate_left(1);
        if let Some(last) = self.nominal.last_mut() {
            *last = self.init;
        }
        self.calls += 1;
        Plan {
            action,
            best_cost: best,
            mean_cost: mean,
            effective: 1.0 / effective.max(1e-300),
        }
    }
}

/// The cost of one sampled sequence rolled out on a copy of `template`.
fn rollout<R: Rollout>(
    template: &R,
    nominal: &[[f64; 2]],
    deltas: &[[f64; 2]],
    horizon: usize,
    goal: &Goal,
    weights: &Weights,
) -> f64 {
    let mut w = template.clone();
    let mut watch = DropWatch::default();
    let mut total = 0.0;
    for t in 0..horizon {
        let i = (t / CONTROL_EVERY as usize).min(nominal.len() - 1);
        w.set_action([nominal[i][0] + deltas[i][0], nominal[i][1] + deltas[i][1]]);
        w.step();
        let st = w.state();
        let c = cost(weights, goal, &st, w.pull(), w.contacts());
        if watch.update(w.params(), w.object(), &st, w.contacts()) {
            // Dropped: every remaining step costs as much as the worst.
            total += (c + weights.no_contact + weights.distance * 0.1) * (horizon - t) as f64;
            break;
        }
        total += c;
    }
    total
}
