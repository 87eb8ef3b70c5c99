//! PILCO's learning loop: random rollouts first, then iterate: train the dynamics
//! GPs on every transition so far, optimise the policy on the model, apply it, add
//! the data.

use crate::cascade::{Task, dynamics_tensors_with, predict, value_and_gradient};
use crate::gp::{Gp, Training};
use crate::moments::Covariance;
use crate::optimize::minimize_until;
use crate::policy::Policy;
use nalgebra::DMatrix;
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::time::Instant;

/// A system the learner acts on, one step at a time.
pub trait Env {
    /// Why the system could not go on (a robot that went away, a halt); the
    /// learner's own failures arrive as a `String`.
    type Error: From<String>;
    /// Starts an episode and returns the first observed state.
    fn reset(&mut self) -> Result<Vec<f64>, Self::Error>;
    /// Applies one action for one step and returns the next observed state.
    fn step(&mut self, action: &[f64]) -> Result<Vec<f64>, Self::Error>;
}

/// Settings of a learning run.
#[derive(Debug, Clone)]
pub struct Settings {
    /// Episodes of uniformly random actions before learning starts.
    pub random_rollouts: usize,
    /// Steps per episode (the seed's "steps per iteration").
    pub episode_steps: usize,
    /// L-BFGS iterations per policy optimisation.
    pub policy_iterations: u64,
    /// How the GPs are trained.
    pub gp: Training,
    /// Seed of the random actions.
    pub seed: u64,
    /// The output covariance of the model's predictions.
    pub covariance: Covariance,
}

impl Default for Settings {
    fn default() -> Self {
        Settings {
            random_rollouts: 1,
            episode_steps: 40,
            policy_iterations: 60,
            gp: Training::default(),
            seed: 0,
            covariance: Covariance::Full,
        }
    }
}

/// The states and actions of one episode.
#[derive(Debug, Clone)]
pub struct Episode {
    /// Observed states (steps + 1).
    pub states: Vec<Vec<f64>>,
    /// Applied actions (steps).
    pub actions: Vec<Vec<f64>>,
}

/// One episode on the system, and what the model predicted for it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Trial {
    /// 0 for the random episodes, then the learning iteration (1, 2, ...).
    pub iteration: usize,
    /// Observed states (steps + 1).
    pub states: Vec<Vec<f64>>,
    /// Applied actions.
    pub actions: Vec<Vec<f64>>,
    /// Observed cost per step 1..=steps.
    pub observed: Vec<f64>,
    /// Predicted expected cost and its standard deviation per step (empty for random episodes).
    pub predicted: Vec<(f64, f64)>,
    /// Training points the model had.
    pub data: usize,
    /// Seconds spent training the GPs.
    pub gp_seconds: f64,
    /// Seconds spent optimising the policy.
    pub policy_seconds: f64,
    /// Evaluations of `J` and its gradient.
    pub evaluations: usize,
    /// The policy's parameters during the episode.
    #[serde(default)]
    pub policy: Vec<f64>,
}

impl Trial {
    /// The observed long-term cost.
    pub fn observed_total(&self) -> f64 {
        self.observed.iter().sum()
    }

    /// The predicted long-term cost.
    pub fn predicted_total(&self) -> f64 {
        self.predicted.iter().map(|p| p.0).sum()
    }
}

/// The state of a learning run.
#[derive(Debug, Clone)]
pub struct Learner {
    /// The task.
    pub task: Task,
    /// The current policy.
    pub policy: Policy,
    /// The settings.
    pub settings: Settings,
    /// Dynamics inputs seen so far.
    pub inputs: Vec<Vec<f64>>,
    /// Their targets `s_{t+1} - s_t`.
    pub targets: Vec<Vec<f64>>,
    /// The current model.
    pub model: Option<Gp>,
    /// Every episode so far.
    pub trials: Vec<Trial>,
    rng: ChaCha8Rng,
}

impl Learner {
    /// A learner for `task` starting from `policy`.
    pub fn new(task: Task, policy: Policy, settings: Settings) -> Result<Learner, String> {
        task.check()?;
        if policy.inputs != task.policy_inputs.len() {
            return Err(format!(
                "the policy reads {} inputs, the task gives it {}",
                policy.inputs,
                task.policy_inputs.len()
            ));
        }
        let rng = ChaCha8Rng::seed_from_u64(settings.seed);
        Ok(Learner {
            task,
            policy,
            settings,
            inputs: Vec::new(),
            targets: Vec::new(),
            model: None,
            trials: Vec::new(),
            rng,
        })
    }

    /// A uniformly random action within the policy's bounds (the random
    /// episodes' actions), from the learner's seeded generator.
    pub fn random_action(&mut self) -> Vec<f64> {
        self.policy
            .bound
            .iter()
            .map(|e| self.rng.random_range(-e..=*e))
            .collect()
    }

    /// The policy's action in state `s`.
    pub fn act(&self, s: &[f64]) -> Result<Vec<f64>, String> {
        self.policy.act(&self.task.policy_input(s)).map_err(|e| e.to_string())
    }

    /// The next learning iteration's number.
    pub fn next_iteration(&self) -> usize {
        self.trials.iter().map(|t| t.iteration).max().unwrap_or(0) + 1
    }

