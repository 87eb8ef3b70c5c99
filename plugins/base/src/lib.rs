//! Skills that drive a differential-drive base over the robot interface
//! (`docs/robot-interface.md`). They reach the robot only through the
//! runtime's zenoh session, so the same mission drives the embedded
//! simulator, a `sim serve` process or a real robot driver.
//!
//! | skill | parameters | outcomes | results |
//! |---|---|---|---|
//! | `DriveTo` | `robot`, `x`, `y`, `tolerance`, `speed`, `stall_after` | `reached`, `blocked`, `link_lost` | `x`, `y`, `theta`, `t` |
//! | `Drive` | `robot`, `v`, `w`, `duration` | `done`, `link_lost` | `x`, `y`, `theta`, `t` |
//!
//! While the mission is paused both hold the robot still (zero twist,
//! clock still ticking); when halted they command zero twist before
//! returning.

use std::time::Duration;

use mission_sdk::robot::{LINK_LOST, RobotLink, link_outcome};
use mission_sdk::{Context, FeedbackSchema, Outcome, Skill, SkillError, export_plugin};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

fn default_robot() -> String {
    "base".into()
}
fn default_tolerance() -> f64 {
    0.05
}
fn default_speed() -> f64 {
    0.5
}
fn default_stall() -> f64 {
    3.0
}

/// Where the robot ended up.
#[derive(Debug, Serialize, JsonSchema)]
pub struct PoseResult {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Heading (rad).
    pub theta: f64,
    /// Robot time (s).
    pub t: f64,
}

fn pose_of(link: &RobotLink<'_>) -> PoseResult {
    let s = link.state();
    PoseResult {
        x: s.pose.x,
        y: s.pose.y,
        theta: s.pose.theta,
        t: s.t,
    }
}

/// Millimetre (or milliradian, millisecond) precision for feedback.
/// What [`DriveTo`] reports while it drives.
#[derive(Debug, Serialize, JsonSchema)]
pub struct DriveToFeedback {
    /// Distance left to the target, m.
    pub distance: f64,
    /// Robot time, s.
    pub t: f64,
    /// Base position, m.
    pub x: f64,
    /// Base position, m.
    pub y: f64,
}

/// What [`Drive`] reports while it drives.
#[derive(Debug, Serialize, JsonSchema)]
pub struct DriveFeedback {
    /// Robot time spent driving so far, s.
    pub elapsed: f64,
    /// Robot time, s.
    pub t: f64,
    /// Base position, m.
    pub x: f64,
    /// Base position, m.
    pub y: f64,
}

fn r3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    (a + std::f64::consts::PI).rem_euclid(t) - std::f64::consts::PI
}

/// Drives the base to a point: turn towards it, then drive while steering.
#[derive(Debug)]
pub struct DriveTo;

/// Parameters of [`DriveTo`].
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DriveToParams {
    /// The robot's name (its keys are `robots/NAME/...`).
    #[serde(default = "default_robot")]
    pub robot: String,
    /// Goal x (m, world frame).
    pub x: f64,
    /// Goal y (m, world frame).
    pub y: f64,
    /// Distance to the goal that counts as reached (m).
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// Cruise speed (m/s).
    #[serde(default = "default_speed")]
    pub speed: f64,
    /// End with `blocked` after this long (s, robot time) without getting
    /// 1 cm closer.
    #[serde(default = "default_stall")]
    pub stall_after: f64,
}

