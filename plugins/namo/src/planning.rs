//! `NamoPlan` (the NAMO-MDP on the current beliefs) and `GetGraspPoint`.

use std::time::Instant;

use mission_sdk::robot::{RobotLink, link_outcome};
use mission_sdk::{Context, Outcome, Skill, SkillError};
use namo::manip::{Plan, Robot, grasp_placed};
use namo::planner::{Choice, Config, decide};
use namo::regions::{Map, Roadmap, Settings};
use rand::RngExt;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{Store, base_pose, connect_with_map, current_map, default_robot, half_of, object_pose, parse_param, r3};

/// Runs the NAMO planner.
#[derive(Debug)]
pub struct NamoPlan;

fn default_samples() -> usize {
    4
}

/// Parameters of [`NamoPlan`].
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NamoPlanParams {
    /// The robot's name.
    #[serde(default = "default_robot")]
    pub robot: String,
    /// The belief store (`{}` at the start of a run: priors for every
    /// object on the map).
    #[serde(default)]
    pub store: serde_json::Value,
    /// Replan only this object's manipulation (after a model update on the
    /// object being manipulated); empty: every object.
    #[serde(default)]
    pub only: String,
    /// Model samples per candidate manipulation (Monte Carlo).
    #[serde(default = "default_samples")]
    pub samples: usize,
}

/// A point (m).
#[derive(Debug, Clone, Copy, Default, Serialize, JsonSchema)]
pub struct Point {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
}

/// What [`NamoPlan`] returns.
#[derive(Debug, Serialize, JsonSchema)]
pub struct NamoPlanResults {
    /// The chosen manipulation (`null` when there is none).
    pub action: serde_json::Value,
    /// The store, with the search cache and counters updated.
    pub store: serde_json::Value,
    /// The task's goal.
    pub goal: Point,
    /// The chosen object ("" when none).
    pub object: String,
    /// Push, pull, slide or rotate.
    pub kind: String,
    /// The region the action opens.
    pub region: usize,
    /// Its expected Q-value.
    pub expected: f64,
    /// Every action considered, with its Q-value.
    pub actions: serde_json::Value,
    /// Number of free-space regions.
    pub regions: usize,
    /// Manipulation searches run (0: the decision came from the cache).
    pub searched: usize,
    /// Wall time of planning (s).
    pub planning_time: f64,
}

impl Skill for NamoPlan {
    const NAME: &'static str = "NamoPlan";
    const DESCRIPTION: &'static str = "Plans the next NAMO action: free-space regions, manipulation searches on the current beliefs, and the MDP's choice";
    const OUTCOMES: &'static [&'static str] = &["planned", "open", "no_plan", mission_sdk::robot::LINK_LOST];
    type Params = NamoPlanParams;
    type Results = NamoPlanResults;

    fn run(p: NamoPlanParams, ctx: &mut Context) -> Result<Outcome<NamoPlanResults>, SkillError> {
        let mut store = Store::from_value(&p.store)?;
        let seed: u64 = ctx.rng().random();
        let (link, wm) = match connect_with_map(ctx, &p.robot) {
            Ok(x) => x,
            Err(e) => return link_outcome(e, None),
        };
        let goal = wm
            .goal
            .ok_or_else(|| SkillError::msg("the robot's map has no goal: NamoPlan needs one"))?;
        store.complete(&wm);
        let map = current_map(&link, &wm);
        let beliefs = store.ordered(&map)?;
        let cfg = planner_config(&p, seed, &map, &link);
        let here = base_pose(&link);
        let only = (!p.only.is_empty()).then_some(p.only.as_str());
        let t0 = Instant::now();
        let choice =
            decide(&map, &beliefs, (here.x, here.y), goal, &cfg, only, &store.cache).map_err(SkillError::msg)?;
        choice.mark(&mut store.beliefs);
        let planning_time = t0.elapsed().as_secs_f64();
        ctx.check()?;
        store.cache = choice.merged_cache(&store.cache);
        outcome(&choice, &store, goal, planning_time)
    }
}

/// The planner's settings for this call: `p`'s samples, the seed, the
/// robot's footprint on `map` and its arms' force cap.
fn planner_config(p: &NamoPlanParams, seed: u64, map: &Map, link: &RobotLink<'_>) -> Config {
    let mut cfg = Config::default();
    cfg.search.samples = p.samples.max(1);
    cfg.search.seed = seed;
    cfg.robot = Robot {
        radius: map.radius,
        max_force: link.info().arms.as_ref().map_or(cfg.robot.max_force, |a| a.max_force),
        ..cfg.robot
    };
    cfg
}

