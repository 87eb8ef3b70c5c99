//! PPO, Algorithm 1 of the thesis: collect trajectories with the current
//! stochastic policy on vectorised environments, estimate advantages with
//! GAE, then take minibatch Adam steps on the clipped surrogate of
//! eq. (3.4) and the value regression of step 5.

use std::time::Instant;

use candle_core::{D, Device, Tensor};
use candle_nn::{AdamW, Optimizer, ParamsAdamW};
use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use hand::params::action_of_pull;

use crate::env::{ACT, OBS, RollEnv};
use crate::policy::{Policy, PolicyError};

/// Hyperparameters. The thesis trains with Stable Baselines3's PPO and does
/// not list them; these are SB3's defaults except where said.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PpoConfig {
    /// Environments stepped together (in parallel over the cores).
    pub envs: usize,
    /// Decisions per environment per update (SB3: 2048 over one env; here
    /// 8 x 256 = 2048 as well).
    pub rollout: usize,
    /// Passes over each batch (SB3: 10).
    pub epochs: usize,
    /// Minibatch size (SB3: 64).
    pub minibatch: usize,
    /// Adam learning rate (SB3: 3e-4).
    pub lr: f64,
    /// Discount per decision (SB3: 0.99).
    pub gamma: f64,
    /// GAE factor lambda (SB3: 0.95).
    pub gae_lambda: f64,
    /// Clipping ratio epsilon of eq. (3.4) (SB3: 0.2).
    pub clip: f64,
    /// Weight of the value loss (SB3: 0.5).
    pub vf_coef: f64,
    /// Weight of the entropy bonus (SB3: 0).
    pub ent_coef: f64,
    /// Largest gradient norm, of the actor's and of the critic's
    /// parameters each (SB3: 0.5 over both).
    pub max_grad_norm: f64,
    /// Initial log standard deviation of the actions (SB3: 0; here -1.6,
    /// about 1 N of exploration noise on a tendon: with SB3's 5 N, or 1.8 N
    /// at -1, the untrained policy drops the object in most episodes and
    /// 1 M steps end at a cumulative cost of 500-600 instead of about 50).
    pub log_std_init: f64,
    /// Rewards are `-cost * reward_scale` (the cost per decision is of
    /// order 1, its discounted sum of order 100; this keeps the value
    /// targets of order 1).
    pub reward_scale: f64,
}

impl Default for PpoConfig {
    fn default() -> Self {
        Self {
            envs: 8,
            rollout: 256,
            epochs: 10,
            minibatch: 64,
            lr: 3e-4,
            gamma: 0.99,
            gae_lambda: 0.95,
            clip: 0.2,
            vf_coef: 0.5,
            ent_coef: 0.0,
            max_grad_norm: 0.5,
            log_std_init: -1.6,
            reward_scale: 0.01,
        }
    }
}

/// One point of a learning curve.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CurvePoint {
    /// MDP steps (0.01 s) of experience so far.
    pub timesteps: u64,
    /// Mean cumulative cost (eq. 3.1 summed over the episode's 1000 MDP
    /// steps) of the episodes that ended in this update.
    pub cost: f64,
    /// Share of those episodes in which the object was dropped.
    pub dropped: f64,
}

/// What one update did, for progress lines.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct UpdateStats {
    /// Update number, from 1.
    pub update: usize,
    /// MDP steps so far.
    pub timesteps: u64,
    /// Mean cumulative cost of the episodes that ended (NaN if none).
    pub cost: f64,
    /// Share of those dropped.
    pub dropped: f64,
    /// Mean clipped-surrogate loss of the last epoch.
    pub policy_loss: f64,
    /// Mean value loss of the last epoch.
    pub value_loss: f64,
    /// Approximate KL divergence from the rollout's policy.
    pub approx_kl: f64,
    /// Share of samples whose ratio was clipped.
    pub clip_fraction: f64,
    /// Mean action standard deviation.
    pub std: f64,
    /// MDP steps per second of wall time so far.
    pub steps_per_s: f64,
}

/// A PPO run on copies of one environment.
#[derive(Debug)]
pub struct Trainer {
    /// The hyperparameters.
    pub cfg: PpoConfig,
    /// The policy being trained.
    pub policy: Policy,
    opt: AdamW,
    /// The actor's and the critic's variables, each clipped by its own norm.
    groups: [Vec<candle_core::Var>; 2],
    envs: Vec<RollEnv>,
    obs: Vec<[f32; OBS]>,
    rng: ChaCha8Rng,
    timesteps: u64,
    updates: usize,
    curve: Vec<CurvePoint>,
    started: Instant,
}

