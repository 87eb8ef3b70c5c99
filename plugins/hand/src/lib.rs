//! Skills for the two-finger tendon-driven hand (seed 001) over the robot
//! interface (`docs/robot-interface.md`, `kind: "bata_hand"`): they reach
//! the hand only through the runtime's zenoh session.
//!
//! | skill | parameters | outcomes | results |
//! |---|---|---|---|
//! | `Pinch` | `robot`, `force`, `settle`, `max_time` | `pinched`, `missed`, `dropped`, `link_lost` | `x`, `y` |
//! | `RollObject` | `robot`, `x`, `y`, `orientation`, `tolerance`, `time_limit`, MPPI (`samples`, `horizon`, `lambda`, `noise`, `model`), `weights` | `reached`, `dropped`, `timeout`, `link_lost` | `error`, `steps`, `min_contact_margin`, `x`, `y` |
//! | `RollObjectLearned` | `robot`, `policy` (a `ppo-train` checkpoint), `x`, `y`, `tolerance`, `time_limit` | as `RollObject` | as `RollObject` |
//!
//! `RollObject` runs [`hand::mppi::Mppi`] at 20 Hz: each control period it
//! sets its model (the hand crate's reduced model by default, or its
//! rapier world, with the geometry and object the hand reports) to the
//! observed joints and object, rolls out the samples, sends the first
//! action as tendon forces and advances five 0.01 s periods. While the mission is paused the tendons stay as they
//! are (the object stays held); on a halt they are left as they are too.

use std::time::Duration;

use hand::mppi::{Model, Mppi, MppiConfig};
use hand::params::{CONTROL_EVERY, HandParams, ObjectParams, STEP, action_of_pull, pull_of_action};
use hand::task::{DropWatch, Goal, Weights};
use hand::world::{Contacts, HandState, HandWorld};
use mission_sdk::hand::HandLink;
use mission_sdk::robot::{LINK_LOST, LinkError};
use mission_sdk::{Context, FeedbackSchema, Outcome, Skill, SkillError, export_plugin};
use ppo::env::observe as observe_policy;
use ppo::policy::Policy;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

fn default_robot() -> String {
    "hand".into()
}

/// The hand's parameters and object as the hand reports them.
fn model_of(link: &HandLink<'_>) -> (HandParams, ObjectParams) {
    let i = link.info();
    let params = HandParams {
        base_x: i.hand.base_x,
        links: i.hand.links,
        link_radius: i.hand.link_radius,
        ..HandParams::default()
    };
    let object = ObjectParams {
        mass: i.object.mass,
        radius: i.object.radius,
        ..ObjectParams::default()
    };
    (params, object)
}

/// The MDP state and contacts from the hand's messages.
fn observe(link: &HandLink<'_>) -> Result<(HandState, Contacts), SkillError> {
    let s = link.state();
    let o = link
        .object()
        .ok_or_else(|| SkillError::msg(format!("the hand reports no object `{}`", link.info().object.name)))?;
    let st = HandState {
        object: [o.pose.x, o.pose.y, o.pose.theta],
        object_vel: [o.vx, o.vy, o.w],
        q: [s.joints.right, s.joints.left],
        qd: [s.joint_rates.right, s.joint_rates.left],
    };
    let c = Contacts {
        links: [s.contacts.right, s.contacts.left],
        tip_force: [s.tip_force.right, s.tip_force.left],
    };
    Ok((st, c))
}

/// A link error as the skill's ending: `link_lost`, a halt, or a failure.
fn lost<R>(e: LinkError) -> Result<Outcome<R>, SkillError> {
    match e {
        LinkError::Lost(m) => Ok(Outcome::new(LINK_LOST).with_message(m)),
        LinkError::Halted => Err(SkillError::Halted),
        LinkError::Failed(m) => Err(SkillError::Failed(m)),
    }
}

fn r4(x: f64) -> f64 {
    (x * 10_000.0).round() / 10_000.0
}

/// Closes both fingers on the object with a given tendon force and waits
/// until both fingertips hold it still.
#[derive(Debug)]
pub struct Pinch;

fn default_force() -> f64 {
    3.0
}
fn default_settle() -> f64 {
    0.3
}
fn default_max_time() -> f64 {
    3.0
}