    /// Runs one episode, with the policy or with uniformly random actions.
    pub fn episode<E: Env + ?Sized>(&mut self, env: &mut E, random: bool) -> Result<Episode, E::Error> {
        let mut s = env.reset()?;
        let mut states = vec![s.clone()];
        let mut actions = Vec::new();
        for _ in 0..self.settings.episode_steps {
            let u: Vec<f64> = if random { self.random_action() } else { self.act(&s)? };
            s = env.step(&u)?;
            if s.len() != self.task.state_dim || s.iter().any(|v| !v.is_finite()) {
                return Err(format!("the system returned an invalid state {s:?}").into());
            }
            actions.push(u);
            states.push(s.clone());
        }
        Ok(Episode { states, actions })
    }

    /// Adds an episode's transitions to the data and records it.
    pub fn record(
        &mut self,
        iteration: usize,
        Episode { states, actions }: Episode,
        predicted: Vec<(f64, f64)>,
        times: (f64, f64, usize),
    ) -> &Trial {
        for (t, u) in actions.iter().enumerate() {
            self.inputs.push(self.task.gp_input(&states[t], u));
            self.targets
                .push(states[t + 1].iter().zip(&states[t]).map(|(a, b)| a - b).collect());
        }
        let observed = states[1..]
            .iter()
            .map(|s| self.task.cost.value(&self.task.augment(s)))
            .collect();
        self.trials.push(Trial {
            iteration,
            states,
            actions,
            observed,
            predicted,
            data: self.inputs.len(),
            gp_seconds: times.0,
            policy_seconds: times.1,
            evaluations: times.2,
            policy: self.policy.params.clone(),
        });
        self.trials.last().expect("just pushed")
    }

    /// Trains the dynamics model on all data, warm-started from the last model.
    pub fn train_model(&mut self) -> Result<(), String> {
        let n = self.inputs.len();
        let x = DMatrix::from_fn(n, self.inputs[0].len(), |i, j| self.inputs[i][j]);
        let y = DMatrix::from_fn(n, self.targets[0].len(), |i, j| self.targets[i][j]);
        let previous = self.model.as_ref().map(|m| m.hyp.clone());
        let mut training = self.settings.gp.clone();
        if previous.is_some() {
            training.restarts = 0;
        }
        self.model = Some(Gp::train(x, y, previous.as_deref(), &training)?);
        Ok(())
    }

    /// Optimises the policy on the model; returns the evaluations it took.
    pub fn improve_policy(&mut self) -> Result<usize, String> {
        self.improve_policy_until(&|| false)
    }

    /// [`Learner::improve_policy`], asking `stop` before every evaluation of
    /// `J`: once it says true, the policy is the best one found so far.
    pub fn improve_policy_until(&mut self, stop: &dyn Fn() -> bool) -> Result<usize, String> {
        let model = self.model.as_ref().ok_or("no model yet")?;
        let dynamics = dynamics_tensors_with(model, self.settings.covariance).map_err(|e| e.to_string())?;
        let task = &self.task;
        let policy = &self.policy;
        let f = |p: &[f64]| value_and_gradient(task, &dynamics, policy, p).map_err(|e| e.to_string());
        let best = minimize_until(f, self.policy.params.clone(), self.settings.policy_iterations, stop)?;
        self.policy.params = best.param;
        Ok(best.evaluations)
    }

    /// The model's prediction for the current policy: expected cost and its standard deviation per step.
    pub fn predicted_costs(&self) -> Result<Vec<(f64, f64)>, String> {
        let model = self.model.as_ref().ok_or("no model yet")?;
        let dynamics = dynamics_tensors_with(model, self.settings.covariance).map_err(|e| e.to_string())?;
        let theta = self.policy.theta().map_err(|e| e.to_string())?;
        let p = predict(&self.task, &dynamics, &self.policy, &theta).map_err(|e| e.to_string())?;
        Ok(p.costs)
    }

    /// The random episodes.
    pub fn explore<E: Env + ?Sized>(&mut self, env: &mut E) -> Result<(), E::Error> {
        for _ in 0..self.settings.random_rollouts {
            let e = self.episode(env, true)?;
            self.record(0, e, Vec::new(), (0.0, 0.0, 0));
        }
        Ok(())
    }

    /// One learning iteration: model, policy, episode.
    pub fn iterate<E: Env + ?Sized>(&mut self, env: &mut E) -> Result<&Trial, E::Error> {
        let t = self.iterate_until(env, &|| false)?;
        Ok(t.expect("never stopped"))
    }

    /// [`Learner::iterate`], asking `stop` between its phases and before every
    /// evaluation of `J`: `Ok(None)` when it said true (no episode was run;
    /// the policy is the best found so far).
    pub fn iterate_until<E: Env + ?Sized>(
        &mut self,
        env: &mut E,
        stop: &dyn Fn() -> bool,
    ) -> Result<Option<&Trial>, E::Error> {
        let iteration = self.next_iteration();
        let t0 = Instant::now();
        self.train_model()?;
        let t1 = Instant::now();
        let evaluations = if stop() { 0 } else { self.improve_policy_until(stop)? };
        if stop() {
            return Ok(None);
        }
        let t2 = Instant::now();
        let predicted = self.predicted_costs()?;
        let e = self.episode(env, false)?;
        let times = ((t1 - t0).as_secs_f64(), (t2 - t1).as_secs_f64(), evaluations);
        Ok(Some(self.record(iteration, e, predicted, times)))
    }
}
