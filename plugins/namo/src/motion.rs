//! `NavToPt`, `Grasp` and `Release`: moving the base among the obstacles,
//! closing the grippers on a face, letting go.

use mission_sdk::robot::{LINK_LOST, LinkError, RobotLink, link_outcome};
use mission_sdk::{Context, Outcome, Skill, SkillError};
use namo::control::Pose;
use namo::regions::{Free, Roadmap, Settings};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{base_pose, connect, current_map, default_robot, half_of, object_pose, r3, world_map, wrap};

/// New paths `NavToPt` plans after touching an obstacle before it gives up.
const MAX_REPLANS: u32 = 3;

/// Drives the base to a point along a collision-free path.
#[derive(Debug)]
pub struct NavToPt;

fn default_tolerance() -> f64 {
    0.03
}
fn default_speed() -> f64 {
    0.4
}
fn default_stall() -> f64 {
    4.0
}

/// Parameters of [`NavToPt`].
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NavToPtParams {
    /// The robot's name.
    #[serde(default = "default_robot")]
    pub robot: String,
    /// Goal x (m, world).
    pub x: f64,
    /// Goal y (m, world).
    pub y: f64,
    /// Heading to turn to at the goal (rad); absent: any.
    #[serde(default)]
    pub theta: Option<f64>,
    /// Distance that counts as reached (m).
    #[serde(default = "default_tolerance")]
    pub tolerance: f64,
    /// Cruise speed (m/s).
    #[serde(default = "default_speed")]
    pub speed: f64,
    /// Clearance kept from obstacles beyond the footprint and the
    /// standard [`crate::CLEARANCE`] (m).
    #[serde(default)]
    pub margin: f64,
    /// End with `blocked` after this long (s, robot time) without getting
    /// 1 cm closer.
    #[serde(default = "default_stall")]
    pub stall_after: f64,
}

/// Where the base ended.
#[derive(Debug, Serialize, JsonSchema)]
pub struct NavResult {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Heading (rad).
    pub theta: f64,
    /// Length of the planned path (m).
    pub path_length: f64,
    /// Robot time (s).
    pub t: f64,
}

fn nav_result(link: &RobotLink<'_>, len: f64) -> NavResult {
    let s = link.state();
    NavResult {
        x: r3(s.pose.x),
        y: r3(s.pose.y),
        theta: r3(s.pose.theta),
        path_length: r3(len),
        t: r3(s.t),
    }
}

/// Moves the base off what it touches: forwards or backwards, whichever
/// takes it away from the nearest touched obstacle, for at most 0.6 s.
fn escape(link: &mut RobotLink<'_>, wm: &robot_interface::WorldMap) -> Result<(), LinkError> {
    for _ in 0..30 {
        link.hold_while_paused()?;
        let touched = link.state().contacts.clone();
        if touched.is_empty() {
            break;
        }
        let map = current_map(link, wm);
        let b = base_pose(link);
        // The nearest point of a touched obstacle; the simulator names a
        // wall `wallN` in its own order, so a touched wall is the nearest
        // wall of the map.
        let wall = touched.iter().any(|n| n.starts_with("wall"));
        let away = map
            .obstacles
            .iter()
            .filter(|(n, _)| touched.contains(n))
            .map(|(_, r)| r)
            .chain(map.walls.iter().filter(|_| wall))
            .map(|r| {
                let (c, s) = (r.theta.cos(), r.theta.sin());
                let (dx, dy) = (b.x - r.x, b.y - r.y);
                let (lx, ly) = (c * dx + s * dy, -s * dx + c * dy);
                let (qx, qy) = (lx.clamp(-r.hx, r.hx), ly.clamp(-r.hy, r.hy));
                let (px, py) = (r.x + c * qx - s * qy, r.y + s * qx + c * qy);
                ((b.x - px, b.y - py), (b.x - px).hypot(b.y - py))
            })
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(d, _)| d);
        let v = match away {
            Some((ax, ay)) if ax * b.theta.cos() + ay * b.theta.sin() >= 0.0 => 0.15,
            _ => -0.15,
        };
        link.twist(v, 0.0)?;
        link.tick()?;
    }
    link.stop()?;
    link.tick()?;
    Ok(())
}