/// Parameters of [`Pinch`].
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct PinchParams {
    /// The hand's name (its keys are `robots/NAME/...`).
    #[serde(default = "default_robot")]
    pub robot: String,
    /// Pull on each tendon (N, 0-10).
    #[serde(default = "default_force")]
    pub force: f64,
    /// How long both fingertips must touch the object with it nearly still
    /// (below 1 cm/s) to count as pinched (s).
    #[serde(default = "default_settle")]
    pub settle: f64,
    /// End with `missed` after this long without a pinch (s, robot time).
    #[serde(default = "default_max_time")]
    pub max_time: f64,
}

/// Where the pinched object is.
#[derive(Debug, Serialize, JsonSchema)]
pub struct Position {
    /// x in the hand frame (m).
    pub x: f64,
    /// y in the hand frame (m).
    pub y: f64,
}

impl Skill for Pinch {
    const NAME: &'static str = "Pinch";
    const DESCRIPTION: &'static str = "Closes the two fingers on the object until both fingertips hold it";
    const OUTCOMES: &'static [&'static str] = &["pinched", "missed", "dropped", LINK_LOST];
    type Params = PinchParams;
    type Results = Position;

    fn run(p: PinchParams, ctx: &mut Context) -> Result<Outcome<Position>, SkillError> {
        if !(p.force.is_finite() && (0.0..=10.0).contains(&p.force) && p.settle >= 0.0 && p.max_time > 0.0) {
            return Err(SkillError::msg(
                "force must be within 0-10 N, settle non-negative and max_time positive",
            ));
        }
        let mut link = match HandLink::connect(ctx, &p.robot, Duration::from_secs(5)) {
            Ok(l) => l,
            Err(e) => return lost(e),
        };
        let (params, object) = model_of(&link);
        let mut watch = DropWatch::default();
        let dt = STEP * f64::from(CONTROL_EVERY);
        let (mut held, mut t) = (0.0, 0.0);
        loop {
            if let Err(e) = link
                .tendons(-p.force, -p.force)
                .and_then(|()| link.tick(CONTROL_EVERY).map(drop))
            {
                return lost(e);
            }
            t += dt;
            let (st, c) = observe(&link)?;
            let here = Position {
                x: r4(st.object[0]),
                y: r4(st.object[1]),
            };
            if watch.observe(&params, &object, &st, &c, dt) {
                return Ok(Outcome::new("dropped").with_results(here));
            }
            let still = st.object_vel[0].hypot(st.object_vel[1]) < 0.01;
            held = if c.pinched() && still { held + dt } else { 0.0 };
            if held >= p.settle - 1e-9 {
                return Ok(Outcome::new("pinched").with_results(here));
            }
            if t >= p.max_time {
                return Ok(Outcome::new("missed")
                    .with_results(here)
                    .with_message(format!("no steady pinch within {:.1} s", p.max_time)));
            }
        }
    }
}

/// Rolls the pinched object to a goal between the fingertips with MPPI
/// (Algorithm 2, eq. 3.9, cost eq. 3.1).
#[derive(Debug)]
pub struct RollObject;

fn default_tolerance() -> f64 {
    0.005
}
fn default_time_limit() -> f64 {
    10.0
}
fn default_samples() -> usize {
    MppiConfig::default().samples
}
fn default_horizon() -> usize {
    MppiConfig::default().horizon
}
fn default_lambda() -> f64 {
    MppiConfig::default().lambda
}
fn default_noise() -> f64 {
    MppiConfig::default().noise
}

/// What MPPI rolls its samples out on.
#[derive(Debug, Clone, Copy, Default, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum RolloutModel {
    /// The reduced model of the hand (joint coordinates, about 2 us per
    /// step; the default).
    #[default]
    Reduced,
    /// A clone of the rapier hand world per sample (exact, about 20 times
    /// slower).
    Full,
}

/// The weights `w_1..w_4` of eq. (3.1).
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct WeightParams {
    /// `w_1`, per metre from the goal.
    pub distance: f64,
    /// `w_2`, on the pull magnitude (pulls as fractions of 10 N).
    pub effort: f64,
    /// `w_3`, on the orientation error (needs `orientation`).
    pub orientation: f64,
    /// `w_4`, when a fingertip does not touch the object.
    pub no_contact: f64,
}

