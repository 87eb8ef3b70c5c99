//! The seed 002 task on PILCO's learning loop (Section III-B): the objective of
//! eqs. (12) and (15), the learner's set-up, and the file a run leaves. A rope
//! arm is a [`pilco::Env`] with [`Fault`] as its error: the arm over zenoh in
//! the `ManipulateRope` skill, the rope world in process in
//! `examples/experiment.rs`; both run [`pilco::Learner::explore`] and
//! [`pilco::Learner::iterate_until`].

use std::f64::consts::FRAC_PI_2;

use pilco::cost::{Cost, Saturating};
use pilco::{Covariance, Hyper, Learner, Policy, Settings, Task, Training, Trial};

use serde::{Deserialize, Serialize};

/// Control points the skill's state is built for (the seed's 10).
pub const CONTROL_POINTS: usize = 10;
/// Dimension of the state of eq. (13) with [`CONTROL_POINTS`]: `l_0`, `θ_0`,
/// nine `p_i - p_0` and `d`.
pub const STATE_DIM: usize = 2 * (CONTROL_POINTS - 1) + 3;

/// Why an episode on the arm stopped.
#[derive(Debug, Clone, PartialEq)]
pub enum Fault {
    /// The skill was asked to halt.
    Halted,
    /// The arm went away.
    Lost(String),
    /// Anything else: the arm refused, the learner failed.
    Failed(String),
}

impl From<String> for Fault {
    fn from(e: String) -> Self {
        Fault::Failed(e)
    }
}

/// The target configuration and the cost of eq. (15):
/// `c = c_DLO + α c_robot`, both saturating costs of eq. (12).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Objective {
    /// The diagonal of `W` in eq. (12), one weight per state dimension.
    pub weights: Vec<f64>,
    /// `s_target` of eq. (12).
    pub target: Vec<f64>,
    /// `σ_c` of eq. (12).
    pub sigma_c: f64,
    /// `α` of eq. (15).
    pub alpha: f64,
    /// Width of the robot cost on `(θ_0, d)` (a saturating cost about home).
    pub robot_sigma: f64,
}

impl Objective {
    /// The seed's task: bring the rope's two ends together,
    /// `W = diag(0, ..., 1, 1, 0)`, `σ_c = 0.5`, `α = 0.2`.
    pub fn ends_together() -> Objective {
        let mut weights = vec![0.0; STATE_DIM];
        weights[STATE_DIM - 3] = 1.0;
        weights[STATE_DIM - 2] = 1.0;
        Objective {
            weights,
            target: vec![0.0; STATE_DIM],
            sigma_c: 0.5,
            alpha: 0.2,
            robot_sigma: 0.5,
        }
    }

    /// Checks sizes and values; the message names the parameter.
    pub fn check(&self) -> Result<(), String> {
        if self.weights.len() != STATE_DIM || self.target.len() != STATE_DIM {
            return Err(format!(
                "`weights` and `target` need {STATE_DIM} values each (the state of eq. 13 with {CONTROL_POINTS} control points), got {} and {}",
                self.weights.len(),
                self.target.len()
            ));
        }
        if self.weights.iter().any(|w| !(w.is_finite() && *w >= 0.0)) {
            return Err("`weights` must be zero or positive".into());
        }
        if self.weights.iter().all(|w| *w == 0.0) {
            return Err("`weights` are all zero: weight at least one state dimension".into());
        }
        if self.target.iter().any(|t| !t.is_finite()) {
            return Err("`target` must hold finite numbers".into());
        }
        for (name, v) in [("sigma_c", self.sigma_c), ("robot_sigma", self.robot_sigma)] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("`{name}` must be positive, got {v}"));
            }
        }
        if !(self.alpha.is_finite() && self.alpha >= 0.0) {
            return Err(format!("`alpha` must be zero or positive, got {}", self.alpha));
        }
        Ok(())
    }

    fn dlo_term(&self) -> Saturating {
        let dims: Vec<usize> = (0..STATE_DIM).filter(|&i| self.weights[i] != 0.0).collect();
        let k = dims.len();
        let mut w = vec![0.0; k * k];
        for (j, &i) in dims.iter().enumerate() {
            w[j * k + j] = self.weights[i];
        }
        Saturating {
            target: dims.iter().map(|&i| self.target[i]).collect(),
            dims,
            w,
            width: self.sigma_c,
            weight: 1.0,
        }
    }

    /// The cost of eq. (15) as PILCO's.
    pub fn cost(&self) -> Cost {
        let mut terms = vec![self.dlo_term()];
        if self.alpha > 0.0 {
            terms.push(Saturating {
                dims: vec![1, STATE_DIM - 1],
                target: vec![0.0, 0.0],
                w: vec![1.0, 0.0, 0.0, 1.0],
                width: self.robot_sigma,
                weight: self.alpha,
            });
        }
        Cost { terms }
    }

    /// `c_DLO` of a state: how far the rope is from the target (0 at it, 1 far).
    pub fn dlo_cost(&self, s: &[f64]) -> f64 {
        self.dlo_term().value(s)
    }

    /// `c_DLO` of the state at which the rope is `distance` from the target
    /// along a dimension of weight 1: the threshold for "reached".
    pub fn cost_at(&self, distance: f64) -> f64 {
        1.0 - (-distance * distance / (2.0 * self.sigma_c * self.sigma_c)).exp()
    }
}

/// The predicted long-term cost's standard deviation, bounded from above by
/// the sum of the steps' (their costs are positively correlated, so the sum of
/// variances would understate it).
pub fn predicted_spread(trial: &Trial) -> f64 {
    trial.predicted.iter().map(|p| p.1).sum()
}

