//! The robot interface, version [`INTERFACE_VERSION`]: what a skill sends to
//! a robot and what a robot publishes, as zenoh key expressions carrying
//! JSON. `docs/robot-interface.md` is the one-page reference; this crate is
//! its Rust mirror (serde types, no zenoh), so a driver written in any
//! language implements the same messages without linking this project.
//!
//! Units are SI throughout: metres, radians, seconds, newtons. Poses are in
//! the world frame (x east, y north, theta counter-clockwise from x).

#![warn(missing_docs)]

use std::collections::BTreeMap;

use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

/// Version of this interface. A robot reports it in [`RobotInfo`]; a client
/// refuses a robot with another major version.
pub const INTERFACE_VERSION: u32 = 1;

/// Key of robot `robot`'s item `suffix`: `robots/{robot}/{suffix}`
/// (`robot` may be `*`, every robot, in a subscription or a query).
pub fn key(robot: &str, suffix: &str) -> String {
    format!("robots/{robot}/{suffix}")
}

/// The robot a key of this interface names, and the item: `robots/base/cmd/twist`
/// is `("base", "cmd/twist")`; `None` for a key outside the interface.
pub fn split_key(key: &str) -> Option<(&str, &str)> {
    let rest = key.strip_prefix("robots/")?;
    match rest.split_once('/') {
        Some((robot, suffix)) if !robot.is_empty() => Some((robot, suffix)),
        None if !rest.is_empty() => Some((rest, "")),
        _ => None,
    }
}

/// Liveliness token a robot holds while it is up.
pub const ALIVE: &str = "alive";
/// Queryable: answers [`RobotInfo`].
pub const INFO: &str = "info";
/// Put, client to robot: [`Twist`], the base velocity to hold.
pub const CMD_TWIST: &str = "cmd/twist";
/// Put, client to robot: [`Estop`], stop every actuator now.
pub const CMD_ESTOP: &str = "cmd/estop";
/// Put, robot to clients, every control period: [`RobotState`]. Also a
/// queryable answering the latest state (how a client starts).
pub const STATE: &str = "state";
/// Put, robot (or motion capture) to clients, every period: [`Objects`].
/// Also a queryable answering the latest poses, where the robot has one.
pub const OBJECTS: &str = "objects";
/// Put, robot to clients, every period: [`Clock`].
pub const CLOCK: &str = "clock";
/// Queryable, lockstep robots only: [`Step`] in, [`RobotState`] out.
pub const STEP: &str = "step";
/// Put, client to robot: [`GripperTwists`], held like a base twist.
pub const CMD_GRIPPERS: &str = "cmd/grippers";
/// Queryable, client asks: [`GraspRequest`] in, [`GraspReply`] out.
pub const GRASP: &str = "grasp";
/// Queryable, client asks: any payload in, [`GraspReply`] out.
pub const RELEASE: &str = "release";
/// Queryable: answers [`WorldMap`], the static map (walls), the movable
/// objects' footprints and the task's goal. A robot without a map does not
/// declare it.
pub const MAP: &str = "map";

/// How a robot's time advances.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum ClockMode {
    /// Wall-clock time: the robot runs its control loop on its own.
    Realtime,
    /// The robot (a simulator) advances only when a client sends [`Step`].
    Lockstep,
}

/// Limits and shape of a differential-drive base.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct BaseInfo {
    /// Radius of the circular footprint (m).
    pub radius: f64,
    /// Largest forward speed (m/s).
    pub max_v: f64,
    /// Largest yaw rate (rad/s).
    pub max_w: f64,
}