/// Parameters of [`RollObject`].
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RollParams {
    /// The hand's name.
    #[serde(default = "default_robot")]
    pub robot: String,
    /// Goal x in the hand frame (m); default: the world's goal.
    #[serde(default)]
    pub x: Option<f64>,
    /// Goal y (m); default: the world's goal when `x` is not given either,
    /// else the object's height (a roll across the fingers).
    #[serde(default)]
    pub y: Option<f64>,
    /// Goal rotation of the cylinder about its axis (rad), if wanted.
    #[serde(default)]
    pub orientation: Option<f64>,
    /// Distance to the goal that counts as reached (m), with the object
    /// pinched and at rest (below 1 cm/s).
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// End with `timeout` after this long (s, robot time; the thesis'
    /// episode is 1000 steps, 10 s).
    #[serde(default = "default_time_limit")]
    pub time_limit: f64,
    /// MPPI `K`: sampled sequences per control period.
    #[serde(default = "default_samples")]
    pub samples: usize,
    /// MPPI `T`: horizon in 0.01 s steps.
    #[serde(default = "default_horizon")]
    pub horizon: usize,
    /// MPPI `lambda`: softmax temperature.
    #[serde(default = "default_lambda")]
    pub lambda: f64,
    /// MPPI `Sigma`: perturbation standard deviation (normalised action).
    #[serde(default = "default_noise")]
    pub noise: f64,
    /// What the samples are rolled out on.
    #[serde(default)]
    pub model: RolloutModel,
    /// Cost weights; default: those tuned on the baseline.
    #[serde(default)]
    pub weights: Option<WeightParams>,
}

/// Object speed below which it counts as at rest at the goal (m/s).
const SETTLED: f64 = 0.01;

/// How a roll ended.
#[derive(Debug, Serialize, JsonSchema)]
pub struct RollResults {
    /// Distance from the object to the goal at the end (m).
    pub error: f64,
    /// MDP steps (0.01 s) taken.
    pub steps: u64,
    /// The smallest fingertip normal force seen at a control period (N):
    /// 0 when a fingertip let go at some point.
    pub min_contact_margin: f64,
    /// Final object x (m).
    pub x: f64,
    /// Final object y (m).
    pub y: f64,
}

/// What [`RollObject`] reports every half second of hand time.
#[derive(Debug, Serialize, JsonSchema)]
pub struct RollFeedback {
    /// The best rollout's cost in the last MPPI solve (`RollObject` only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub best_cost: Option<f64>,
    /// Distance of the object to the goal, m.
    pub error: f64,
    /// Whether both fingertips touch the object.
    pub pinched: bool,
    /// Tendon pulls (right, left), N (negative: pulling).
    pub tendons: [f64; 2],
    /// Normal force at each fingertip, N.
    pub tip_force: [f64; 2],
    /// Object position, m.
    pub x: f64,
    /// Object position, m.
    pub y: f64,
}

impl Skill for RollObject {
    const NAME: &'static str = "RollObject";
    const DESCRIPTION: &'static str = "Rolls the pinched object to a goal between the fingertips (MPPI, 20 Hz)";
    const OUTCOMES: &'static [&'static str] = &["reached", "dropped", "timeout", LINK_LOST];
    type Params = RollParams;
    type Results = RollResults;
    const FEEDBACK: FeedbackSchema = FeedbackSchema::of::<RollFeedback>();

    fn run(p: RollParams, ctx: &mut Context) -> Result<Outcome<RollResults>, SkillError> {
        let finite = [p.tolerance, p.time_limit, p.lambda, p.noise]
            .iter()
            .all(|x| x.is_finite());
        if !(finite && p.tolerance > 0.0 && p.time_limit > 0.0 && p.lambda > 0.0 && p.noise > 0.0) {
            return Err(SkillError::msg(
                "tolerance, time_limit, lambda and noise must be positive",
            ));
        }
        if p.samples == 0 || p.samples > 100_000 || p.horizon == 0 || p.horizon > 1000 {
            return Err(SkillError::msg("samples must be 1-100000 and horizon 1-1000 steps"));
        }
        let mut link = match HandLink::connect(ctx, &p.robot, Duration::from_secs(5)) {
            Ok(l) => l,
            Err(e) => return lost(e),
        };
        let (params, object) = model_of(&link);
        let (st0, _) = observe(&link)?;
        let goal = goal_of(&link, p.x, p.y, p.orientation, &st0)?;
        let (gx, gy) = (goal.position[0], goal.position[1]);
        ctx.log(
            mission_sdk::Level::Info,
            format!(
                "rolling to ({gx:.4}, {gy:.4}) from ({:.4}, {:.4})",
                st0.object[0], st0.object[1]
            ),
        );
        let weights = p.weights.as_ref().map_or_else(Weights::default, |w| Weights {
            distance: w.distance,
            effort: w.effort,
            orientation: w.orientation,
            no_contact: w.no_contact,
        });
        let pulls = [-link.state().tendons.right, -link.state().tendons.left];
        let cfg = MppiConfig {
            samples: p.samples,
            horizon: p.horizon,
            lambda: p.lambda,
            noise: p.noise,
            seed: ctx.seed(),
            model: match p.model {
                RolloutModel::Reduced => Model::Reduced,
                RolloutModel::Full => Model::Full,
            },
        };
        let mut ctl = Mppi::new(cfg, pulls.map(action_of_pull));
        // Every rollout sets its own pulls, so the model needs only the state.
        let mut model = HandWorld::new(&params, &object, st0.q, [st0.object[0], st0.object[1]]);
        let task = Task {
            params,
            object,
            goal,
            tolerance: p.tolerance,
            time_limit: p.time_limit,
        };
        roll(ctx, &mut link, &task, |st| {
            let plan = ctl.plan(&mut model, st, &goal, &weights);
            Ok((plan.action, Some(plan.best_cost)))
        })
    }
}

