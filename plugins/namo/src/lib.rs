//! The NAMO skills of *Navigation Among Movable Obstacles with Learned
//! Dynamic Constraints* (Fig. 5), over the robot interface
//! (`docs/robot-interface.md`), and the planner skill that runs the
//! NAMO-MDP on the robot's current beliefs.
//!
//! | skill | parameters | outcomes |
//! |---|---|---|
//! | `NamoPlan` | `robot`, `store`, `only` | `planned`, `open`, `no_plan` |
//! | `GetGraspPoint` | `robot`, `object`, `action` | `found`, `unreachable` |
//! | `NavToPt` | `robot`, `x`, `y`, `theta` | `reached`, `no_path`, `blocked` |
//! | `Grasp` | `robot`, `object` | `grasped`, `out_of_reach` |
//! | `Clear` | `robot`, `region`, `action`, `grasp` | `opened`, `unexpected_force`, `stalled`, `timeout` |
//! | `UpdateModel` | `data`, `store`, `object` | `static`, `fixed_point`, `anisotropic`, `unconstrained` |
//! | `Release` | `robot`, `object` | `released` |
//!
//! Every skill that talks to the robot also ends with `link_lost`. The
//! beliefs persist in one blackboard entry, the *store* ([`Store`]): the
//! planner reads it and writes it back with its search cache, `UpdateModel`
//! writes the learned model into it, so a replan sees what was learned.
//! Structured values (the store, the chosen action, recordings) travel as
//! JSON and are checked when a skill reads them.

use std::time::Duration;

use mission_sdk::robot::{LinkError, RobotLink};
use mission_sdk::{Context, SkillError, export_plugin};
use namo::control::Pose;
use namo::manip::Belief;
use namo::planner::Cached;
use namo::regions::Map;
use robot_interface::{self as ri, WorldMap};
use serde::{Deserialize, Serialize};

mod clear;
mod motion;
mod planning;
mod update;

pub use clear::Clear;
pub use motion::{Grasp, NavToPt, Release};
pub use planning::{GetGraspPoint, NamoPlan};
pub use update::UpdateModel;

/// What the robot knows and has planned, kept in the blackboard across the
/// run.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Store {
    /// One belief per movable object on the map.
    #[serde(default)]
    pub beliefs: Vec<Belief>,
    /// Manipulation searches the planner may reuse.
    #[serde(default)]
    pub cache: Vec<Cached>,
}

impl Store {
    /// Reads a store from the blackboard (`null` or `{}`: empty).
    pub fn from_value(v: &serde_json::Value) -> Result<Self, SkillError> {
        if v.is_null() {
            return Ok(Self::default());
        }
        serde_json::from_value(v.clone()).map_err(|e| SkillError::msg(format!("the NAMO store does not parse: {e}")))
    }

    /// Adds the prior for every object on `map` without a belief yet.
    pub fn complete(&mut self, map: &WorldMap) {
        for o in &map.objects {
            if !self.beliefs.iter().any(|b| b.name == o.name) {
                self.beliefs.push(Belief::prior(&o.name, o.half));
            }
        }
    }

    /// The beliefs in the order of `map`'s obstacles.
    pub fn ordered(&self, map: &Map) -> Result<Vec<Belief>, SkillError> {
        map.obstacles
            .iter()
            .map(|(n, _)| {
                self.beliefs
                    .iter()
                    .find(|b| &b.name == n)
                    .cloned()
                    .ok_or_else(|| SkillError::msg(format!("no belief about `{n}`")))
            })
            .collect()
    }
}

pub(crate) fn default_robot() -> String {
    "base".into()
}

/// Connects to the robot, as a skill outcome on failure.
pub(crate) fn connect<'c>(ctx: &'c Context, robot: &str) -> Result<RobotLink<'c>, LinkError> {
    RobotLink::connect(ctx, robot, Duration::from_secs(5))
}

/// Connects to the robot and fetches its map.
pub(crate) fn connect_with_map<'c>(ctx: &'c Context, robot: &str) -> Result<(RobotLink<'c>, WorldMap), LinkError> {
    let link = connect(ctx, robot)?;
    let map = world_map(ctx, robot)?;
    Ok((link, map))
}

/// The robot's map (walls, footprints, goal) from its `map` queryable.
pub(crate) fn world_map(ctx: &Context, robot: &str) -> Result<WorldMap, LinkError> {
    let key = ri::key(robot, ri::MAP);
    let replies = ctx.query(&key, &[], Duration::from_secs(2))?;
    let r = replies.into_iter().find(|r| r.ok).ok_or_else(|| {
        LinkError::Failed(format!(
            "robot `{robot}` has no map ({key} did not answer): the NAMO skills need walls and object footprints"
        ))
    })?;
    serde_json::from_slice(&r.payload).map_err(|e| LinkError::Failed(format!("the map on {key} does not parse: {e}")))
}

/// The half extents of object `name` on the robot's map `wm`.
pub(crate) fn half_of(wm: &WorldMap, name: &str) -> Result<(f64, f64), String> {
    wm.objects
        .iter()
        .find(|o| o.name == name)
        .map(|o| o.half)
        .ok_or_else(|| format!("`{name}` is not on the robot's map"))
}

pub use namo::regions::CLEARANCE;

/// The planner's map of the world as the robot sees it now, for a
/// footprint grown by [`CLEARANCE`].
pub(crate) fn current_map(link: &RobotLink<'_>, map: &WorldMap) -> Map {
    Map::from_interface(map, link.objects(), link.info().base.radius + CLEARANCE)
}

/// An object's pose now.
pub(crate) fn object_pose(link: &RobotLink<'_>, name: &str) -> Option<Pose> {
    link.objects()
        .objects
        .iter()
        .find(|o| o.name == name)
        .map(|o| Pose::new(o.pose.x, o.pose.y, o.pose.theta))
}

/// The base pose now.
pub(crate) fn base_pose(link: &RobotLink<'_>) -> Pose {
    let p = &link.state().pose;
    Pose::new(p.x, p.y, p.theta)
}

/// Reads a JSON parameter as `T`, naming it in the error.
pub(crate) fn parse_param<T: serde::de::DeserializeOwned>(what: &str, v: &serde_json::Value) -> Result<T, SkillError> {
    serde_json::from_value(v.clone())
        .map_err(|e| SkillError::msg(format!("`{what}` is not what this skill expects: {e}")))
}

pub(crate) fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    (a + std::f64::consts::PI).rem_euclid(t) - std::f64::consts::PI
}

/// Millimetre precision for results and feedback.
pub(crate) fn r3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

export_plugin!(NamoPlan, GetGraspPoint, NavToPt, Grasp, Clear, UpdateModel, Release);