/// Turns in place towards `heading` until within `tol`.
fn turn_to(link: &mut RobotLink<'_>, heading: f64, tol: f64, max_w: f64) -> Result<bool, LinkError> {
    let t0 = link.state().t;
    loop {
        link.hold_while_paused()?;
        let err = wrap(heading - link.state().pose.theta);
        if err.abs() < tol {
            link.stop()?;
            return Ok(true);
        }
        if link.state().t - t0 > 10.0 {
            return Ok(false);
        }
        link.twist(0.0, (2.5 * err).clamp(-max_w, max_w))?;
        link.tick()?;
    }
}

/// What [`NavToPt`] reports: the planned path when it (re)plans, the base
/// pose while it drives.
#[derive(Debug, serde::Serialize, schemars::JsonSchema)]
pub struct NavFeedback {
    /// Base pose (x m, y m, heading rad).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub base: Option<[f64; 3]>,
    /// The roadmap path it follows, (x, y) in m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub path: Option<Vec<[f64; 2]>>,
}

impl Skill for NavToPt {
    const NAME: &'static str = "NavToPt";
    const DESCRIPTION: &'static str =
        "Drives to (x, y) along a collision-free roadmap path around the movable obstacles, then turns to theta";
    const OUTCOMES: &'static [&'static str] = &["reached", "no_path", "blocked", LINK_LOST];
    type Params = NavToPtParams;
    type Results = NavResult;
    const FEEDBACK: mission_sdk::FeedbackSchema = mission_sdk::FeedbackSchema::of::<NavFeedback>();

    fn run(p: NavToPtParams, ctx: &mut Context) -> Result<Outcome<NavResult>, SkillError> {
        if !(p.x.is_finite() && p.y.is_finite() && p.tolerance > 0.0 && p.speed > 0.0 && p.margin >= 0.0) {
            return Err(SkillError::msg("x and y must be finite, tolerance and speed positive"));
        }
        let mut link = match connect(ctx, &p.robot) {
            Ok(l) => l,
            Err(e) => return link_outcome(e, None),
        };
        let r = (|| -> Result<Outcome<NavResult>, LinkError> {
            let wm = world_map(ctx, &p.robot)?;
            let mut map = current_map(&link, &wm);
            map.radius += p.margin;
            let rm = Roadmap::build(&map, &Settings::default());
            let max_w = link.info().base.max_w;
            let mut nav = Nav::new(&p, &link, &rm);
            if let Some(ended) = nav.drive(ctx, &mut link, &wm, &rm)? {
                return Ok(ended);
            }
            link.stop()?;
            if let Some(th) = p.theta
                && !turn_to(&mut link, th, 0.01, max_w)?
            {
                return Ok(Outcome::new("blocked")
                    .with_results(nav_result(&link, nav.len))
                    .with_message("could not turn to the heading"));
            }
            link.stop()?;
            link.tick()?;
            Ok(Outcome::new("reached").with_results(nav_result(&link, nav.len)))
        })();
        r.or_else(|e| link_outcome(e, Some(&link)))
    }
}

/// A drive along a roadmap path as [`NavToPt`] runs it.
struct Nav<'p> {
    p: &'p NavToPtParams,
    /// Cruise speed (m/s), within the base's.
    speed: f64,
    max_w: f64,
    /// New paths planned after touching an obstacle.
    replans: u32,
    /// Length of the current path (m).
    len: f64,
    path: Vec<(f64, f64)>,
    free: Free,
    /// The least path left so far (m), and when.
    best: f64,
    best_t: f64,
    /// The waypoint steered to.
    seg: usize,
    ticks: u64,
}