/// One decision of every environment.
struct Sample {
    obs: Vec<[f32; OBS]>,
    act: Vec<[f32; ACT]>,
    logp: Vec<f32>,
    value: Vec<f32>,
    reward: Vec<f32>,
    /// The value of the observation an episode was cut off at, where one was.
    cut: Vec<Option<f32>>,
}

const LN_2PI: f32 = 1.837_877;

fn log_prob(a: &[f32; ACT], mean: &[f32; ACT], log_std: &[f32; ACT]) -> f32 {
    (0..ACT)
        .map(|i| {
            let z = (a[i] - mean[i]) / log_std[i].exp();
            -0.5 * z * z - log_std[i] - 0.5 * LN_2PI
        })
        .sum()
}

impl Trainer {
    /// A trainer on `cfg.envs` copies of `env`, seeded by `seed` (weights,
    /// exploration noise and minibatch order).
    pub fn new(env: RollEnv, cfg: PpoConfig, seed: u64) -> Result<Self, PolicyError> {
        Self::on(vec![env; cfg.envs.max(1)], cfg, seed)
    }

    /// A trainer on the given environments (`cfg.envs` is their number):
    /// several conditions at once, each environment one of them.
    pub fn on(mut envs: Vec<RollEnv>, mut cfg: PpoConfig, seed: u64) -> Result<Self, PolicyError> {
        if envs.is_empty() {
            envs.push(RollEnv::of(&hand::task::CONDITIONS[0]));
        }
        cfg.envs = envs.len();
        let env = &envs[0];
        let policy = Policy::new(seed, cfg.log_std_init, env.world().pull().map(action_of_pull))?;
        let opt = AdamW::new(
            policy.vars(),
            ParamsAdamW {
                lr: cfg.lr,
                beta1: 0.9,
                beta2: 0.999,
                eps: 1e-5,
                weight_decay: 0.0,
            },
        )?;
        let obs = envs.iter_mut().map(RollEnv::reset).collect();
        let (actor, critic) = policy.var_groups();
        Ok(Self {
            cfg,
            policy,
            opt,
            groups: [actor, critic],
            envs,
            obs,
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x9e37_79b9_7f4a_7c15),
            timesteps: 0,
            updates: 0,
            curve: Vec::new(),
            started: Instant::now(),
        })
    }

    /// MDP steps of experience so far.
    pub fn timesteps(&self) -> u64 {
        self.timesteps
    }

    /// The learning curve so far, a point per update in which episodes ended.
    pub fn curve(&self) -> &[CurvePoint] {
        &self.curve
    }

    /// Collects a rollout and updates the policy on it.
    pub fn update(&mut self) -> Result<UpdateStats, PolicyError> {
        let (samples, last_value, ended) = self.collect()?;
        let (adv, ret) = self.advantages(&samples, &last_value);
        let stats = self.optimise(&samples, &adv, &ret)?;
        self.updates += 1;
        let (cost, dropped) = if ended.is_empty() {
            (f64::NAN, f64::NAN)
        } else {
            let n = ended.len() as f64;
            (
                ended.iter().map(|e| e.0).sum::<f64>() / n,
                ended.iter().filter(|e| e.1).count() as f64 / n,
            )
        };
        if !ended.is_empty() {
            self.curve.push(CurvePoint {
                timesteps: self.timesteps,
                cost,
                dropped,
            });
            self.policy.info.last_cost = Some(cost);
        }
        self.policy.info.timesteps = self.timesteps;
        let std = self.policy.std()?;
        Ok(UpdateStats {
            update: self.updates,
            timesteps: self.timesteps,
            cost,
            dropped,
            policy_loss: stats.0,
            value_loss: stats.1,
            approx_kl: stats.2,
            clip_fraction: stats.3,
            std: f64::from(std[0] + std[1]) * 0.5,
            steps_per_s: self.timesteps as f64 / self.started.elapsed().as_secs_f64().max(1e-9),
        })
    }

    /// Runs the current stochastic policy for `cfg.rollout` decisions on
    /// every environment. Returns the samples, the values to bootstrap the
    /// last decision from, and the (cost, dropped) of every episode that
    /// ended.
    #[allow(clippy::type_complexity)]
    fn collect(&mut self) -> Result<(Vec<Sample>, Vec<f32>, Vec<(f64, bool)>), PolicyError> {
        let n = self.envs.len();
        let mut samples = Vec::with_capacity(self.cfg.rollout);
        let mut ended = Vec::new();
        let mut raw = Vec::with_capacity(self.cfg.rollout * n);
        let log_std = {
            let v: Vec<f32> = self.policy.log_std_t().to_vec1()?;
            [v[0], v[1]]
        };
        for _ in 0..self.cfg.rollout {
            let x: Vec<[f32; OBS]> = self.obs.iter().map(|o| self.policy.norm.apply(o)).collect();
            raw.extend_from_slice(&self.obs);
            let out = self.policy.outputs(&x)?;
            let mut act = Vec::with_capacity(n);
            let mut logp = Vec::with_capacity(n);
            for m in &out.mean {
                let mut a = [0.0f32; ACT];
                for i in 0..ACT {
                    let e: f32 = StandardNormal.sample(&mut self.rng);
                    a[i] = m[i] + log_std[i].exp() * e;
                }
                logp.push(log_prob(&a, m, &log_std));
                act.push(a);
            }
            let steps: Vec<_> = self
                .envs
                .par_iter_mut()
                .zip(act.par_iter())
                .map(|(env, a)| {
                    let t = env.step([f64::from(a[0]), f64::from(a[1])]);
                    let end = t.truncated.then(|| (env.episode_cost(), env.dropped()));
                    (t, end)
                })
                .collect();
            let mut reward = Vec::with_capacity(n);
            let mut cut_obs = Vec::new();
            for (i, (t, end)) in steps.iter().enumerate() {
                reward.push((-t.cost * self.cfg.reward_scale) as f32);
                self.obs[i] = t.obs;
                if let Some(e) = end {
                    ended.push(*e);
                    cut_obs.push((i, self.policy.norm.apply(&t.obs)));
                }
            }
            let mut cut = vec![None; n];
            if !cut_obs.is_empty() {
                let xs: Vec<[f32; OBS]> = cut_obs.iter().map(|c| c.1).collect();
                let v = self.policy.outputs(&xs)?.value;
                for ((i, _), v) in cut_obs.iter().zip(v) {
                    cut[*i] = Some(v);
                    self.obs[*i] = self.envs[*i].reset();
                }
            }
            self.timesteps += (n as u64) * u64::from(hand::params::CONTROL_EVERY);
            samples.push(Sample {
                obs: x,
                act,
                logp,
                value: out.value,
                reward,
                cut,
            });
        }
        let x: Vec<[f32; OBS]> = self.obs.iter().map(|o| self.policy.norm.apply(o)).collect();
        let last_value = self.policy.outputs(&x)?.value;
        self.policy.norm.update(&raw);
        Ok((samples, last_value, ended))
    }

    /// GAE (Algorithm 1, step 3) and the rewards-to-go (step 2): per
    /// sample, the advantage and the value target. An episode cut off by
    /// its time limit bootstraps from the value of where it was cut.
    fn advantages(&self, samples: &[Sample], last_value: &[f32]) -> (Vec<Vec<f32>>, Vec<Vec<f32>>) {
        let (g, l) = (self.cfg.gamma as f32, self.cfg.gae_lambda as f32);
        let n = last_value.len();
        let mut adv = vec![vec![0.0f32; n]; samples.len()];
        let mut ret = vec![vec![0.0f32; n]; samples.len()];
        for e in 0..n {
            let mut next_adv = 0.0f32;
            let mut next_value = last_value[e];
            for t in (0..samples.len()).rev() {
                let s = &samples[t];
                if let Some(v) = s.cut[e] {
                    next_value = v;
                    next_adv = 0.0;
                }
                let delta = s.reward[e] + g * next_value - s.value[e];
                next_adv = delta + g * l * next_adv;
                adv[t][e] = next_adv;
                ret[t][e] = next_adv + s.value[e];
                next_value = s.value[e];
            }
        }
        (adv, ret)
    }

    /// Minibatch Adam on the clipped surrogate (eq. 3.4) plus the value
    /// loss. Returns the last epoch's mean policy loss, value loss,
    /// approximate KL and clip fraction.
    fn optimise(
        &mut self,
        samples: &[Sample],
        adv: &[Vec<f32>],
        ret: &[Vec<f32>],
    ) -> Result<(f64, f64, f64, f64), PolicyError> {
        let n = self.envs.len();
        let total = samples.len() * n;
        let mut order: Vec<usize> = (0..total).collect();
        let get = |k: usize| (&samples[k / n], k % n);
        let dev = Device::Cpu;
        let mut last = (0.0, 0.0, 0.0, 0.0);
        let mb = self.cfg.minibatch.clamp(2, total);
        for _ in 0..self.cfg.epochs {
            order.shuffle(&mut self.rng);
            let (mut pl, mut vl, mut kl, mut cf, mut batches) = (0.0, 0.0, 0.0, 0.0, 0.0);
            for chunk in order.chunks(mb) {
                if chunk.len() < 2 {
                    continue;
                }
                let b = chunk.len();
                let mut obs = Vec::with_capacity(b * OBS);
                let mut act = Vec::with_capacity(b * ACT);
                let (mut old, mut a_, mut r_) = (Vec::with_capacity(b), Vec::with_capacity(b), Vec::with_capacity(b));
                for &k in chunk {
                    let (s, e) = get(k);
                    obs.extend_from_slice(&s.obs[e]);
                    act.extend_from_slice(&s.act[e]);
                    old.push(s.logp[e]);
                    a_.push(adv[k / n][e]);
                    r_.push(ret[k / n][e]);
                }
                // Advantages normalised per minibatch (as SB3 does).
                let m = a_.iter().sum::<f32>() / b as f32;
                let sd = (a_.iter().map(|a| (a - m) * (a - m)).sum::<f32>() / (b as f32 - 1.0)).sqrt();
                for a in &mut a_ {
                    *a = (*a - m) / (sd + 1e-8);
                }
                let obs = Tensor::from_vec(obs, (b, OBS), &dev)?;
                let act = Tensor::from_vec(act, (b, ACT), &dev)?;
                let old = Tensor::from_vec(old, b, &dev)?;
                let advt = Tensor::from_vec(a_, b, &dev)?;
                let rett = Tensor::from_vec(r_, b, &dev)?;

                let mean = self.policy.mean_t(&obs)?;
                let log_std = self.policy.log_std_t();
                let z = act.sub(&mean)?.broadcast_div(&log_std.exp()?)?;
                let logp = ((z.sqr()? * -0.5)?.broadcast_sub(log_std)? - f64::from(0.5 * LN_2PI))?.sum(D::Minus1)?;
                let log_ratio = logp.sub(&old)?;
                let ratio = log_ratio.exp()?;
                let surr1 = ratio.mul(&advt)?;
                let surr2 = ratio.clamp(1.0 - self.cfg.clip, 1.0 + self.cfg.clip)?.mul(&advt)?;
                let policy_loss = surr1.minimum(&surr2)?.mean_all()?.neg()?;
                let value = self.policy.value_t(&obs)?;
                let value_loss = value.sub(&rett)?.sqr()?.mean_all()?;
                let entropy = (log_std.sum_all()? + f64::from(ACT as f32) * (0.5 + 0.5 * f64::from(LN_2PI)))?;
                let loss = ((&policy_loss + (&value_loss * self.cfg.vf_coef)?)? - (entropy * self.cfg.ent_coef)?)?;
                let mut grads = loss.backward()?;
                // Clip the gradient norm of the actor and of the critic
                // separately, so the critic's loss (the larger one while
                // the values are far off) cannot take the actor's share of
                // one global norm.
                for group in &self.groups {
                    let mut sq = 0.0f64;
                    for v in group {
                        if let Some(g) = grads.get(v) {
                            sq += f64::from(g.sqr()?.sum_all()?.to_scalar::<f32>()?);
                        }
                    }
                    let norm = sq.sqrt();
                    if norm > self.cfg.max_grad_norm {
                        let f = self.cfg.max_grad_norm / (norm + 1e-6);
                        for v in group {
                            if let Some(g) = grads.remove(v) {
                                grads.insert(v, (g * f)?);
                            }
                        }
                    }
                }
                self.opt.step(&grads)?;

                let lr: Vec<f32> = log_ratio.to_vec1()?;
                let r: Vec<f32> = ratio.to_vec1()?;
                kl += lr.iter().zip(&r).map(|(l, r)| f64::from((r - 1.0) - l)).sum::<f64>() / b as f64;
                cf += r.iter().filter(|r| (**r - 1.0).abs() > self.cfg.clip as f32).count() as f64 / b as f64;
                pl += f64::from(policy_loss.to_scalar::<f32>()?);
                vl += f64::from(value_loss.to_scalar::<f32>()?);
                batches += 1.0;
            }
            let d = f64::max(batches, 1.0);
            last = (pl / d, vl / d, kl / d, cf / d);
        }
        Ok(last)
    }
}

/// Runs `policy` deterministically (its mean action) for one episode of
/// `env` from its start; returns the episode's cumulative cost, whether it
/// dropped the object, and the final distance to the goal (m).
pub fn evaluate(policy: &Policy, env: &mut RollEnv) -> Result<(f64, bool, f64), PolicyError> {
    let mut obs = env.reset();
    loop {
        let a = policy.act(&obs)?;
        let t = env.step(a);
        obs = t.obs;
        if t.truncated {
            return Ok((env.episode_cost(), env.dropped(), env.error()));
        }
    }
}