/// What a robot says about itself (reply of `robots/{robot}/info`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RobotInfo {
    /// [`INTERFACE_VERSION`] the robot implements.
    pub interface: u32,
    /// The robot's name (the `{robot}` of its keys).
    pub robot: String,
    /// Kind of robot, e.g. `diff_drive`.
    pub kind: String,
    /// How its clock advances.
    pub clock: ClockMode,
    /// Control period (s): state is published once per period.
    pub period: f64,
    /// A twist command is held this long (s), then the robot stops by itself.
    pub cmd_timeout: f64,
    /// The base.
    pub base: BaseInfo,
    /// Name of the world (simulator) or site (real robot).
    pub world: String,
    /// The two planar arms, if the robot has them (absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub arms: Option<ArmsInfo>,
    /// Messages refused so far, per key suffix (`cmd/twist`, ...): see
    /// [`Rejected`].
    #[serde(default)]
    pub rejected: Rejected,
}

/// Messages a robot refused (did not parse, wrong shape, unknown fields),
/// counted per key suffix relative to `robots/{robot}/` since it started;
/// every `info` reply carries the counts so far.
pub type Rejected = BTreeMap<String, u64>;

/// Two planar grippers with a bounded reach.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ArmsInfo {
    /// Reach forward of each gripper, base frame (m): min, max.
    pub reach_x: (f64, f64),
    /// Lateral offset of the left gripper, base frame (m): min, max; the
    /// right one is mirrored.
    pub reach_y: (f64, f64),
    /// Largest force each gripper exerts on a grasped object (N).
    pub max_force: f64,
    /// How far from an object's boundary a gripper may be to grasp it (m).
    pub grasp_distance: f64,
}

/// Gripper velocities, each `[vx, vy, w]` in the base frame (m/s, rad/s).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GripperTwists {
    /// Left gripper.
    pub left: [f64; 3],
    /// Right gripper.
    pub right: [f64; 3],
}

/// Grasp `object` with both grippers where they are.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GraspRequest {
    /// The object's name (as in [`Objects`]).
    pub object: String,
}

/// The answer to a grasp or release.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct GraspReply {
    /// The object now held (absent when none: a release's reply).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasped: Option<String>,
    /// Grasp points in the object frame (m), left then right.
    #[serde(default)]
    pub points: Vec<(f64, f64)>,
}

/// What a wrist force/torque sensor reads: the wrench the gripper applies
/// to the object, in the object frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Wrist {
    /// Force along the object's x (N).
    pub fx: f64,
    /// Force along the object's y (N).
    pub fy: f64,
    /// Torque about the grasp point (N m); zero for a point grasp.
    pub tau: f64,
}

/// A planar pose.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Pose {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Heading (rad).
    pub theta: f64,
}

/// Base velocity of a differential-drive robot.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Twist {
    /// Forward speed (m/s).
    pub v: f64,
    /// Yaw rate (rad/s).
    pub w: f64,
}

/// Emergency stop request.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Estop {
    /// Who asked (a zenoh id or an operator name).
    #[serde(default)]
    pub from: String,
}

/// The robot's state, published every control period.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RobotState {
    /// Number of this period, from 0 at start.
    pub seq: u64,
    /// Robot time (s).
    pub t: f64,
    /// Base pose.
    pub pose: Pose,
    /// Measured base velocity.
    pub twist: Twist,
    /// The twist being applied (after limits, watchdog and e-stop).
    pub cmd: Twist,
    /// Names of the bodies the base touches.
    #[serde(default)]
    pub contacts: Vec<String>,
    /// True from an e-stop until the next twist command.
    #[serde(default)]
    pub estopped: bool,
    /// Gripper poses in the base frame, left then right (robots with arms;
    /// absent otherwise).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub grippers: Vec<Pose>,
    /// The object held (absent when none).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grasped: Option<String>,
    /// Wrist readings while grasping, left then right (absent when not
    /// grasping).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub wrist: Vec<Wrist>,
}

/// A tracked object.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ObjectState {
    /// The object's name.
    pub name: String,
    /// Its pose.
    pub pose: Pose,
    /// Linear velocity, world frame (m/s).
    pub vx: f64,
    /// Linear velocity, world frame (m/s).
    pub vy: f64,
    /// Angular velocity (rad/s).
    pub w: f64,
}

