//! `ManipulateRope` (seed 002): PILCO learns to shape a rope lying on a table
//! by moving its end through a rope arm (`docs/robot-interface.md`,
//! `kind: "rope_arm"`), and executes what it learned.
//!
//! | skill | parameters | outcomes | results |
//! |---|---|---|---|
//! | `ManipulateRope` | `robot`, `mode`, the target (`weights`, `target`, `sigma_c`), `alpha`, `robot_sigma`, `random_steps`, `steps`, `iterations`, `policy_iterations`, `centres`, the action bounds (`max_translation`, `max_direction`, `max_rotation`), `settle`, `tolerance`, `stop_when_reached`, `reset`, `start_curvature`, `file` | `reached`, `not_converged`, `link_lost` | `final_cost`, `total_cost`, `ends_distance`, `iterations`, `file` |
//!
//! `mode: learn` runs the seed's learning procedure ([`learn`]): `random_steps`
//! random actions in episodes of `steps`, then up to `iterations` iterations of
//! GP model learning, policy search and an episode with the new policy, saving
//! everything to `file` after each. `mode: execute` loads `file` and runs the
//! policy for one episode. Every episode starts with a reset of the rope (a
//! simulated arm answers `reset`; with `reset: false` the rope is used as it
//! lies). The outcome is `reached` when the last episode ends with the rope
//! within `tolerance` of the target (`c_DLO` of eq. 12 at most the cost of that
//! distance), `not_converged` otherwise, `link_lost` when the arm goes away.

pub mod learn;

use std::f64::consts::{FRAC_PI_2, PI};
use std::path::{Path, PathBuf};
use std::time::Duration;

use learn::{CONTROL_POINTS, Fault, Objective, STATE_DIM, Saved, Setup, ends_distance};
use mission_sdk::robot::{LINK_LOST, LinkError};
use mission_sdk::rope::RopeLink;
use mission_sdk::{Context, FeedbackSchema, Level, Outcome, Skill, SkillError, export_plugin};
use pilco::Env;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Learns a rope configuration with PILCO, or executes a learned policy.
#[derive(Debug)]
pub struct ManipulateRope;

/// What the skill does.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Mode {
    /// Random actions, then iterations of model learning, policy search and
    /// execution; saves to `file`.
    #[default]
    Learn,
    /// Loads `file` and runs its policy for one episode.
    Execute,
}

fn default_robot() -> String {
    "arm".into()
}
fn default_weights() -> Vec<f64> {
    Objective::ends_together().weights
}
fn default_target() -> Vec<f64> {
    vec![0.0; STATE_DIM]
}
fn default_sigma() -> f64 {
    0.5
}
fn default_alpha() -> f64 {
    0.2
}
fn default_random_steps() -> usize {
    160
}
fn default_steps() -> usize {
    8
}
fn default_iterations() -> usize {
    25
}
fn default_policy_iterations() -> u64 {
    60
}
fn default_centres() -> usize {
    30
}
fn default_max_translation() -> f64 {
    0.09
}
fn default_half_pi() -> f64 {
    FRAC_PI_2
}
fn default_settle() -> f64 {
    0.5
}
fn default_tolerance() -> f64 {
    0.05
}
fn default_true() -> bool {
    true
}
fn default_file() -> String {
    "runs/rope-policy.json".into()
}

