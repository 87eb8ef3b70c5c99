//! Model Predictive Path Integral control, Algorithm 2 with eq. (3.9).
//!
//! The nominal control sequence holds one action per control period
//! (0.05 s, [`CONTROL_EVERY`] MDP steps), over a horizon of `horizon` MDP
//! steps. Each call samples `samples` perturbed sequences, rolls each out
//! on a copy of the model set to the observed state (the hand world
//! itself, as the thesis rolls out MuJoCo), scores them with eq. (3.1),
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

use crate::params::CONTROL_EVERY;
use crate::task::{DropWatch, Goal, Weights, cost};
use crate::world::{HandState, HandWorld};

/// What the samples are rolled out on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Model {
    /// Every sample on its own clone of the rapier hand world (what the
    /// thesis does with MuJoCo): exact, about 50 us per 0.01 s step.
    #[default]
    Full,
    /// The rapier world linearised along the nominal sequence each control
    /// period: one nominal rollout and one per action input (2 per control
    /// period of the horizon) on the full world give the response of the
    /// object pose and the joints to each input; every sample is then that
    /// linear response, its fingertip contacts found from the predicted
    /// joints by forward kinematics. `2 n + 1` full rollouts instead of `K`:
    /// a thousand samples fit in a control period, but in closed loop it
    /// reaches the goal less often than [`Model::Full`] (README).
    Linearized,
}

/// MPPI settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MppiConfig {
    /// `K`: sampled control sequences per control period.
    pub samples: usize,
    /// `T`: horizon in MDP steps (0.01 s each), 20 as in the thesis. With
    /// the linearised model 40 does better (20 drifts back from the goal;
    /// 60 is past what the linearisation predicts well).
    pub horizon: usize,
    /// `lambda`: softmax temperature, in units of trajectory cost.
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
            samples: 48,
            horizon: 20,
            lambda: 0.05,
            noise: 0.25,
            seed: 0,
            model: Model::Full,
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
            Model::Linearized => {
                let lin = Linearization::new(template, nominal, horizon);
                (0..samples)
                    .into_par_iter()
                    .map(|k| {
                        let deltas = sample(k);
                        (lin.cost(&deltas, goal, weights), deltas)
                    })
                    .collect()
            }
        };
        let best = rollouts.iter().map(|r| r.0).fold(f64::INFINITY, f64::min);
        let mean = rollouts.iter().map(|r| r.0).sum::<f64>() / rollouts.len() as f64;
        let lambda = self.cfg.lambda.max(1e-12);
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
fn rollout(
    template: &HandWorld,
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

/// Values of the state the cost needs: object x, y, rotation, then the
/// six joint angles (right, left; proximal to tip).
const REDUCED: usize = 9;

fn reduced(st: &HandState) -> [f64; REDUCED] {
    let mut r = [0.0; REDUCED];
    r[..3].copy_from_slice(&st.object);
    r[3..6].copy_from_slice(&st.q[0]);
    r[6..].copy_from_slice(&st.q[1]);
    r
}

/// Finite-difference step for the input sensitivities (normalised action).
const FD_STEP: f64 = 0.1;

/// The hand world linearised along a nominal control sequence: the
/// reduced state of every step of the nominal rollout and its sensitivity
/// to each action input.
#[derive(Debug, Clone)]
pub struct Linearization {
    params: crate::params::HandParams,
    radius: f64,
    reach: f64,
    nominal_u: Vec<[f64; 2]>,
    /// Per step: the nominal reduced state.
    x: Vec<[f64; REDUCED]>,
    /// Per step, per input (knot-major, then right/left): d x / d u.
    s: Vec<Vec<[f64; REDUCED]>>,
}

impl Linearization {
    /// Rolls out `nominal` and one sequence per perturbed input on clones
    /// of `template` (in parallel) and keeps the differences.
    pub fn new(template: &HandWorld, nominal: &[[f64; 2]], horizon: usize) -> Self {
        let inputs = nominal.len() * 2;
        let runs: Vec<(f64, Vec<[f64; REDUCED]>)> = (0..=inputs)
            .into_par_iter()
            .map(|j| {
                let mut u = nominal.to_vec();
                let mut h = 0.0;
                if j > 0 {
                    let (i, d) = ((j - 1) / 2, (j - 1) % 2);
                    h = if u[i][d] + FD_STEP <= 1.0 { FD_STEP } else { -FD_STEP };
                    u[i][d] += h;
                }
                let mut w = template.clone();
                let xs = (0..horizon)
                    .map(|t| {
                        w.set_action(u[(t / CONTROL_EVERY as usize).min(u.len() - 1)]);
                        w.step();
                        reduced(&w.state())
                    })
                    .collect();
                (h, xs)
            })
            .collect();
        let x = runs[0].1.clone();
        let s = (0..horizon)
            .map(|t| {
                runs[1..]
                    .iter()
                    .map(|(h, xs)| {
                        let mut d = [0.0; REDUCED];
                        for (k, v) in d.iter_mut().enumerate() {
                            *v = (xs[t][k] - x[t][k]) / h;
                        }
                        d
                    })
                    .collect()
            })
            .collect();
        Self {
            params: template.params().clone(),
            radius: template.object().radius,
            reach: template.params().reach(),
            nominal_u: nominal.to_vec(),
            x,
            s,
        }
    }

    /// The predicted reduced state at step `t` for input offsets `deltas`.
    fn predict(&self, t: usize, deltas: &[[f64; 2]]) -> [f64; REDUCED] {
        let mut x = self.x[t];
        for (j, sens) in self.s[t].iter().enumerate() {
            let d = deltas[j / 2][j % 2];
            if d != 0.0 {
                for k in 0..REDUCED {
                    x[k] += sens[k] * d;
                }
            }
        }
        x
    }

    /// The predicted object pose (x, y, rotation) at the end of the
    /// horizon for input offsets `deltas`.
    pub fn final_object(&self, deltas: &[[f64; 2]]) -> [f64; 3] {
        let x = self.predict(self.x.len() - 1, deltas);
        [x[0], x[1], x[2]]
    }

    /// The trajectory cost of eq. (3.1) for input offsets `deltas`.
    pub fn cost(&self, deltas: &[[f64; 2]], goal: &Goal, weights: &Weights) -> f64 {
        let mut total = 0.0;
        for t in 0..self.x.len() {
            let x = self.predict(t, deltas);
            let i = (t / CONTROL_EVERY as usize).min(self.nominal_u.len() - 1);
            let u = [self.nominal_u[i][0] + deltas[i][0], self.nominal_u[i][1] + deltas[i][1]];
            let st = HandState {
                object: [x[0], x[1], x[2]],
                q: [[x[3], x[4], x[5]], [x[6], x[7], x[8]]],
                ..HandState::default()
            };
            let mut contacts = crate::world::Contacts::default();
            for side in crate::params::Side::BOTH {
                let gap = crate::world::tip_gap(&self.params, side, &st.q[side.index()], [x[0], x[1]], self.radius);
                contacts.links[side.index()][2] = gap < CONTACT_GAP;
            }
            let c = cost(weights, goal, &st, u.map(crate::params::pull_of_action), &contacts);
            if x[0].hypot(x[1]) > self.reach + self.radius {
                total += (c + weights.no_contact + weights.distance * 0.1) * (self.x.len() - t) as f64;
                break;
            }
            total += c;
        }
        total
    }
}

/// A predicted fingertip closer to the object than this touches it (m).
const CONTACT_GAP: f64 = 0.001;