/// What a roll is asked for.
struct Task {
    params: HandParams,
    object: ObjectParams,
    goal: Goal,
    tolerance: f64,
    time_limit: f64,
}

/// The goal of a roll: `x`, `y` as given, else the world's goal; a goal
/// `x` alone is a roll across the fingers at the object's height.
fn goal_of(
    link: &HandLink<'_>,
    x: Option<f64>,
    y: Option<f64>,
    orientation: Option<f64>,
    st0: &HandState,
) -> Result<Goal, SkillError> {
    let world_goal = link.info().goal;
    let gx = x
        .or(world_goal.map(|g| g[0]))
        .ok_or_else(|| SkillError::msg("no goal: the hand's world has none, so give `x` (and `y`)"))?;
    let gy = match (x, y) {
        (_, Some(y)) => y,
        (Some(_), None) => st0.object[1],
        (None, None) => world_goal.map_or(st0.object[1], |g| g[1]),
    };
    Ok(Goal {
        position: [gx, gy],
        orientation,
    })
}

/// The control loop both rolling skills share: every control period it
/// checks for a drop, the goal and the time limit, asks `steer` for the
/// normalised action (and the best cost it saw, if it plans), sends it
/// as tendon forces and advances five 0.01 s periods. While the mission
/// is paused the tendons stay as they are.
fn roll(
    ctx: &Context,
    link: &mut HandLink<'_>,
    task: &Task,
    mut steer: impl FnMut(&HandState) -> Result<([f64; 2], Option<f64>), SkillError>,
) -> Result<Outcome<RollResults>, SkillError> {
    let goal = &task.goal;
    let mut watch = DropWatch::default();
    let dt = STEP * f64::from(CONTROL_EVERY);
    let (mut steps, mut margin, mut n) = (0u64, f64::INFINITY, 0u64);
    loop {
        if let Err(e) = link.hold_while_paused(CONTROL_EVERY) {
            return lost(e);
        }
        let (st, c) = observe(link)?;
        let error = (goal.position[0] - st.object[0]).hypot(goal.position[1] - st.object[1]);
        margin = margin.min(if c.pinched() {
            c.tip_force[0].min(c.tip_force[1])
        } else {
            0.0
        });
        let results = |error: f64| RollResults {
            error: r4(error),
            steps,
            min_contact_margin: if margin.is_finite() { r4(margin) } else { 0.0 },
            x: r4(st.object[0]),
            y: r4(st.object[1]),
        };
        if steps > 0 && watch.observe(&task.params, &task.object, &st, &c, dt) {
            return Ok(Outcome::new("dropped").with_results(results(error)));
        }
        // Reached: at the goal, pinched, and at rest there (not passing
        // through it).
        let speed = st.object_vel[0].hypot(st.object_vel[1]);
        if error <= task.tolerance && c.pinched() && speed < SETTLED {
            return Ok(Outcome::new("reached").with_results(results(error)));
        }
        if steps as f64 * STEP >= task.time_limit - 1e-9 {
            return Ok(Outcome::new("timeout")
                .with_results(results(error))
                .with_message(format!(
                    "{:.1} mm from the goal after {:.1} s",
                    error * 1e3,
                    task.time_limit
                )));
        }
        ctx.check()?;
        let (action, best_cost) = steer(&st)?;
        let pull = action.map(pull_of_action);
        let sent = link
            .tendons(-pull[0], -pull[1])
            .and_then(|()| link.tick(CONTROL_EVERY).map(drop));
        if let Err(e) = sent {
            return lost(e);
        }
        steps += u64::from(CONTROL_EVERY);
        n += 1;
        if n.is_multiple_of(10) {
            ctx.feedback(&RollFeedback {
                best_cost: best_cost.map(r4),
                error: r4(error),
                pinched: c.pinched(),
                tendons: [r4(-pull[0]), r4(-pull[1])],
                tip_force: [r4(c.tip_force[0]), r4(c.tip_force[1])],
                x: r4(st.object[0]),
                y: r4(st.object[1]),
            });
        }
    }
}