/// Distance between the rope's two ends in a state of eq. (13) (m).
pub fn ends_distance(s: &[f64]) -> f64 {
    s[STATE_DIM - 3].hypot(s[STATE_DIM - 2])
}

/// How a learning run is set up, besides the objective.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Setup {
    /// Random actions of the initial phase (in episodes of `steps`).
    pub random_steps: usize,
    /// Steps per episode and per learning iteration.
    pub steps: usize,
    /// RBF policy centres.
    pub centres: usize,
    /// L-BFGS iterations per policy search.
    pub policy_iterations: u64,
    /// Action bounds `[r, θ, φ]`: the policy's outputs stay within ±these.
    pub bounds: [f64; 3],
    /// Seed of the random actions, the policy's start and the GP restarts.
    pub seed: u64,
}

impl Default for Setup {
    fn default() -> Self {
        Setup {
            random_steps: 160,
            steps: 8,
            centres: 30,
            policy_iterations: 60,
            bounds: [0.09, FRAC_PI_2, FRAC_PI_2],
            seed: 1,
        }
    }
}

/// A learner for `objective` from the observed start state `start`, with the
/// camera's noise `noise` (m) as the start's spread.
pub fn learner(objective: &Objective, setup: &Setup, start: &[f64], noise: f64) -> Result<Learner, String> {
    objective.check()?;
    if start.len() != STATE_DIM {
        return Err(format!(
            "the arm gives a state of {} values, the objective is for {STATE_DIM}",
            start.len()
        ));
    }
    let d = STATE_DIM;
    let mut start_cov = vec![0.0; d * d];
    for i in 0..d {
        start_cov[i * d + i] = noise.powi(2).max(1e-6);
    }
    let task = Task {
        state_dim: d,
        angles: vec![],
        policy_inputs: (0..d).collect(),
        dynamics_inputs: (0..d).collect(),
        horizon: setup.steps,
        start_mean: start.to_vec(),
        start_cov,
        cost: objective.cost(),
    };
    let policy = Policy::rbf(
        setup.centres,
        setup.bounds.to_vec(),
        start,
        &[0.05; STATE_DIM],
        &[1.0; STATE_DIM],
        setup.seed,
    );
    let settings = Settings {
        random_rollouts: setup.random_steps.div_ceil(setup.steps.max(1)),
        episode_steps: setup.steps,
        policy_iterations: setup.policy_iterations,
        gp: Training {
            seed: setup.seed,
            // Hyper-parameters from at most 200 points, warm-started from the last
            // iteration's: about 10 s per model on two cores, however much data.
            max_train: 200,
            iterations: 50,
            ..Training::default()
        },
        seed: setup.seed,
        // The diagonal residual keeps an iteration well under a minute on two
        // cores (the full one takes about four times as long, docs/pilco.md).
        covariance: Covariance::Diagonal,
    };
    Learner::new(task, policy, settings)
}

/// What a learning run leaves on disk: enough to execute the policy and to
/// go on learning (the training set and the model's hyper-parameters).
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Saved {
    /// Format version of this file: 1.
    pub version: u32,
    /// The objective the policy was learned for.
    pub objective: Objective,
    /// The run's set-up.
    pub setup: Setup,
    /// The task PILCO optimised (horizon, start distribution, cost).
    pub task: Task,
    /// The learned policy.
    pub policy: Policy,
    /// The dynamics GPs' hyper-parameters, one per state dimension.
    pub hyper: Vec<Hyper>,
    /// The training set: GP inputs (state and action) ...
    pub inputs: Vec<Vec<f64>>,
    /// ... and targets (state differences).
    pub targets: Vec<Vec<f64>>,
    /// Every episode, random and learned.
    pub trials: Vec<Trial>,
}

/// The saved file's format version.
pub const SAVED_VERSION: u32 = 1;

impl Saved {
    /// The learner's state.
    pub fn of(objective: &Objective, setup: &Setup, learner: &Learner) -> Saved {
        Saved {
            version: SAVED_VERSION,
            objective: objective.clone(),
            setup: setup.clone(),
            task: learner.task.clone(),
            policy: learner.policy.clone(),
            hyper: learner.model.as_ref().map(|m| m.hyp.clone()).unwrap_or_default(),
            inputs: learner.inputs.clone(),
            targets: learner.targets.clone(),
            trials: learner.trials.clone(),
        }
    }

    /// Writes it as JSON, through a temporary file so a crash never leaves half a file.
    pub fn write(&self, path: &std::path::Path) -> Result<(), String> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| format!("{}: {e}", dir.display()))?;
        }
        let text = serde_json::to_string(self).map_err(|e| e.to_string())?;
        let tmp = path.with_extension("json.tmp");
        std::fs::write(&tmp, text).map_err(|e| format!("{}: {e}", tmp.display()))?;
        std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Reads a saved run; the message says what is wrong with the file.
    pub fn read(path: &std::path::Path) -> Result<Saved, String> {
        let text = std::fs::read_to_string(path).map_err(|e| {
            format!(
                "{}: {e} (run ManipulateRope with `mode: learn` first; it saves there)",
                path.display()
            )
        })?;
        let saved: Saved =
            serde_json::from_str(&text).map_err(|e| format!("{}: not a saved rope policy: {e}", path.display()))?;
        if saved.version != SAVED_VERSION {
            return Err(format!(
                "{}: saved by format version {}, this plugin reads {SAVED_VERSION}",
                path.display(),
                saved.version
            ));
        }
        if saved.policy.inputs != STATE_DIM || saved.objective.check().is_err() {
            return Err(format!(
                "{}: the saved policy is not for the {STATE_DIM}-value state of eq. 13",
                path.display()
            ));
        }
        Ok(saved)
    }
}