impl Skill for DriveTo {
    const NAME: &'static str = "DriveTo";
    const DESCRIPTION: &'static str = "Drives a differential-drive base to (x, y), pushing what is in the way";
    const OUTCOMES: &'static [&'static str] = &["reached", "blocked", LINK_LOST];
    type Params = DriveToParams;
    type Results = PoseResult;
    const FEEDBACK: FeedbackSchema = FeedbackSchema::of::<DriveToFeedback>();

    fn run(p: DriveToParams, ctx: &mut Context) -> Result<Outcome<PoseResult>, SkillError> {
        if !(p.x.is_finite() && p.y.is_finite() && p.tolerance > 0.0 && p.speed > 0.0) {
            return Err(SkillError::msg("x and y must be finite, tolerance and speed positive"));
        }
        let mut link = match RobotLink::connect(ctx, &p.robot, Duration::from_secs(5)) {
            Ok(l) => l,
            Err(e) => return link_outcome(e, None),
        };
        let mut best = f64::INFINITY;
        let mut best_t = link.state().t;
        let mut n = 0u64;
        loop {
            if let Err(e) = link.hold_while_paused() {
                return link_outcome(e, Some(&link));
            }
            let s = link.state().clone();
            let (dx, dy) = (p.x - s.pose.x, p.y - s.pose.y);
            let dist = dx.hypot(dy);
            if dist <= p.tolerance {
                let _ = link.stop();
                let _ = link.tick();
                return Ok(Outcome::new("reached").with_results(pose_of(&link)));
            }
            if dist < best - 0.01 {
                best = dist;
                best_t = s.t;
            } else if s.t - best_t > p.stall_after {
                let _ = link.stop();
                return Ok(Outcome::new("blocked")
                    .with_results(pose_of(&link))
                    .with_message(format!(
                        "no progress for {:.1} s, {dist:.2} m from the goal",
                        p.stall_after
                    )));
            }
            let err = wrap(dy.atan2(dx) - s.pose.theta);
            let w = (3.0 * err).clamp(-link.info().base.max_w, link.info().base.max_w);
            let v = if err.abs() < 0.6 {
                p.speed.min(dist * 1.5 + 0.05) * err.cos()
            } else {
                0.0
            };
            let sent = link.twist(v, w).and_then(|()| link.tick().map(drop));
            if let Err(e) = sent {
                return link_outcome(e, Some(&link));
            }
            n += 1;
            if n.is_multiple_of(25) {
                ctx.feedback(&DriveToFeedback {
                    distance: r3(dist),
                    t: r3(s.t),
                    x: r3(s.pose.x),
                    y: r3(s.pose.y),
                });
            }
        }
    }
}

/// Drives with a fixed twist for a while (robot time).
#[derive(Debug)]
pub struct Drive;

/// Parameters of [`Drive`].
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct DriveParams {
    /// The robot's name.
    #[serde(default = "default_robot")]
    pub robot: String,
    /// Forward speed (m/s).
    #[serde(default)]
    pub v: f64,
    /// Yaw rate (rad/s).
    #[serde(default)]
    pub w: f64,
    /// How long (s, robot time).
    pub duration: f64,
}

impl Skill for Drive {
    const NAME: &'static str = "Drive";
    const DESCRIPTION: &'static str = "Holds a twist (v, w) for `duration` seconds of robot time, then stops";
    const OUTCOMES: &'static [&'static str] = &["done", LINK_LOST];
    type Params = DriveParams;
    type Results = PoseResult;
    const FEEDBACK: FeedbackSchema = FeedbackSchema::of::<DriveFeedback>();

    fn run(p: DriveParams, ctx: &mut Context) -> Result<Outcome<PoseResult>, SkillError> {
        if !(p.v.is_finite() && p.w.is_finite() && p.duration.is_finite() && p.duration >= 0.0) {
            return Err(SkillError::msg("v, w must be finite and duration >= 0"));
        }
        let mut link = match RobotLink::connect(ctx, &p.robot, Duration::from_secs(5)) {
            Ok(l) => l,
            Err(e) => return link_outcome(e, None),
        };
        let mut elapsed = 0.0;
        let mut n = 0u64;
        while elapsed < p.duration {
            if let Err(e) = link.hold_while_paused() {
                return link_outcome(e, Some(&link));
            }
            let t0 = link.state().t;
            let sent = link.twist(p.v, p.w).and_then(|()| link.tick().map(drop));
            if let Err(e) = sent {
                return link_outcome(e, Some(&link));
            }
            elapsed += (link.state().t - t0).max(0.0);
            n += 1;
            if n.is_multiple_of(25) {
                let s = link.state();
                ctx.feedback(&DriveFeedback {
                    elapsed: r3(elapsed),
                    t: r3(s.t),
                    x: r3(s.pose.x),
                    y: r3(s.pose.y),
                });
            }
        }
        let _ = link.stop();
        let _ = link.tick();
        Ok(Outcome::new("done").with_results(pose_of(&link)))
    }
}

export_plugin!(DriveTo, Drive);