/// Parameters of [`ManipulateRope`].
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ManipulateRopeParams {
    /// The rope arm's name (its keys are `robots/NAME/...`).
    #[serde(default = "default_robot")]
    pub robot: String,
    /// `learn` or `execute`.
    #[serde(default)]
    pub mode: Mode,
    /// The diagonal of `W` in eq. (12): one weight per value of the state of
    /// eq. (13), `[l_0, θ_0, p_1 - p_0 (x, y), ..., p_9 - p_0 (x, y), d]` (21
    /// values). Default: the seed's `diag(0, ..., 1, 1, 0)`, the rope's two
    /// ends together.
    #[serde(default = "default_weights")]
    #[schemars(length(min = 21, max = 21))]
    pub weights: Vec<f64>,
    /// `s_target` of eq. (12), 21 values (m, rad); default all zero.
    #[serde(default = "default_target")]
    #[schemars(length(min = 21, max = 21))]
    pub target: Vec<f64>,
    /// `σ_c` of eq. (12): the width of the target cost (m).
    #[serde(default = "default_sigma")]
    #[schemars(range(min = 0.01, max = 10.0))]
    pub sigma_c: f64,
    /// `α` of eq. (15): the weight of the robot cost on `(θ_0, d)`.
    #[serde(default = "default_alpha")]
    #[schemars(range(min = 0.0, max = 10.0))]
    pub alpha: f64,
    /// Width of the robot cost about the gripper's home.
    #[serde(default = "default_sigma")]
    #[schemars(range(min = 0.01, max = 10.0))]
    pub robot_sigma: f64,
    /// Random actions of the initial phase (learn; the seed's 160).
    #[serde(default = "default_random_steps")]
    #[schemars(range(min = 1, max = 5000))]
    pub random_steps: usize,
    /// Steps per episode and per iteration (the seed's 8).
    #[serde(default = "default_steps")]
    #[schemars(range(min = 1, max = 50))]
    pub steps: usize,
    /// Learning iterations at most (learn; the seed's 25).
    #[serde(default = "default_iterations")]
    #[schemars(range(min = 1, max = 500))]
    pub iterations: usize,
    /// L-BFGS iterations per policy search.
    #[serde(default = "default_policy_iterations")]
    #[schemars(range(min = 1, max = 2000))]
    pub policy_iterations: u64,
    /// Centres of the RBF policy.
    #[serde(default = "default_centres")]
    #[schemars(range(min = 1, max = 200))]
    pub centres: usize,
    /// Largest `|r|` the policy commands (m; the seed's bound 0.09).
    #[serde(default = "default_max_translation")]
    #[schemars(range(min = 0.001, max = 0.09))]
    pub max_translation: f64,
    /// Largest `|θ|`, the translation's direction, the policy commands (rad).
    #[serde(default = "default_half_pi")]
    #[schemars(range(min = 0.01, max = 3.14159266))]
    pub max_direction: f64,
    /// Largest `|φ|` the policy commands (rad; the seed's bound π/2).
    #[serde(default = "default_half_pi")]
    #[schemars(range(min = 0.0, max = 1.5707964))]
    pub max_rotation: f64,
    /// Seconds the rope is left to settle after each move before it is observed.
    #[serde(default = "default_settle")]
    #[schemars(range(min = 0.0, max = 10.0))]
    pub settle: f64,
    /// Reached: the last state within this distance of the target along the
    /// weighted dimensions (m; for the ends-together task, the ends this
    /// close).
    #[serde(default = "default_tolerance")]
    #[schemars(range(min = 0.001, max = 1.0))]
    pub tolerance: f64,
    /// Learn: stop at the first iteration whose episode reaches the target.
    #[serde(default = "default_true")]
    pub stop_when_reached: bool,
    /// Reset the rope before every episode (the arm must answer `reset`).
    #[serde(default = "default_true")]
    pub reset: bool,
    /// The rope's start shape at each reset: its curvature (rad/m); default
    /// the world's.
    #[serde(default)]
    #[schemars(range(min = -6.0, max = 6.0))]
    pub start_curvature: Option<f64>,
    /// Where the learned policy, model and episodes are saved (learn) or read
    /// from (execute); relative paths are from the runtime's working directory.
    #[serde(default = "default_file")]
    pub file: String,
}

/// How the run ended.
#[derive(Debug, Serialize, JsonSchema)]
pub struct ManipulateRopeResults {
    /// `c_DLO` of eq. (12) at the last step of the last episode (0 at the target).
    pub final_cost: f64,
    /// The last episode's observed cost of eq. (15), summed over its steps.
    pub total_cost: f64,
    /// Distance between the rope's two ends at the end (m).
    pub ends_distance: f64,
    /// Learning iterations run (0 when executing).
    pub iterations: usize,
    /// The saved (learn) or loaded (execute) file.
    pub file: String,
}