impl<'p> Nav<'p> {
    fn new(p: &'p NavToPtParams, link: &RobotLink<'_>, rm: &Roadmap) -> Self {
        Self {
            p,
            speed: p.speed.min(link.info().base.max_v),
            max_w: link.info().base.max_w,
            replans: 0,
            len: 0.0,
            path: Vec::new(),
            free: rm.free(&[]),
            best: f64::INFINITY,
            best_t: link.state().t,
            seg: 1,
            ticks: 0,
        }
    }

    /// Drives until the base is within the tolerance of the goal (`None`)
    /// or the drive ends otherwise (`no_path`, `blocked`).
    fn drive(
        &mut self,
        ctx: &Context,
        link: &mut RobotLink<'_>,
        wm: &robot_interface::WorldMap,
        rm: &Roadmap,
    ) -> Result<Option<Outcome<NavResult>>, LinkError> {
        let p = self.p;
        loop {
            link.hold_while_paused()?;
            // (Re)plan around the obstacles where they are now: at the
            // start, and after touching one (the base stops rather than
            // shove it along).
            let touching = !link.state().contacts.is_empty();
            if (self.path.is_empty() || touching)
                && let Some(ended) = self.replan(ctx, link, wm, rm, touching)?
            {
                return Ok(Some(ended));
            }
            let b = base_pose(link);
            let goal_d = (p.x - b.x).hypot(p.y - b.y);
            if goal_d <= p.tolerance {
                return Ok(None);
            }
            self.pass_waypoints(rm, b);
            if let Some(ended) = self.stall(link, b)? {
                return Ok(Some(ended));
            }
            self.steer(ctx, link, b, goal_d)?;
        }
    }

    /// A new path from where the base stands, after moving it off what it
    /// touches (`touching`); `blocked` after [`MAX_REPLANS`] of them,
    /// `no_path` when none is clear.
    fn replan(
        &mut self,
        ctx: &Context,
        link: &mut RobotLink<'_>,
        wm: &robot_interface::WorldMap,
        rm: &Roadmap,
        touching: bool,
    ) -> Result<Option<Outcome<NavResult>>, LinkError> {
        let p = self.p;
        if touching {
            link.stop()?;
            self.replans += 1;
            if self.replans > MAX_REPLANS {
                return Ok(Some(
                    Outcome::new("blocked")
                        .with_results(nav_result(link, self.len))
                        .with_message(format!(
                            "still touching {:?} after {MAX_REPLANS} new paths",
                            link.state().contacts
                        )),
                ));
            }
            escape(link, wm)?;
        }
        let mut now = current_map(link, wm);
        now.radius += p.margin;
        self.free = rm.free(&now.rects());
        let here = base_pose(link);
        let Some(route) = rm.route(&self.free, (here.x, here.y), (p.x, p.y)) else {
            return Ok(Some(
                Outcome::new("no_path")
                    .with_results(nav_result(link, self.len))
                    .with_message(format!(
                        "no collision-free path from ({:.2}, {:.2}) to ({:.2}, {:.2})",
                        here.x, here.y, p.x, p.y
                    )),
            ));
        };
        self.path = route;
        self.len = self
            .path
            .windows(2)
            .map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1))
            .sum();
        ctx.feedback(&NavFeedback {
            base: None,
            path: Some(self.path.iter().map(|q| [r3(q.0), r3(q.1)]).collect()),
        });
        self.seg = 1;
        self.best = f64::INFINITY;
        Ok(None)
    }

    /// Pure pursuit on the path: the carrot is the first waypoint farther
    /// than the look-ahead, unless the straight line to the one after it
    /// is not clear (a waypoint at a door's jamb: skipping it early would
    /// cut the corner); a waypoint reached (4 cm) is passed in any case.
    fn pass_waypoints(&mut self, rm: &Roadmap, b: Pose) {
        let path = &self.path;
        while self.seg + 1 < path.len() && {
            let seg = self.seg;
            let d = (path[seg].0 - b.x).hypot(path[seg].1 - b.y);
            d < 0.04 || (d < 0.12 && rm.clear(&self.free, (b.x, b.y), path[seg + 1]))
        } {
            self.seg += 1;
        }
    }

    /// `blocked` when the path left has not shrunk by 1 cm for
    /// `stall_after`. Progress is measured along the path, which may lead
    /// away from the goal first.
    fn stall(&mut self, link: &mut RobotLink<'_>, b: Pose) -> Result<Option<Outcome<NavResult>>, LinkError> {
        let (path, seg) = (&self.path, self.seg);
        let left = (path[seg].0 - b.x).hypot(path[seg].1 - b.y)
            + path[seg..]
                .windows(2)
                .map(|w| (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1))
                .sum::<f64>();
        if left < self.best - 0.01 {
            self.best = left;
            self.best_t = link.state().t;
        } else if link.state().t - self.best_t > self.p.stall_after {
            link.stop()?;
            return Ok(Some(
                Outcome::new("blocked")
                    .with_results(nav_result(link, self.len))
                    .with_message(format!(
                        "no progress for {:.1} s, {left:.2} m of path left; in contact with {:?}",
                        self.p.stall_after,
                        link.state().contacts
                    )),
            ));
        }
        Ok(None)
    }

    /// One period towards the waypoint steered to (slowing down on the
    /// last leg), the base's pose as feedback every 12 periods.
    fn steer(&mut self, ctx: &Context, link: &mut RobotLink<'_>, b: Pose, goal_d: f64) -> Result<(), LinkError> {
        let c = self.path[self.seg];
        let err = wrap((c.1 - b.y).atan2(c.0 - b.x) - b.theta);
        let last = self.seg + 1 == self.path.len();
        let v = if err.abs() > 0.5 {
            0.0
        } else {
            let slow = if last { (goal_d / 0.4).clamp(0.15, 1.0) } else { 1.0 };
            self.speed * err.cos() * slow
        };
        link.twist(v, (3.0 * err).clamp(-self.max_w, self.max_w))?;
        link.tick()?;
        self.ticks += 1;
        if self.ticks.is_multiple_of(12) {
            ctx.feedback(&NavFeedback {
                base: Some([r3(b.x), r3(b.y), r3(b.theta)]),
                path: None,
            });
        }
        Ok(())
    }
}