/// Poses of tracked objects at robot time `t`.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Objects {
    /// Robot time (s).
    pub t: f64,
    /// The objects.
    pub objects: Vec<ObjectState>,
}

/// Robot time, published every period.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct Clock {
    /// Robot time (s).
    pub t: f64,
    /// Control period (s).
    pub period: f64,
}

/// Lockstep request: advance this many control periods, then reply with
/// the state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Step {
    /// Periods to advance (at least 1).
    #[serde(default = "one")]
    pub periods: u32,
}

fn one() -> u32 {
    1
}

impl Default for Step {
    fn default() -> Self {
        Self { periods: 1 }
    }
}

/// Every message of this interface by the name `docs/robot-interface.md`
/// gives it, with its JSON Schema (draft 2020-12) generated from these
/// types. A field that may be absent is not `required`; no field is ever
/// sent as `null`.
pub fn schemas() -> Vec<(&'static str, serde_json::Value)> {
    macro_rules! list {
        ($($t:ty),* $(,)?) => {
            vec![$((stringify!($t), schemars::schema_for!($t).to_value())),*]
        };
    }
    list![
        RobotInfo,
        RobotState,
        Objects,
        Clock,
        Twist,
        Estop,
        Step,
        GripperTwists,
        GraspRequest,
        GraspReply,
        WorldMap,
        HandInfo,
        HandState,
        TendonCommand,
        RopeArmInfo,
        GripperMove,
        ArmState,
        RopeDetection,
        RopeReset,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn messages_read_the_documented_json() {
        let t: Twist = serde_json::from_str(r#"{"v": 0.3, "w": -0.1}"#).unwrap();
        assert_eq!(t, Twist { v: 0.3, w: -0.1 });
        let s: Step = serde_json::from_str("{}").unwrap();
        assert_eq!(s.periods, 1);
        let c: ClockMode = serde_json::from_str(r#""lockstep""#).unwrap();
        assert_eq!(c, ClockMode::Lockstep);
        assert_eq!(key("r1", CMD_TWIST), "robots/r1/cmd/twist");
        assert_eq!(split_key("robots/r1/cmd/twist"), Some(("r1", CMD_TWIST)));
        assert_eq!(split_key(&key("*", ALIVE)), Some(("*", ALIVE)));
        assert_eq!(split_key("robots/r1"), Some(("r1", "")));
        assert_eq!(split_key("robots/"), None);
        assert_eq!(split_key("missions/r1/events"), None);
    }

    #[test]
    fn commands_are_refused_when_their_shape_is_not_the_documented_one() {
        assert!(serde_json::from_str::<Twist>(r#"{"v": 0.3, "w": 0.1}"#).is_ok());
        // A misspelt field is not silently zero.
        assert!(serde_json::from_str::<Twist>(r#"{"v": 0.3, "omega": 0.1}"#).is_err());
        assert!(serde_json::from_str::<TendonCommand>(r#"{"right": -1, "left": -1, "thumb": -1}"#).is_err());
        assert!(serde_json::from_str::<Step>(r#"{"periods": 2, "dt": 0.1}"#).is_err());
        assert_eq!(schemas().len(), 19);
    }
}

/// An oriented rectangle on the map (m, rad).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct MapRect {
    /// Centre x.
    pub x: f64,
    /// Centre y.
    pub y: f64,
    /// Heading.
    pub theta: f64,
    /// Half extent along the rectangle's x.
    pub hx: f64,
    /// Half extent along its y.
    pub hy: f64,
}

/// The footprint of a movable object; its pose comes from [`Objects`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct MapObject {
    /// The name used in [`Objects`].
    pub name: String,
    /// Half extents along the object's x and y (m).
    pub half: (f64, f64),
}

/// Reply of [`MAP`]: what a map server (or a simulator) knows about the
/// world beyond the robot itself.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct WorldMap {
    /// The mapped area: x min, x max, y min, y max (m).
    pub bounds: (f64, f64, f64, f64),
    /// Fixed obstacles.
    pub walls: Vec<MapRect>,
    /// Movable objects.
    pub objects: Vec<MapObject>,
    /// The task's goal point, when the world defines one (absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal: Option<(f64, f64)>,
}

/// Put, client to robot (the two-finger hand): [`TendonCommand`], held
/// until the next one.
pub const CMD_TENDONS: &str = "cmd/tendons";

/// A `[right, left]` pair, one value per finger.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Fingers<T> {
    /// The right finger (`x > 0` in the hand frame).
    pub right: T,
    /// The left finger (`x < 0`).
    pub left: T,
}

/// Tendon forces for the two-finger hand (N), the thesis' sign: in
/// `[-10, 0]`, negative pulls. Out-of-range values are clamped; a value
/// that is not a finite number leaves that tendon slack (0 N).
pub type TendonCommand = Fingers<f64>;

/// The two-finger hand's geometry (hand frame: origin at the palm centre,
/// `y` along the fingers' rest direction reversed, metres).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct HandGeometry {
    /// Distance of each finger base from the palm centre (m).
    pub base_x: f64,
    /// Link lengths, proximal to tip (m).
    pub links: [f64; 3],
    /// Half thickness of the links (m).
    pub link_radius: f64,
    /// Largest tendon pull (N).
    pub tendon_max: f64,
}

/// The object a hand holds, as the world (or an operator) describes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct HandObject {
    /// Its name in `objects` messages.
    pub name: String,
    /// Mass (kg).
    pub mass: f64,
    /// Radius of the cylinder (m).
    pub radius: f64,
}

/// What a two-finger hand says about itself (reply of
/// `robots/{robot}/info` for `kind: "bata_hand"`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct HandInfo {
    /// [`INTERFACE_VERSION`].
    pub interface: u32,
    /// The robot's name.
    pub robot: String,
    /// `bata_hand`.
    pub kind: String,
    /// How its clock advances.
    pub clock: ClockMode,
    /// State period (s): one MDP step, 0.01 s.
    pub period: f64,
    /// Name of the world (simulator) or site.
    pub world: String,
    /// The fingers.
    pub hand: HandGeometry,
    /// The object in the hand.
    pub object: HandObject,
    /// The task's goal position in the hand frame (m), when the world has
    /// one (absent otherwise).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub goal: Option<[f64; 2]>,
    /// Messages refused so far, per key suffix.
    #[serde(default)]
    pub rejected: Rejected,
}

/// The hand's state, every period (`robots/{robot}/state` of a hand).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct HandState {
    /// Period number.
    pub seq: u64,
    /// Robot time (s).
    pub t: f64,
    /// Joint flexion angles (rad), proximal to tip; 0 is straight,
    /// positive closes towards the other finger.
    pub joints: Fingers<[f64; 3]>,
    /// Joint flexion rates (rad/s).
    pub joint_rates: Fingers<[f64; 3]>,
    /// Tendon forces applied (N, `[-10, 0]`, negative pulls): after
    /// clamping and e-stop.
    pub tendons: Fingers<f64>,
    /// Which links touch the object, proximal to tip.
    pub contacts: Fingers<[bool; 3]>,
    /// Normal force of each fingertip on the object (N).
    pub tip_force: Fingers<f64>,
    /// An e-stop is in force: tendons are slack and commands ignored.
    pub estopped: bool,
}

/// Put, client to robot (the rope arm): [`GripperMove`], one action of
/// eq. (14); a new move replaces the one under way.
pub const CMD_MOVE: &str = "cmd/move";
/// Put, robot to clients, every period, and queryable (latest): [`RopeDetection`],
/// the rope's control points as the camera detects them.
pub const ROPE: &str = "rope";
/// Queryable, simulators only: [`RopeReset`] in, [`ArmState`] out; the gripper
/// back home and the rope laid out again.
pub const RESET: &str = "reset";

/// One motion of the rope arm's gripper in its own frame (seed 002, eq. 14):
/// translate by `r` in direction `theta` (from the gripper's heading), then
/// rotate by `phi`; executed as a smooth motion at bounded speed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GripperMove {
    /// The client's number for this move; the state reports it back.
    pub id: u64,
    /// Translation (m), clamped to `±max_translation`.
    pub r: f64,
    /// Direction of the translation (rad) relative to the gripper's heading.
    pub theta: f64,
    /// Rotation (rad), clamped to `±max_rotation`.
    pub phi: f64,
}

/// The rope a rope arm handles, as the world (or an operator) describes it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RopeInfo {
    /// Length (m).
    pub length: f64,
    /// Control points detected along it, `p_0` at the handle to the free end.
    pub control_points: usize,
    /// Standard deviation of each detected coordinate (m).
    pub detection_noise: f64,
}

/// What a rope arm says about itself (reply of `robots/{robot}/info` for
/// `kind: "rope_arm"`). Its frame is the gripper's home: the origin at the
/// gripper, `x` along the handle at home, on the table plane.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RopeArmInfo {
    /// [`INTERFACE_VERSION`].
    pub interface: u32,
    /// The robot's name.
    pub robot: String,
    /// `rope_arm`.
    pub kind: String,
    /// How its clock advances.
    pub clock: ClockMode,
    /// State period (s).
    pub period: f64,
    /// Name of the world (simulator) or site.
    pub world: String,
    /// Length of the rigid handle from the gripper to the rope's end `p_0` (m).
    pub handle: f64,
    /// Largest `|r|` of a move (m).
    pub max_translation: f64,
    /// Largest `|phi|` of a move (rad).
    pub max_rotation: f64,
    /// Peak gripper speed of a translation (m/s).
    pub linear_speed: f64,
    /// Peak gripper angular speed of a rotation (rad/s).
    pub angular_speed: f64,
    /// The working area: the gripper stays within this distance of home (m).
    pub area_radius: f64,
    /// The working area: the gripper's heading stays within this of home (rad).
    pub area_rotation: f64,
    /// The rope.
    pub rope: RopeInfo,
    /// The robot answers `reset` (a simulator); a real arm's rope is laid out by hand.
    pub can_reset: bool,
    /// Messages refused so far, per key suffix.
    #[serde(default)]
    pub rejected: Rejected,
}