/// Rolls the pinched object with a policy PPO learned (`ppo-train`): the
/// thesis' model-free controller, at the same 20 Hz as [`RollObject`] and
/// with the same outcomes. The policy sees the joints and the object
/// (`ppo::env::observe`), not the goal: the goal only decides `reached`,
/// and a policy reaches only the goal it was trained for.
#[derive(Debug)]
pub struct RollObjectLearned;

/// Parameters of [`RollObjectLearned`].
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct LearnedParams {
    /// The hand's name.
    #[serde(default = "default_robot")]
    pub robot: String,
    /// The checkpoint (`ppo-train` writes `models/ppo/seed-N.safetensors`);
    /// a relative path is taken from the runtime's working directory.
    pub policy: String,
    /// Goal x (m) that counts as reached; default: the world's goal.
    #[serde(default)]
    pub x: Option<f64>,
    /// Goal y (m); default as for `RollObject`.
    #[serde(default)]
    pub y: Option<f64>,
    /// Distance to the goal that counts as reached (m), pinched and at rest.
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// End with `timeout` after this long (s, robot time).
    #[serde(default = "default_time_limit")]
    pub time_limit: f64,
}

impl Skill for RollObjectLearned {
    const NAME: &'static str = "RollObjectLearned";
    const DESCRIPTION: &'static str =
        "Rolls the pinched object with a learned PPO policy (a ppo-train checkpoint, 20 Hz)";
    const OUTCOMES: &'static [&'static str] = &["reached", "dropped", "timeout", LINK_LOST];
    type Params = LearnedParams;
    type Results = RollResults;
    const FEEDBACK: FeedbackSchema = FeedbackSchema::of::<RollFeedback>();

    fn run(p: LearnedParams, ctx: &mut Context) -> Result<Outcome<RollResults>, SkillError> {
        if !(p.tolerance.is_finite() && p.time_limit.is_finite() && p.tolerance > 0.0 && p.time_limit > 0.0) {
            return Err(SkillError::msg("tolerance and time_limit must be positive"));
        }
        let path = std::path::absolute(&p.policy).unwrap_or_else(|_| p.policy.clone().into());
        let policy = Policy::load(&path).map_err(SkillError::msg)?;
        let mut link = match HandLink::connect(ctx, &p.robot, Duration::from_secs(5)) {
            Ok(l) => l,
            Err(e) => return lost(e),
        };
        let (params, object) = model_of(&link);
        let (st0, _) = observe(&link)?;
        let goal = goal_of(&link, p.x, p.y, None, &st0)?;
        ctx.log(
            mission_sdk::Level::Info,
            format!(
                "policy {} (trained on {}, seed {}, {} steps); rolling to ({:.4}, {:.4})",
                path.display(),
                policy.info.condition,
                policy.info.seed,
                policy.info.timesteps,
                goal.position[0],
                goal.position[1]
            ),
        );
        let task = Task {
            params,
            object,
            goal,
            tolerance: p.tolerance,
            time_limit: p.time_limit,
        };
        roll(ctx, &mut link, &task, |st| {
            let a = policy.act(&observe_policy(st)).map_err(SkillError::msg)?;
            Ok((a, None))
        })
    }
}

export_plugin!(Pinch, RollObject, RollObjectLearned);