fn r4(x: f64) -> f64 {
    (x * 10_000.0).round() / 10_000.0
}

/// The arm over zenoh as the learner's system; each step's cost is fed back.
struct LinkedArm<'c> {
    ctx: &'c Context,
    link: RopeLink<'c>,
    reset: bool,
    curvature: Option<f64>,
    settle: f64,
    objective: Objective,
    /// Each step's cost is fed back (executing a policy).
    report_steps: bool,
    step: usize,
}

fn fault(e: LinkError) -> Fault {
    match e {
        LinkError::Halted => Fault::Halted,
        LinkError::Lost(m) => Fault::Lost(m),
        LinkError::Failed(m) => Fault::Failed(m),
    }
}

impl LinkedArm<'_> {
    fn state(&self) -> Vec<f64> {
        let g = self.link.state().gripper;
        rope::state_of(&self.link.rope().points, [g.x, g.y, g.theta])
    }
}

impl Env for LinkedArm<'_> {
    type Error = Fault;

    fn reset(&mut self) -> Result<Vec<f64>, Fault> {
        if self.reset {
            self.link.reset(self.curvature).map_err(fault)?;
        }
        self.step = 0;
        Ok(self.state())
    }

    fn step(&mut self, a: &[f64]) -> Result<Vec<f64>, Fault> {
        let [r, theta, phi] = a else {
            return Err(Fault::Failed(format!("an action has 3 values, got {}", a.len())));
        };
        self.link.execute(*r, *theta, *phi, self.settle).map_err(fault)?;
        let s = self.state();
        self.step += 1;
        if self.report_steps {
            self.ctx.feedback(&RopeFeedback {
                phase: "execute".into(),
                step: Some(self.step),
                cost: Some(r4(self.objective.cost().value(&s))),
                ends_distance: Some(r4(ends_distance(&s))),
                ..RopeFeedback::default()
            });
        }
        Ok(s)
    }
}

fn ended(e: Fault) -> Result<Outcome<ManipulateRopeResults>, SkillError> {
    match e {
        Fault::Halted => Err(SkillError::Halted),
        Fault::Lost(m) => Ok(Outcome::new(LINK_LOST).with_message(m)),
        Fault::Failed(m) => Err(SkillError::Failed(m)),
    }
}

/// What [`ManipulateRope`] reports: once after the random trials
/// (`phase: random`), after every learning iteration (`learn`), and after
/// every action while executing (`execute`, when `report_steps`).
#[derive(Debug, Default, Serialize, JsonSchema)]
pub struct RopeFeedback {
    /// `random`, `learn` or `execute`.
    pub phase: String,
    /// Learning iteration (0 for the random trials).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub iteration: Option<usize>,
    /// Action number while executing.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub step: Option<usize>,
    /// The long-term cost PILCO predicted for the trial.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub predicted_cost: Option<f64>,
    /// Its standard deviation.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub predicted_std: Option<f64>,
    /// The cost the trial really had (summed over its steps).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub observed_cost: Option<f64>,
    /// The cost of the trial's last state.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub final_cost: Option<f64>,
    /// The cost of the state after this action.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub cost: Option<f64>,
    /// Distance between the rope's two ends, m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ends_distance: Option<f64>,
    /// Transitions the GP model is trained on.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub data: Option<usize>,
    /// Seconds spent training the GP this iteration.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub gp_seconds: Option<f64>,
    /// Seconds spent improving the policy this iteration.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub policy_seconds: Option<f64>,
}