/// How the last move went.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct MoveReport {
    /// The move's `id`.
    pub id: u64,
    /// `[r, theta, phi]` as executed: clamped, and cut short at the working
    /// area's edge.
    pub executed: [f64; 3],
    /// The move was clamped or cut short.
    pub clipped: bool,
    /// The gripper has finished it (or it was stopped).
    pub done: bool,
    /// It was stopped before its end (e-stop, an unreadable move, a reset).
    pub stopped: bool,
}

/// The rope arm's state, every period (`robots/{robot}/state` of a rope arm).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct ArmState {
    /// Period number.
    pub seq: u64,
    /// Robot time (s).
    pub t: f64,
    /// The gripper's pose from its home (m, rad).
    pub gripper: Pose,
    /// The gripper is moving.
    pub moving: bool,
    /// The last move received (absent before the first).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last_move: Option<MoveReport>,
    /// An e-stop is in force: the gripper stands and moves are ignored.
    pub estopped: bool,
}

/// The rope's control points, detected (`robots/{robot}/rope`).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
pub struct RopeDetection {
    /// Robot time of the image (s).
    pub t: f64,
    /// `p_0` (at the handle) to the free end, in the arm's frame (m).
    pub points: Vec<[f64; 2]>,
}

/// Lay the rope out again (simulators): the gripper home, the rope continuing
/// the handle.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RopeReset {
    /// The rope's curvature (rad/m, positive counter-clockwise); default: the
    /// world's start.
    #[serde(default)]
    pub curvature: Option<f64>,
}