/// Closes both grippers on an object.
#[derive(Debug)]
pub struct Grasp;

/// Parameters of [`Grasp`].
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GraspParams {
    /// The robot's name.
    #[serde(default = "default_robot")]
    pub robot: String,
    /// The object.
    pub object: String,
    /// Where to hold it: the left and right grasp points (object frame),
    /// e.g. the planned action's `grasp.points`; absent: the face points
    /// nearest to the grippers.
    #[serde(default)]
    pub points: Option<Vec<(f64, f64)>>,
}

/// The grasp made.
#[derive(Debug, Serialize, JsonSchema)]
pub struct GraspResult {
    /// The object held.
    pub object: String,
    /// Grasp points of the left and right gripper (object frame, m).
    pub points: Vec<(f64, f64)>,
}

impl Skill for Grasp {
    const NAME: &'static str = "Grasp";
    const DESCRIPTION: &'static str = "Moves both grippers onto the nearest face points of an object and grasps it";
    const OUTCOMES: &'static [&'static str] = &["grasped", "out_of_reach", LINK_LOST];
    type Params = GraspParams;
    type Results = GraspResult;

    fn run(p: GraspParams, ctx: &mut Context) -> Result<Outcome<GraspResult>, SkillError> {
        let mut link = match connect(ctx, &p.robot) {
            Ok(l) => l,
            Err(e) => return link_outcome(e, None),
        };
        let r = (|| -> Result<Outcome<GraspResult>, LinkError> {
            let wm = world_map(ctx, &p.robot)?;
            let half = half_of(&wm, &p.object).map_err(LinkError::Failed)?;
            if p.points.as_ref().is_some_and(|v| v.len() != 2) {
                return Err(LinkError::Failed(
                    "`points` holds the left and the right grasp point".into(),
                ));
            }
            let t0 = link.state().t;
            // Close in: each gripper towards the nearest point of the face
            // in front of it, for at most 1.5 s.
            loop {
                link.hold_while_paused()?;
                let Some(o) = object_pose(&link, &p.object) else {
                    return Err(LinkError::Failed(format!("the robot does not see `{}`", p.object)));
                };
                let b = base_pose(&link);
                let g = link.state().grippers.clone();
                if g.len() != 2 {
                    return Err(LinkError::Failed("the robot reports no grippers".into()));
                }
                let inv_o = o.inverse();
                let mut twist = [[0.0; 3]; 2];
                let mut worst: f64 = 0.0;
                for (i, gp) in g.iter().enumerate() {
                    let w = b.compose(&Pose::new(gp.x, gp.y, 0.0));
                    let l = inv_o.compose(&w);
                    let (cx, cy) = match &p.points {
                        Some(pts) => pts[i],
                        None => (l.x.clamp(-half.0, half.0), l.y.clamp(-half.1, half.1)),
                    };
                    let d = (l.x - cx).hypot(l.y - cy);
                    worst = worst.max(d);
                    // The target in the base frame.
                    let tw = b.inverse().compose(&o.compose(&Pose::new(cx, cy, 0.0)));
                    let k = 4.0;
                    twist[i] = [
                        (k * (tw.x - gp.x)).clamp(-0.3, 0.3),
                        (k * (tw.y - gp.y)).clamp(-0.3, 0.3),
                        0.0,
                    ];
                }
                if worst < 0.01 || link.state().t - t0 > 1.5 {
                    break;
                }
                link.grippers(twist[0], twist[1])?;
                link.tick()?;
            }
            link.grippers([0.0; 3], [0.0; 3])?;
            link.tick()?;
            match link.grasp(&p.object) {
                Ok(reply) => Ok(Outcome::new("grasped").with_results(GraspResult {
                    object: p.object.clone(),
                    points: reply.points.iter().map(|q| (r3(q.0), r3(q.1))).collect(),
                })),
                Err(LinkError::Failed(m)) => Ok(Outcome::new("out_of_reach").with_message(m)),
                Err(e) => Err(e),
            }
        })();
        r.or_else(|e| link_outcome(e, Some(&link)))
    }
}