impl Skill for ManipulateRope {
    const NAME: &'static str = "ManipulateRope";
    const DESCRIPTION: &'static str =
        "Learns to shape a rope with PILCO through a rope arm (seed 002), or executes a learned policy";
    const OUTCOMES: &'static [&'static str] = &["reached", "not_converged", LINK_LOST];
    type Params = ManipulateRopeParams;
    type Results = ManipulateRopeResults;
    const FEEDBACK: FeedbackSchema = FeedbackSchema::of::<RopeFeedback>();

    fn run(p: ManipulateRopeParams, ctx: &mut Context) -> Result<Outcome<ManipulateRopeResults>, SkillError> {
        let objective = Objective {
            weights: p.weights.clone(),
            target: p.target.clone(),
            sigma_c: p.sigma_c,
            alpha: p.alpha,
            robot_sigma: p.robot_sigma,
        };
        objective.check().map_err(SkillError::msg)?;
        let setup = Setup {
            random_steps: p.random_steps,
            steps: p.steps,
            centres: p.centres,
            policy_iterations: p.policy_iterations,
            bounds: [p.max_translation, p.max_direction.min(PI), p.max_rotation],
            seed: ctx.seed(),
        };
        let file = PathBuf::from(&p.file);
        // Load before touching the arm: a missing file is the user's mistake.
        let saved = match p.mode {
            Mode::Execute => Some(Saved::read(&file).map_err(SkillError::msg)?),
            Mode::Learn => None,
        };
        let link = match RopeLink::connect(ctx, &p.robot, Duration::from_secs(5)) {
            Ok(l) => l,
            Err(e) => return ended(fault(e)),
        };
        check_arm(&link, &p)?;
        let noise = link.info().rope.detection_noise;
        let mut arm = LinkedArm {
            ctx,
            link,
            reset: p.reset,
            curvature: p.start_curvature,
            settle: p.settle,
            objective: objective.clone(),
            report_steps: saved.is_some(),
            step: 0,
        };
        let finish = Finish {
            threshold: objective.cost_at(p.tolerance),
            objective: &objective,
            file: &p.file,
        };
        match saved {
            Some(saved) => execute(&p, &mut arm, saved, noise, &finish),
            None => learn_to_shape(&p, &mut arm, (&setup, &file), noise, &finish),
        }
    }
}

/// Refuses an arm the skill cannot work with: another number of control
/// points, or no reset when the skill is to reset the rope.
fn check_arm(link: &RopeLink<'_>, p: &ManipulateRopeParams) -> Result<(), SkillError> {
    if link.info().rope.control_points != CONTROL_POINTS {
        return Err(SkillError::msg(format!(
            "rope arm `{}` detects {} control points; ManipulateRope's state (eq. 13) is built on {CONTROL_POINTS}",
            p.robot,
            link.info().rope.control_points
        )));
    }
    if p.reset && !link.info().can_reset {
        return Err(SkillError::msg(format!(
            "rope arm `{}` cannot reset its rope; set `reset: false` and lay the rope out by hand",
            p.robot
        )));
    }
    Ok(())
}

/// How a run ends: its results, and `reached` when the rope's last state
/// costs at most `threshold`.
struct Finish<'a> {
    objective: &'a Objective,
    threshold: f64,
    file: &'a str,
}

impl Finish<'_> {
    fn outcome(&self, s: &[f64], total: f64, iterations: usize) -> Outcome<ManipulateRopeResults> {
        let final_cost = self.objective.dlo_cost(s);
        let results = ManipulateRopeResults {
            final_cost: r4(final_cost),
            total_cost: r4(total),
            ends_distance: r4(ends_distance(s)),
            iterations,
            file: self.file.to_string(),
        };
        let outcome = if final_cost <= self.threshold {
            "reached"
        } else {
            "not_converged"
        };
        Outcome::new(outcome).with_results(results)
    }
}