/// The skill's outcome for `choice`: `open`, `planned` or `no_plan`, with
/// the results (the store written back) and a message summing up the
/// actions considered and what the fallbacks said.
fn outcome(
    choice: &Choice,
    store: &Store,
    goal: (f64, f64),
    planning_time: f64,
) -> Result<Outcome<NamoPlanResults>, SkillError> {
    let d = &choice.decision;
    let actions = serde_json::to_value(&d.actions).unwrap_or_default();
    let mut results = NamoPlanResults {
        action: serde_json::Value::Null,
        store: serde_json::Value::Null,
        goal: Point { x: goal.0, y: goal.1 },
        object: String::new(),
        kind: String::new(),
        region: d.goal_region.unwrap_or(0),
        expected: 0.0,
        actions,
        regions: d.regions.len(),
        searched: d.searched,
        planning_time: r3(planning_time),
    };
    let summary = d
        .actions
        .iter()
        .map(|a| match (&a.kind, a.q) {
            (Some(k), Some(q)) => format!("{} {k} Q={q:.2}", a.object),
            _ => format!("{}: none", a.object),
        })
        .collect::<Vec<_>>()
        .join(", ");
    let outcome = if d.open {
        "open"
    } else if let Some(c) = &d.chosen {
        results.object = c.object.clone();
        results.kind = c.kind.name().to_string();
        results.expected = c.q;
        results.region = c.region;
        results.action = serde_json::to_value(c).map_err(SkillError::msg)?;
        "planned"
    } else {
        "no_plan"
    };
    results.store = serde_json::to_value(store).map_err(SkillError::msg)?;
    let msg = format!(
        "{} regions; {summary}; {} searches, {} rollouts, {:.3} s{}",
        d.regions.len(),
        d.searched,
        d.rollouts,
        planning_time,
        choice.said
    );
    Ok(Outcome::new(outcome).with_results(results).with_message(msg))
}

/// Finds where the base stands to grasp the planned object (Fig. 4).
#[derive(Debug)]
pub struct GetGraspPoint;

/// Parameters of [`GetGraspPoint`].
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GetGraspPointParams {
    /// The robot's name.
    #[serde(default = "default_robot")]
    pub robot: String,
    /// The object to grasp.
    pub object: String,
    /// The planned action (from `NamoPlan`): its grasp angle.
    pub action: serde_json::Value,
}

/// The grasp pose.
#[derive(Debug, Serialize, JsonSchema)]
pub struct GraspPoint {
    /// Base x (m).
    pub x: f64,
    /// Base y (m).
    pub y: f64,
    /// Base heading (rad).
    pub theta: f64,
    /// The grasp angle (rad, object frame).
    pub angle: f64,
}

impl Skill for GetGraspPoint {
    const NAME: &'static str = "GetGraspPoint";
    const DESCRIPTION: &'static str =
        "The base pose from which to grasp an object at the planned grasp angle, if a collision-free path reaches it";
    const OUTCOMES: &'static [&'static str] = &["found", "unreachable", mission_sdk::robot::LINK_LOST];
    type Params = GetGraspPointParams;
    type Results = GraspPoint;

    fn run(p: GetGraspPointParams, ctx: &mut Context) -> Result<Outcome<GraspPoint>, SkillError> {
        let plan: Plan = parse_param("action", &p.action)?;
        if plan.object != p.object {
            return Err(SkillError::msg(format!(
                "the action manipulates `{}`, not `{}`",
                plan.object, p.object
            )));
        }
        let (link, wm) = match connect_with_map(ctx, &p.robot) {
            Ok(x) => x,
            Err(e) => return link_outcome(e, None),
        };
        let half = half_of(&wm, &p.object).map_err(SkillError::msg)?;
        let pose = object_pose(&link, &p.object)
            .ok_or_else(|| SkillError::msg(format!("the robot does not see `{}`", p.object)))?;
        let robot = Robot {
            radius: link.info().base.radius + crate::CLEARANCE,
            ..Robot::default()
        };
        let Some(g) = grasp_placed(half, &pose, plan.grasp.angle, &robot, plan.grasp.yaw, plan.grasp.nearer) else {
            return Ok(Outcome::new("unreachable").with_message("the face is too short for both grippers"));
        };
        let map = current_map(&link, &wm);
        let rm = Roadmap::build(&map, &Settings::default());
        let free = rm.free(&map.rects());
        let here = base_pose(&link);
        let result = GraspPoint {
            x: r3(g.base.x),
            y: r3(g.base.y),
            theta: r3(g.base.theta),
            angle: r3(g.angle),
        };
        if !rm.clear(&free, (g.base.x, g.base.y), (g.base.x, g.base.y))
            || rm.route(&free, (here.x, here.y), (g.base.x, g.base.y)).is_none()
        {
            return Ok(Outcome::new("unreachable")
                .with_results(result)
                .with_message("no collision-free path reaches the grasp point"));
        }
        Ok(Outcome::new("found").with_results(result))
    }
}