/// Lets go of the object and backs away from it.
#[derive(Debug)]
pub struct Release;

fn default_back_off() -> f64 {
    0.15
}

/// Parameters of [`Release`].
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ReleaseParams {
    /// The robot's name.
    #[serde(default = "default_robot")]
    pub robot: String,
    /// The object held.
    pub object: String,
    /// How far the base backs away after letting go (m).
    #[serde(default = "default_back_off")]
    pub back_off: f64,
}

impl Skill for Release {
    const NAME: &'static str = "Release";
    const DESCRIPTION: &'static str = "Opens the grippers and backs the base away";
    const OUTCOMES: &'static [&'static str] = &["released", LINK_LOST];
    type Params = ReleaseParams;
    type Results = mission_sdk::NoResults;

    fn run(p: ReleaseParams, ctx: &mut Context) -> Result<Outcome<mission_sdk::NoResults>, SkillError> {
        let mut link = match connect(ctx, &p.robot) {
            Ok(l) => l,
            Err(e) => return link_outcome(e, None),
        };
        let r = (|| -> Result<Outcome<mission_sdk::NoResults>, LinkError> {
            if let Some(held) = &link.state().grasped
                && held != &p.object
            {
                return Err(LinkError::Failed(format!(
                    "the robot holds `{held}`, not `{}`",
                    p.object
                )));
            }
            link.grippers([0.0; 3], [0.0; 3])?;
            link.release()?;
            let start = base_pose(&link);
            let t0 = link.state().t;
            loop {
                link.hold_while_paused()?;
                let b = base_pose(&link);
                if (b.x - start.x).hypot(b.y - start.y) >= p.back_off || link.state().t - t0 > 5.0 {
                    break;
                }
                link.twist(-0.2, 0.0)?;
                link.tick()?;
            }
            link.stop()?;
            link.tick()?;
            Ok(Outcome::new("released"))
        })();
        r.or_else(|e| link_outcome(e, Some(&link)))
    }
}