/// `mode: execute`: one episode of the saved policy.
fn execute(
    p: &ManipulateRopeParams,
    arm: &mut LinkedArm<'_>,
    saved: Saved,
    noise: f64,
    finish: &Finish<'_>,
) -> Result<Outcome<ManipulateRopeResults>, SkillError> {
    // The episode resets the rope itself; the learner only needs the
    // saved policy (its start distribution is not used).
    let here = arm.state();
    let mut learner = learn::learner(&saved.objective, &saved.setup, &here, noise).map_err(SkillError::msg)?;
    learner.policy = saved.policy;
    learner.settings.episode_steps = p.steps;
    arm.ctx.log(
        Level::Info,
        format!("executing the policy of {} for {} steps", p.file, p.steps),
    );
    let e = match learner.episode(arm, false) {
        Ok(e) => e,
        Err(f) => return ended(f),
    };
    let cost = finish.objective.cost();
    let total = e.states[1..].iter().map(|s| cost.value(s)).sum();
    let last = e.states.last().cloned().unwrap_or(here);
    Ok(finish.outcome(&last, total, 0))
}

/// `mode: learn`: the random actions, then the learning iterations, saving
/// to `file` after each.
fn learn_to_shape(
    p: &ManipulateRopeParams,
    arm: &mut LinkedArm<'_>,
    (setup, file): (&Setup, &Path),
    noise: f64,
    finish: &Finish<'_>,
) -> Result<Outcome<ManipulateRopeResults>, SkillError> {
    let ctx = arm.ctx;
    let objective = finish.objective;
    let start = match arm.reset() {
        Ok(s) => s,
        Err(e) => return ended(e),
    };
    let mut learner = learn::learner(objective, setup, &start, noise).map_err(SkillError::msg)?;
    ctx.log(
        Level::Info,
        format!(
            "initial phase: {} random actions in episodes of {}",
            learner.settings.random_rollouts * p.steps,
            p.steps
        ),
    );
    if let Err(e) = learner.explore(arm) {
        return ended(e);
    }
    let save = |l: &pilco::Learner| Saved::of(objective, setup, l).write(file);
    save(&learner).map_err(SkillError::msg)?;
    let random = learner.trials.iter().map(|t| t.observed_total()).sum::<f64>() / learner.trials.len().max(1) as f64;
    ctx.feedback(&RopeFeedback {
        phase: "random".into(),
        iteration: Some(0),
        observed_cost: Some(r4(random)),
        data: Some(learner.inputs.len()),
        ..RopeFeedback::default()
    });
    let stop = || ctx.is_cancelled();
    let mut last: Option<(Vec<f64>, f64)> = None;
    let mut iterations = 0;
    for _ in 0..p.iterations {
        let trial = match learner.iterate_until(arm, &stop) {
            Ok(Some(t)) => t.clone(),
            Ok(None) => return Err(SkillError::Halted),
            Err(e) => return ended(e),
        };
        iterations = trial.iteration;
        let s = trial.states.last().cloned().unwrap_or_default();
        ctx.feedback(&learned(objective, &trial, &s));
        save(&learner).map_err(SkillError::msg)?;
        let reached = objective.dlo_cost(&s) <= finish.threshold;
        last = Some((s, trial.observed_total()));
        if reached && p.stop_when_reached {
            break;
        }
        ctx.check()?;
    }
    let (s, total) = last.ok_or_else(|| SkillError::msg("no learning iteration ran"))?;
    Ok(finish.outcome(&s, total, iterations))
}

/// The feedback of learning iteration `trial`, whose last state is `s`.
fn learned(objective: &Objective, trial: &pilco::Trial, s: &[f64]) -> RopeFeedback {
    RopeFeedback {
        phase: "learn".into(),
        iteration: Some(trial.iteration),
        predicted_cost: Some(r4(trial.predicted_total())),
        predicted_std: Some(r4(learn::predicted_spread(trial))),
        observed_cost: Some(r4(trial.observed_total())),
        final_cost: Some(r4(objective.dlo_cost(s))),
        ends_distance: Some(r4(ends_distance(s))),
        data: Some(trial.data),
        gp_seconds: Some(r4(trial.gp_seconds)),
        policy_seconds: Some(r4(trial.policy_seconds)),
        ..RopeFeedback::default()
    }
}

export_plugin!(ManipulateRope);
