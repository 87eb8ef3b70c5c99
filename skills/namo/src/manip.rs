//! The manipulation planner of Sections IV-B and V-B: grasp points from a
//! grasp angle at the centre of mass (Fig. 4), the model-dependent
//! manipulation policy (eq. 4) that proposes object twists per model class,
//! and a search over grasp, twist and duration that rolls each candidate
//! out with the whole-body controller in the belief world ([`crate::plan`])
//! and keeps the one with the best expected reward, Monte Carlo over the
//! belief.
//!
//! A candidate's duration is not a free parameter to sample: the rollout
//! is checked for an opening every [`Search::check_every`] seconds with the
//! roadmap ([`crate::regions::Roadmap::connected`]), and it ends at the
//! first one, as `Clear` does on the robot (any state that opens the way
//! terminates the action, Section V-C).
//!
//! Beyond the paper: when nothing opens the way from one grasp, a caller
//! may ask for a stroke ([`Plan::staged`], scored by [`way_out`]), and
//! [`hemmed_by`] and [`boxed_in`] say which table stands in a blocker's
//! own way out and whether a pivot cannot open the way at all.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use serde::{Deserialize, Serialize};

use crate::control::{Config, Pose};
use crate::mdp::{RewardParams, manipulation_reward};
use crate::model::{Body, Class, Joint};
use crate::plan::{Manipulation, Rollout, rollout};
use crate::regions::{Free, Rect, Roadmap};

/// What the robot believes about one movable object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Belief {
    /// The object's name.
    pub name: String,
    /// Half extents of its footprint (m).
    pub half: (f64, f64),
    /// Mass (kg).
    pub mass: f64,
    /// The constraint `J_w`.
    pub joint: Joint,
    /// Standard deviation of `(mass, wx, wy, mu_x, mu_y, mu_theta)`; the
    /// Monte Carlo samples are drawn from it.
    pub spread: [f64; 6],
    /// How many model updates it has had (0: the prior).
    pub updates: u32,
    /// Per object-frame axis (x, y): 0 when untried (or the object moved),
    /// 1 when a manipulation along it met resistance and the object did
    /// not move at all, 2 when it held against a probe too (the forces of
    /// a heavy object). A static belief resting on such evidence is tried
    /// again before the way is called blocked ([`Belief::probe`]).
    #[serde(default)]
    pub held: [u8; 2],
    /// Whether it was probed as turning about its fitted joint (see
    /// [`Belief::probe`]).
    #[serde(default)]
    pub turned: bool,
    /// Staged manipulations planned for it in a row (see [`Plan::staged`]);
    /// after [`MAX_STAGES`] the search offers no more.
    #[serde(default)]
    pub stages: u32,
}

/// Staged manipulations planned for one object in a row before the search
/// stops offering them: each must take the object at least
/// [`Search::min_progress`] of the rest of its way to an opening, and this
/// bounds a run whose object does not follow its model.
pub const MAX_STAGES: u32 = 6;

/// The "axis" [`Belief::probe`] returns for a turn about the fitted joint
/// (0 and 1 are the object's x and y).
pub const TURN: usize = 2;

impl Belief {
    /// The prior of an unknown table: unconstrained (rolling casters at
    /// the centre), mass 35 +- 8 kg.
    pub fn prior(name: &str, half: (f64, f64)) -> Self {
        Self {
            name: name.to_string(),
            half,
            mass: 35.0,
            joint: Joint {
                wx: 0.0,
                wy: 0.0,
                mu_x: 0.03,
                mu_y: 0.03,
                mu_theta: 0.0,
            },
            spread: [8.0, 0.05, 0.05, 0.01, 0.01, 0.0],
            updates: 0,
            held: [0; 2],
            turned: false,
            stages: 0,
        }
    }

    /// A static belief worth one more try, with the heaviest plausible
    /// mass (`heavy`) so the try expects (and is allowed) a heavy object's
    /// forces:
    ///
    /// - resting on the object not moving at all under a manipulation
    ///   (`held`): rolling along an axis not yet tried, or else along one
    ///   that held only against the forces of a light object (axis 0: x,
    ///   1: y);
    /// - fitted to an object that did move, a little, about a joint near
    ///   its edge (a wheel's place; the fit put the rotational friction
    ///   over the threshold from a turn too short to tell, or the turn was
    ///   too small to fit at all and only placed the point): turning about
    ///   that joint, once ([`TURN`]), before any axis.
    ///
    /// Returns the axis and the belief; `None` when the belief is not
    /// static or has had every try.
    pub fn probe(&self, heavy: f64) -> Option<(usize, Self)> {
        if self.class() != Class::Static {
            return None;
        }
        let held = self.joint.mu_x.max(self.joint.mu_y).max(1.5 * crate::model::THRESHOLD);
        let mut b = self.clone();
        b.mass = heavy;
        b.spread = [0.0; 6];
        let (wx, wy) = (self.joint.wx / self.half.0, self.joint.wy / self.half.1);
        if !self.turned && wx.hypot(wy) >= 0.5 {
            b.joint = Joint {
                mu_x: held,
                mu_y: held,
                mu_theta: 0.5 * crate::model::THRESHOLD,
                ..self.joint
            };
            return Some((TURN, b));
        }
        if self.held == [0, 0] {
            return None;
        }
        let axis = (0..2)
            .find(|&k| self.held[k] == 0)
            .or_else(|| (0..2).find(|&k| self.held[k] == 1))?;
        let free = 0.03;
        let (mu_x, mu_y) = if axis == 0 { (free, held) } else { (held, free) };
        b.joint = Joint {
            wx: 0.0,
            wy: 0.0,
            mu_x,
            mu_y,
            mu_theta: self.joint.mu_theta,
        };
        Some((axis, b))
    }

    /// Its model class.
    pub fn class(&self) -> Class {
        Class::of(&self.joint)
    }

    /// `n` model samples: the mean first, then draws from the spread
    /// (clipped to physical values).
    pub fn samples(&self, n: usize, rng: &mut ChaCha8Rng) -> Vec<(f64, Joint)> {
        let mut out = vec![(self.mass, self.joint)];
        let mut g = || {
            // Box-Muller.
            let (u, v): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random_range(0.0..1.0));
            (-2.0 * u.ln()).sqrt() * (TAU * v).cos()
        };
        let sd = |x: f64| if x.is_finite() { x } else { 0.0 };
        while out.len() < n {
            let s = self.spread.map(sd);
            let j = self.joint;
            out.push((
                (self.mass + s[0] * g()).clamp(5.0, 150.0),
                Joint {
                    wx: (j.wx + s[1] * g()).clamp(-self.half.0, self.half.0),
                    wy: (j.wy + s[2] * g()).clamp(-self.half.1, self.half.1),
                    mu_x: (j.mu_x + s[3] * g()).max(0.0),
                    mu_y: (j.mu_y + s[4] * g()).max(0.0),
                    mu_theta: (j.mu_theta + s[5] * g()).max(0.0),
                },
            ));
        }
        out.truncate(n);
        out
    }
}

/// The kind of a manipulation, as a person would name it: relative to the
/// face the robot holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// The held face moves into the object's side: away from the robot.
    Push,
    /// The held face comes towards the robot.
    Pull,
    /// Sideways along the held face.
    Slide,
    /// A rotation (about the centre or the constraint).
    Rotate,
}

impl Kind {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Push => "push",
            Self::Pull => "pull",
            Self::Slide => "slide",
            Self::Rotate => "rotate",
        }
    }
}

/// A grasp: both grippers on one face, the base facing it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Grasp {
    /// The grasp angle at the centre of mass (object frame, rad).
    pub angle: f64,
    /// The base's turn from facing the face square on (rad).
    #[serde(default)]
    pub yaw: f64,
    /// How much nearer the face than its rest distance the base stands
    /// (m): a stance hemmed in from behind steps in, the grippers nearer
    /// the body but still in their workspace.
    #[serde(default)]
    pub nearer: f64,
    /// Outward normal of the held face (object frame).
    pub normal: (f64, f64),
    /// Grasp points of the left and right gripper (object frame).
    pub points: [(f64, f64); 2],
    /// Where the base stands to grasp (world).
    pub base: Pose,
}

/// Robot geometry the planner needs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Robot {
    /// Footprint radius (m).
    pub radius: f64,
    /// Forward offset of the grippers at rest (m).
    pub reach: f64,
    /// Lateral offset of each gripper at rest (m).
    pub spread: f64,
    /// Grasp stand-off: how far in front of the face the base's grippers
    /// rest before they close (m).
    pub standoff: f64,
    /// Force cap of each gripper (N).
    pub max_force: f64,
    /// Controller settings.
    pub config: Config,
}

impl Default for Robot {
    fn default() -> Self {
        let config = Config::default();
        let c = config.workspace.centre(true);
        Self {
            radius: 0.3,
            reach: c.0,
            spread: c.1,
            standoff: 0.02,
            max_force: 150.0,
            config,
        }
    }
}

/// Boundary point of a `half`-sized rectangle at `angle` from its centre,
/// and the outward normal of the face it lies on.
pub fn boundary(half: (f64, f64), angle: f64) -> ((f64, f64), (f64, f64)) {
    let (c, s) = (angle.cos(), angle.sin());
    let tx = if c.abs() > 1e-12 {
        half.0 / c.abs()
    } else {
        f64::INFINITY
    };
    let ty = if s.abs() > 1e-12 {
        half.1 / s.abs()
    } else {
        f64::INFINITY
    };
    if tx <= ty {
        ((half.0 * c.signum(), tx * s), (c.signum(), 0.0))
    } else {
        ((ty * c, half.1 * s.signum()), (0.0, s.signum()))
    }
}

/// The grasp at `angle` on an object of `half` at `pose`: the boundary
/// point, moved along its face so both grippers fit on it, with the base
/// standing off the face. `None` when the face is too short for the
/// grippers.
pub fn grasp_at(half: (f64, f64), pose: &Pose, angle: f64, robot: &Robot) -> Option<Grasp> {
    grasp_yawed(half, pose, angle, robot, 0.0)
}

/// As [`grasp_at`], the base turned by `yaw` from facing the face square
/// on (the grasp midpoint still at the middle of the grippers' reach).
pub fn grasp_yawed(half: (f64, f64), pose: &Pose, angle: f64, robot: &Robot, yaw: f64) -> Option<Grasp> {
    grasp_placed(half, pose, angle, robot, yaw, 0.0)
}

/// As [`grasp_yawed`], the base standing `nearer` (m) closer to the face
/// than at rest (see [`Grasp::nearer`]).
pub fn grasp_placed(half: (f64, f64), pose: &Pose, angle: f64, robot: &Robot, yaw: f64, nearer: f64) -> Option<Grasp> {
    let ((bx, by), n) = boundary(half, angle);
    // Along the face: its tangent t, the left of a robot facing -n.
    let t = (n.1, -n.0);
    let face_half = if n.0 != 0.0 { half.1 } else { half.0 };
    // On a face shorter than the grippers' rest spread (a cart's end) the
    // grippers close in, 3 cm from its corners, down to 10 cm from the
    // middle each (their workspace starts at 5 cm).
    let spread = robot.spread.min(face_half - 0.03).min(yawed_spread(robot, yaw));
    if spread < MIN_SPREAD {
        return None;
    }
    let room = face_half - spread;
    let along = bx * t.0 + by * t.1;
    let s = along.clamp(-room.max(0.0), room.max(0.0));
    let (cx, cy) = (bx - along * t.0 + s * t.0, by - along * t.1 + s * t.1);
    let points = [
        (cx + spread * t.0, cy + spread * t.1),
        (cx - spread * t.0, cy - spread * t.1),
    ];
    let heading = (-n.1).atan2(-n.0) + yaw;
    let d = robot.reach + robot.standoff - nearer;
    let base_o = Pose::new(cx - d * heading.cos(), cy - d * heading.sin(), heading);
    Some(Grasp {
        angle,
        yaw,
        nearer,
        normal: n,
        points,
        base: pose.compose(&base_o),
    })
}

/// How far inside the workspace's bounds a yawed grasp puts the grippers
/// (m): the turn's relative heading drifts a little.
const YAW_MARGIN: f64 = 0.03;

/// The widest gripper spread (half the distance between the grippers, m)
/// of a base turned by `yaw` from the face: both grippers lie on the face,
/// either side of the workspace's middle, and a turned base sees them one
/// nearer and one farther, so the spread shrinks until both are
/// [`YAW_MARGIN`] inside the workspace's reach. (Turning brings the
/// grippers nearer the body's midline, never past the far lateral bound;
/// the near one is [`max_yaw`]'s.)
fn yawed_spread(robot: &Robot, yaw: f64) -> f64 {
    let ws = robot.config.workspace;
    let fore = 0.5 * (ws.x.1 - ws.x.0) - YAW_MARGIN;
    let s = yaw.sin().abs();
    if s > 1e-9 { fore / s } else { f64::INFINITY }
}

/// The largest yaw of a grasp's base from its face at which both
/// grippers, at most `spread` from the middle each (the face's room),
/// stay [`YAW_MARGIN`] inside the workspace: about 70 degrees for the
/// default robot on a long face; beyond it the grippers, turned almost in
/// line with the base, come too close to the body.
fn max_yaw(robot: &Robot, spread: f64) -> f64 {
    let ws = robot.config.workspace;
    let fore = 0.5 * (ws.x.1 - ws.x.0) - YAW_MARGIN;
    let near = ws.y.0 + YAW_MARGIN;
    // spread sin(yaw) <= fore (the spread shrinks to it) and then
    // spread cos(yaw) >= near.
    fore.atan2(near).min((near / spread.max(near)).acos())
}

/// A door stance turned more than this (degrees) is offered turned this
/// far too (see [`candidate_grasps`]).
const WIDE_YAW: f64 = 50.0;

/// How much nearer its face a hemmed-in stance steps (m): the grippers
/// then rest 0.1 m nearer the body than the workspace's middle, still
/// 0.15 m inside its near bound.
const NEARER: f64 = 0.1;

/// The narrowest gripper spread of a grasp (m from the middle, each).
const MIN_SPREAD: f64 = 0.1;

/// The base yaw for turning an object about `anchor` (object frame) from
/// grasp `g`: the base heading perpendicular to the line from the anchor
/// to its axle, so the robot and the object can turn about the anchor as
/// one rigid body (a door opener's stance; a differential drive cannot
/// move sideways). Limited to [`max_yaw`] (about 70 degrees), where the
/// grippers, closed in to [`yawed_spread`], stay in reach; 0 when the
/// anchor is too close.
pub fn door_yaw(g: &Grasp, anchor: (f64, f64), robot: &Robot) -> f64 {
    let c = (
        0.5 * (g.points[0].0 + g.points[1].0),
        0.5 * (g.points[0].1 + g.points[1].1),
    );
    let r = (c.0 - anchor.0, c.1 - anchor.1);
    let big_r = r.0.hypot(r.1);
    let d = robot.reach + robot.standoff;
    if big_r <= d {
        return 0.0;
    }
    let alpha = (d / big_r).acos();
    let m = (-g.normal.1).atan2(-g.normal.0);
    let ra = r.1.atan2(r.0);
    let yaw = [ra + alpha, ra - alpha]
        .map(|h| wrap(h - m))
        .into_iter()
        .min_by(|a, b| a.abs().total_cmp(&b.abs()))
        .unwrap_or(0.0);
    let spread = 0.5 * (g.points[0].0 - g.points[1].0).hypot(g.points[0].1 - g.points[1].1);
    let m = max_yaw(robot, spread);
    yaw.clamp(-m, m)
}

fn wrap(a: f64) -> f64 {
    (a + PI).rem_euclid(TAU) - PI
}

/// A candidate manipulation: a grasp and a constant object twist.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Proposal {
    /// The grasp.
    pub grasp: Grasp,
    /// Desired object twist `(vx, vy, w)` at the centre, object frame.
    pub twist: [f64; 3],
    /// What it is.
    pub kind: Kind,
}

/// The model-dependent manipulation policy of Section V-B: the grasp
/// angles and object twists worth trying for a belief.
///
/// - static: none;
/// - unconstrained: the six axis directions `+-vx, +-vy, +-w`, with grasps
///   on every face;
/// - anisotropic: along the free axis and rotation about the joint, grasps
///   on every face;
/// - fixed point: rotation about the anchor only, with the grasp angles of
///   footnote 6 (`+-atan2(sqrt(3)/2, w / 2h)` about the long axis, at the
///   end away from the anchor).
pub fn policy(b: &Belief, speeds: &[f64]) -> (Vec<f64>, Vec<[f64; 3]>) {
    let j = b.joint;
    let r_max = |wx: f64, wy: f64| {
        // Farthest corner from the rotation point.
        [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)]
            .iter()
            .map(|(sx, sy)| (sx * b.half.0 - wx).hypot(sy * b.half.1 - wy))
            .fold(0.0, f64::max)
    };
    let about = |wx: f64, wy: f64, w: f64| [w * wy, -w * wx, w];
    let all_faces: Vec<f64> = (0..16).map(|k| f64::from(k) * TAU / 16.0).collect();
    let mut twists = Vec::new();
    let angles;
    match b.class() {
        Class::Static => return (Vec::new(), Vec::new()),
        Class::Unconstrained => {
            angles = all_faces;
            for &v in speeds {
                let w = v / r_max(0.0, 0.0);
                for t in [
                    [v, 0.0, 0.0],
                    [-v, 0.0, 0.0],
                    [0.0, v, 0.0],
                    [0.0, -v, 0.0],
                    [0.0, 0.0, w],
                    [0.0, 0.0, -w],
                ] {
                    twists.push(t);
                }
            }
        }
        Class::Anisotropic => {
            angles = all_faces;
            let free_x = j.mu_x <= j.mu_y;
            for &v in speeds {
                let w = v / r_max(j.wx, j.wy);
                if free_x {
                    twists.extend([[v, 0.0, 0.0], [-v, 0.0, 0.0]]);
                } else {
                    twists.extend([[0.0, v, 0.0], [0.0, -v, 0.0]]);
                }
                twists.extend([about(j.wx, j.wy, w), about(j.wx, j.wy, -w)]);
            }
        }
        Class::FixedPoint => {
            angles = pivot_grasp_angles(b.half, (j.wx, j.wy));
            for &v in speeds {
                let w = v / r_max(j.wx, j.wy);
                twists.extend([about(j.wx, j.wy, w), about(j.wx, j.wy, -w)]);
            }
        }
    }
    (angles, twists)
}

/// Grasp angles for turning an object of `half` about `anchor` (object
/// frame), wherever the anchor lies: footnote 6's pair, generalised (on the
/// long axis, the side away from the anchor; `+-atan2(sqrt(3)/2, w / 2h)`
/// with `w`, `h` the long and short extents), and on every face the point
/// farthest from the anchor, provided its lever is at least half the
/// farthest corner's (a grasp near the anchor cannot turn the object). The
/// search keeps the grasps the robot can reach and the turning direction
/// the walls allow; which one is best is the reward's to say.
pub fn pivot_grasp_angles(half: (f64, f64), anchor: (f64, f64)) -> Vec<f64> {
    let (wx, wy) = anchor;
    let (long_x, (w, h)) = if half.0 >= half.1 {
        (true, (2.0 * half.0, 2.0 * half.1))
    } else {
        (false, (2.0 * half.1, 2.0 * half.0))
    };
    let a = (3.0_f64.sqrt() / 2.0).atan2(w / (2.0 * h));
    let away = if long_x {
        if wx > 0.0 { PI } else { 0.0 }
    } else if wy > 0.0 {
        -FRAC_PI_2
    } else {
        FRAC_PI_2
    };
    let mut angles = vec![away + a, away - a];
    let lever = |p: (f64, f64)| (p.0 - wx).hypot(p.1 - wy);
    let r_max = [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)]
        .iter()
        .map(|(sx, sy)| lever((sx * half.0, sy * half.1)))
        .fold(0.0, f64::max);
    // Each face's far end from the anchor: the face's corner farther from
    // it, as an angle from the centre (the grasp is clamped onto the face
    // so both grippers fit).
    for (n, t, face, len) in [
        ((1.0, 0.0), (0.0, 1.0), half.0, half.1),
        ((-1.0, 0.0), (0.0, 1.0), half.0, half.1),
        ((0.0, 1.0), (1.0, 0.0), half.1, half.0),
        ((0.0, -1.0), (1.0, 0.0), half.1, half.0),
    ] {
        let ends = [1.0, -1.0].map(|s: f64| (n.0 * face + s * len * t.0 * 0.999, n.1 * face + s * len * t.1 * 0.999));
        let far = if lever(ends[0]) >= lever(ends[1]) {
            ends[0]
        } else {
            ends[1]
        };
        if lever(far) >= 0.5 * r_max {
            let ang = far.1.atan2(far.0);
            if angles.iter().all(|x| wrap(x - ang).abs() > 1e-6) {
                angles.push(ang);
            }
        }
    }
    angles
}

/// Kind of twist `t` for a grasp whose face has outward normal `n`.
pub fn kind_of(t: [f64; 3], n: (f64, f64), at: (f64, f64)) -> Kind {
    if t[2].abs() > 1e-9 {
        return Kind::Rotate;
    }
    // Velocity of the grasp point.
    let (vx, vy) = (t[0] - t[2] * at.1, t[1] + t[2] * at.0);
    let along_n = vx * n.0 + vy * n.1;
    let across = (vx * n.1 - vy * n.0).abs();
    if across > along_n.abs() {
        Kind::Slide
    } else if along_n > 0.0 {
        Kind::Pull
    } else {
        Kind::Push
    }
}

/// Search settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Search {
    /// Object speeds tried (m/s, of the farthest point for rotations).
    pub speeds: [f64; 2],
    /// Longest manipulation considered (s).
    pub max_duration: f64,
    /// Rollout period (s).
    pub dt: f64,
    /// Opening checks along a rollout, every this long (s).
    pub check_every: f64,
    /// Model samples per candidate (the mean belief is the first).
    pub samples: usize,
    /// Candidates (best under the mean belief) given the Monte Carlo
    /// evaluation.
    pub finalists: usize,
    /// The twist ramps up from rest over this long (s): a smooth start, so
    /// the expected forces are those of moving the object, not of a jerk.
    pub ramp: f64,
    /// Extra time added to a plan past its predicted opening (s), so the
    /// robot can finish a motion that lags the prediction.
    pub slack: f64,
    /// Seed of the model sampler.
    pub seed: u64,
    /// Offer a staged plan (see [`Plan::staged`]) when no manipulation
    /// opens the way: off by default, the paper's search, so a caller
    /// tries everything that opens the way in one grasp first.
    pub staged: bool,
    /// A staged plan must cover this share of the way to the pose where
    /// the object, moved on along its twist, leaves the way open.
    pub min_progress: f64,
    /// ... and run at least this long (s).
    pub min_stage: f64,
}

impl Default for Search {
    fn default() -> Self {
        Self {
            speeds: [0.3, 0.4],
            max_duration: 9.0,
            dt: 0.04,
            check_every: 0.25,
            samples: 4,
            finalists: 3,
            ramp: 0.4,
            slack: 1.5,
            seed: 7,
            staged: false,
            min_progress: 0.1,
            min_stage: 1.0,
        }
    }
}

/// The world as one search sees it.
#[derive(Debug, Clone)]
pub struct Scene<'a> {
    /// Roadmap of the walls.
    pub roadmap: &'a Roadmap,
    /// Every movable obstacle now.
    pub rects: &'a [Rect],
    /// Fixed obstacles.
    pub walls: &'a [Rect],
    /// Where the robot is.
    pub robot_at: (f64, f64),
    /// A point of the region to open.
    pub target: (f64, f64),
    /// Value of that region.
    pub value: f64,
    /// Instead of opening the way to `target`: move the object until it
    /// stands this far (m) from every one of these rectangles (another
    /// table it hems in, or the poses that table sweeps through on its way
    /// out, [`hemmed_by`]), making room for that table's own manipulation.
    pub make_room: Option<(Vec<Rect>, f64)>,
}

/// A planned manipulation: what `GetGraspPoint`, `Grasp` and `Clear`
/// execute, with its predicted outcome.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Plan {
    /// The object.
    pub object: String,
    /// Index of the obstacle in the planner's list.
    pub obstacle: usize,
    /// Push, pull, slide or rotate.
    pub kind: Kind,
    /// The belief's class it was planned for.
    pub class: Class,
    /// The grasp.
    pub grasp: Grasp,
    /// Object pose at the start (world).
    pub start: Pose,
    /// Desired object twist (object frame), held for `duration`.
    pub twist: [f64; 3],
    /// How long to manipulate (s), the slack included.
    pub duration: f64,
    /// Predicted time of the opening (s).
    pub opens_at: f64,
    /// Ramp-up time of the twist (s).
    pub ramp: f64,
    /// Period of the predicted trajectories (s).
    pub dt: f64,
    /// Predicted time, force and torque totals up to the opening (eq. 3).
    pub totals: (f64, f64, f64),
    /// Predicted object poses, one per period (mean belief).
    pub object_path: Vec<Pose>,
    /// Predicted base poses.
    pub base_path: Vec<Pose>,
    /// Expected wrist forces per period, object frame (the efference copy).
    pub wrist: Vec<[(f64, f64); 2]>,
    /// Largest expected force on one wrist (N).
    pub max_force: f64,
    /// Expected manipulation reward (eq. 3 without `V_s`), Monte Carlo mean.
    pub reward: f64,
    /// Expected Q-value: the reward plus the reached region's value, times
    /// the fraction of samples that opened it.
    pub q: f64,
    /// Fraction of model samples whose rollout opened the way.
    pub success: f64,
    /// Value of the region it opens.
    pub value: f64,
    /// A point of that region: `Clear` stops when it can be reached.
    pub target: (f64, f64),
    /// That region's id in the planner call that chose the plan.
    #[serde(default)]
    pub region: usize,
    /// A probe: planned on a hypothetical belief (a table believed static
    /// from one held axis, tried along the other), so its recording must
    /// update the belief even when it opens the way.
    #[serde(default)]
    pub probe: bool,
    /// A staged plan: no manipulation from one grasp opens the way, so this
    /// one takes the object as far out of it as it can go (until the table
    /// or the base would hit something, or the arms leave their
    /// workspace); `Clear` runs it for its whole duration and the replan
    /// after it grasps again from where the object then stands (a door
    /// opened in two or three strokes). Its `success` is the share it
    /// covers of the object's way to an opening.
    #[serde(default)]
    pub staged: bool,
}

/// Twist `t` at time `at` of a manipulation that ramps up over `ramp`.
pub fn ramped(t: [f64; 3], at: f64, ramp: f64) -> [f64; 3] {
    let k = if ramp > 0.0 { (at / ramp).clamp(0.0, 1.0) } else { 1.0 };
    t.map(|x| x * k)
}

impl Plan {
    /// The desired object twist at time `t` of the manipulation.
    pub fn twist_at(&self, t: f64) -> [f64; 3] {
        if t > self.duration {
            [0.0; 3]
        } else {
            ramped(self.twist, t, self.ramp)
        }
    }
}

/// The outcome of one rollout against the scene.
struct Scored {
    /// Periods until the opening (None: never opened).
    opens: Option<usize>,
    /// Periods until the rollout became invalid (collision, workspace).
    valid_until: usize,
    rollout: Rollout,
}

fn rect_at(half: (f64, f64), p: &Pose) -> Rect {
    Rect {
        x: p.x,
        y: p.y,
        theta: p.theta,
        hx: half.0,
        hy: half.1,
    }
}

/// Checks rollout `r` of a table of `half` against the scene every
/// `check_every`: valid while the table clears the walls and `others` and
/// the base clears them too; open once the base reaches the target with
/// the table where it is (`fixed`: the roadmap with `others` in place),
/// and still at the next check. Validity is checked on past the opening
/// for `slack` periods, as far as a plan's slack could take the robot.
fn score(
    scene: &Scene<'_>,
    fixed: &Free,
    others: &[Rect],
    half: (f64, f64),
    r: Rollout,
    s: &Search,
    slack: usize,
) -> Scored {
    let every = ((s.check_every / s.dt).round() as usize).max(1);
    let periods = r.wrist.len();
    let mut valid_until = periods;
    let mut opens = None;
    let mut tentative = None;
    let mut k = every;
    while k <= periods {
        let o = rect_at(half, &r.object[k]);
        let b = r.base[k];
        let hits = scene.walls.iter().chain(others).any(|w| o.overlaps(w))
            || scene
                .walls
                .iter()
                .chain(others)
                .any(|w| w.distance((b.x, b.y)) < scene.roadmap.radius);
        if hits || r.workspace_until.is_some_and(|u| u < k) {
            valid_until = k.saturating_sub(every);
            break;
        }
        match opens {
            None => {
                let done = match &scene.make_room {
                    Some((away, d)) => away.iter().all(|r| o.gap(r) >= *d),
                    None => {
                        let free = scene.roadmap.free_with(fixed, &o);
                        scene.roadmap.connected(&free, (b.x, b.y), scene.target)
                    }
                };
                // An opening counts once it holds at the next check too: a
                // way that opens for one instant (a corner sweeping past a
                // gap barely wider than the robot) closes again under a
                // centimetre of error, and `Clear` would stop the robot in
                // a pocket.
                match (done, tentative) {
                    (true, Some(at)) => opens = Some(at),
                    (true, None) if scene.make_room.is_some() => opens = Some(k),
                    (true, None) => tentative = Some(k),
                    (false, _) => tentative = None,
                }
            }
            Some(at) if k >= at + slack => break,
            Some(_) => {}
        }
        k += every;
    }
    Scored {
        opens,
        valid_until,
        rollout: r,
    }
}

/// The totals of eq. (3) over the first `n` periods of a rollout.
fn totals_until(r: &Rollout, grasp: &[(f64, f64); 2], n: usize, dt: f64) -> (f64, f64, f64) {
    r.wrist.iter().take(n).fold((0.0, 0.0, 0.0), |acc, w| {
        let f = w[0].0.hypot(w[0].1) + w[1].0.hypot(w[1].1);
        let tau: f64 = w.iter().zip(grasp).map(|(w, p)| p.0 * w.1 - p.1 * w.0).sum();
        (acc.0 + dt, acc.1 + f * dt, acc.2 + tau.abs() * dt)
    })
}

/// Searches manipulations of obstacle `obstacle` (believed `b`, now at
/// `pose`) that open the way to `scene.target`, and returns the best
/// (`None` when nothing the policy proposes opens it) and the rollouts
/// spent.
pub fn search(
    scene: &Scene<'_>,
    obstacle: usize,
    b: &Belief,
    pose: &Pose,
    robot: &Robot,
    p: &RewardParams,
    s: &Search,
) -> (Option<Plan>, usize) {
    let (_, twists) = policy(b, &s.speeds);
    if twists.is_empty() {
        return (None, 0);
    }
    let here = scene.roadmap.free(scene.rects);
    let others: Vec<Rect> = scene
        .rects
        .iter()
        .enumerate()
        .filter(|(k, _)| *k != obstacle)
        .map(|(_, r)| *r)
        .collect();
    let fixed = scene.roadmap.free(&others);
    // Reachable grasps, one per stance.
    let mut grasps: Vec<Grasp> = Vec::new();
    for g in candidate_grasps(b, pose, robot, s) {
        let Some(g) = stepped_in(scene, b.half, pose, robot, g) else {
            continue;
        };
        let at = (g.base.x, g.base.y);
        if !same_stance(&grasps, &g) && scene.roadmap.route(&here, scene.robot_at, at).is_some() {
            grasps.push(g);
        }
    }
    let body = Body {
        half: b.half,
        mass: b.mass,
    };
    let periods = (s.max_duration / s.dt).round() as usize;
    let make = |g: &Grasp, twist: [f64; 3], mass: f64, joint: Joint, n: usize| Manipulation {
        body: Body { mass, ..body },
        joint,
        object: *pose,
        base: g.base,
        grasp: g.points,
        plan: (0..n).map(|i| ramped(twist, (i + 1) as f64 * s.dt, s.ramp)).collect(),
        dt: s.dt,
        max_force: robot.max_force,
        config: robot.config,
    };
    let mut rollouts = 0;
    // Stage 1: every proposal under the mean belief.
    let slack = (s.slack / s.dt).round() as usize;
    // (reward, proposal, periods to the opening, periods it stays valid).
    let mut ranked: Vec<(f64, Proposal, usize, usize)> = Vec::new();
    // Those that open nothing but stay valid long enough to be a stage.
    let min_stage = (s.min_stage / s.dt).round() as usize;
    let mut partial: Vec<(Grasp, [f64; 3], Scored)> = Vec::new();
    for g in &grasps {
        for &t in &twists {
            let r = rollout(&make(g, t, b.mass, b.joint, periods));
            rollouts += 1;
            let sc = score(scene, &fixed, &others, b.half, r, s, slack);
            let Some(n) = sc.opens else {
                if sc.valid_until >= min_stage {
                    partial.push((*g, t, sc));
                }
                continue;
            };
            let reward = manipulation_reward(p, totals_until(&sc.rollout, &g.points, n, s.dt));
            let mid = (
                0.5 * (g.points[0].0 + g.points[1].0),
                0.5 * (g.points[0].1 + g.points[1].1),
            );
            ranked.push((
                reward,
                Proposal {
                    grasp: *g,
                    twist: t,
                    kind: kind_of(t, g.normal, mid),
                },
                n,
                sc.valid_until,
            ));
        }
    }
    if ranked.is_empty() {
        if s.staged && scene.make_room.is_none() && b.stages < MAX_STAGES {
            return (staged(scene, obstacle, b, pose, partial, p, s), rollouts);
        }
        return (None, rollouts);
    }
    ranked.sort_by(|a, b| b.0.total_cmp(&a.0));
    ranked.truncate(s.finalists.max(1));
    // Stage 2: Monte Carlo over the belief for the finalists.
    let mut rng = ChaCha8Rng::seed_from_u64(s.seed ^ (obstacle as u64).wrapping_mul(0x9e37_79b9));
    let models = b.samples(s.samples.max(1), &mut rng);
    let mut best: Option<Plan> = None;
    for (_, prop, n_mean, valid) in ranked {
        // The slack stops where the predicted motion would hit something.
        let n_plan = (n_mean + slack).min(periods).min(valid.max(n_mean));
        let (mut reward_sum, mut opened, mut mean_rollout) = (0.0, 0usize, None);
        for (i, &(mass, joint)) in models.iter().enumerate() {
            let r = rollout(&make(&prop.grasp, prop.twist, mass, joint, n_plan));
            rollouts += 1;
            let sc = score(scene, &fixed, &others, b.half, r, s, 0);
            let n = sc.opens.unwrap_or(sc.valid_until.min(n_plan));
            reward_sum += manipulation_reward(p, totals_until(&sc.rollout, &prop.grasp.points, n, s.dt));
            if sc.opens.is_some() {
                opened += 1;
            }
            if i == 0 {
                mean_rollout = Some(sc.rollout);
            }
        }
        let m = models.len() as f64;
        let reward = reward_sum / m;
        let success = opened as f64 / m;
        let q = reward + p.gamma * scene.value * success;
        if best.as_ref().is_some_and(|b| b.q >= q) {
            continue;
        }
        let r = mean_rollout.unwrap_or_default();
        best = Some(Plan {
            object: b.name.clone(),
            obstacle,
            kind: prop.kind,
            class: b.class(),
            grasp: prop.grasp,
            start: *pose,
            twist: prop.twist,
            duration: n_plan as f64 * s.dt,
            opens_at: n_mean as f64 * s.dt,
            ramp: s.ramp,
            dt: s.dt,
            totals: totals_until(&r, &prop.grasp.points, n_mean, s.dt),
            max_force: r.max_wrist,
            object_path: r.object,
            base_path: r.base,
            wrist: r.wrist,
            reward,
            q,
            success,
            value: scene.value,
            target: scene.target,
            region: 0,
            probe: false,
            staged: false,
        });
    }
    (best, rollouts)
}

/// The grasps worth trying on an object believed `b` at `pose`: the
/// policy's angles (in a staged search, five more along every face: a
/// stroke may start from any stance, since a turn half done leaves the far
/// ends against a wall or the next table), the base turned for a door
/// stance on a fixed point (clamping onto a face maps several angles to
/// one stance: see [`same_stance`]).
fn candidate_grasps(b: &Belief, pose: &Pose, robot: &Robot, s: &Search) -> Vec<Grasp> {
    let (mut angles, _) = policy(b, &s.speeds);
    if s.staged {
        for (n, t, face, len) in [
            ((1.0, 0.0), (0.0, 1.0), b.half.0, b.half.1),
            ((-1.0, 0.0), (0.0, 1.0), b.half.0, b.half.1),
            ((0.0, 1.0), (1.0, 0.0), b.half.1, b.half.0),
            ((0.0, -1.0), (1.0, 0.0), b.half.1, b.half.0),
        ] {
            for f in [-0.6, -0.3, 0.0, 0.3, 0.6] {
                let p: (f64, f64) = (n.0 * face + f * len * t.0, n.1 * face + f * len * t.1);
                let ang = p.1.atan2(p.0);
                if angles.iter().all(|x| wrap(x - ang).abs() > 1e-6) {
                    angles.push(ang);
                }
            }
        }
    }
    let mut grasps: Vec<Grasp> = Vec::new();
    for a in angles {
        let Some(g) = grasp_at(b.half, pose, a, robot) else {
            continue;
        };
        if b.class() != Class::FixedPoint {
            grasps.push(g);
            continue;
        }
        // The door stance, and where it turns the base past
        // [`WIDE_YAW`], that yaw too: a stance so turned stands farther
        // to the side (often in a wall or by the next table), and one
        // turned less still carries the object part of the way.
        let yaw = door_yaw(&g, (b.joint.wx, b.joint.wy), robot);
        let wide = WIDE_YAW.to_radians();
        let yaws = if yaw.abs() > wide {
            vec![yaw.clamp(-wide, wide), yaw]
        } else {
            vec![yaw]
        };
        for yaw in yaws {
            grasps.push(grasp_yawed(b.half, pose, a, robot, yaw).unwrap_or(g));
        }
    }
    grasps
}

/// Grasp `g` of an object of `half` at `pose` with a clear stance
/// ([`stance_clear`]): `g` itself, or, when its stance is too close to a
/// wall or a table behind it, its base stepped [`NEARER`] the face;
/// `None` when neither is clear.
fn stepped_in(scene: &Scene<'_>, half: (f64, f64), pose: &Pose, robot: &Robot, g: Grasp) -> Option<Grasp> {
    if stance_clear(scene, (g.base.x, g.base.y), robot) {
        return Some(g);
    }
    grasp_placed(half, pose, g.angle, robot, g.yaw, NEARER).filter(|n| stance_clear(scene, (n.base.x, n.base.y), robot))
}

/// Whether grasp `g`'s stance is within 5 cm and 0.05 rad of one in `gs`.
fn same_stance(gs: &[Grasp], g: &Grasp) -> bool {
    gs.iter()
        .any(|h| (h.base.x - g.base.x).hypot(h.base.y - g.base.y) < 0.05 && (h.base.theta - g.base.theta).abs() < 0.05)
}

/// Whether the base can stand at `at`: a centimetre to spare beyond the
/// footprint from every wall and table (`GetGraspPoint` checks the stance
/// again on the object where it stands then, and a stance at exactly the
/// footprint's distance from a wall passes one check and fails the other).
fn stance_clear(scene: &Scene<'_>, at: (f64, f64), robot: &Robot) -> bool {
    scene
        .walls
        .iter()
        .chain(scene.rects)
        .all(|w| w.distance(at) >= robot.radius + STANCE_SPARE)
}

/// Spare room of a stance beyond the footprint (m).
const STANCE_SPARE: f64 = 0.01;

/// The tables that stand where the robot would stand to manipulate
/// `obstacle` (believed `b`, at `pose`) as its policy does: each stance of
/// [`candidate_grasps`] that is clear of the walls and of the obstacle,
/// too close to exactly one other table, and reachable with that table
/// gone, as that table and the stance (a point). Moving the table off the
/// stance lets the blocker be grasped there.
pub fn stance_hemmed_by(
    scene: &Scene<'_>,
    obstacle: usize,
    b: &Belief,
    pose: &Pose,
    robot: &Robot,
    s: &Search,
) -> Vec<(usize, Rect)> {
    let mut out: Vec<(usize, Rect)> = Vec::new();
    let mut seen: Vec<Grasp> = Vec::new();
    for g in candidate_grasps(b, pose, robot, s) {
        if same_stance(&seen, &g) {
            continue;
        }
        seen.push(g);
        let at = (g.base.x, g.base.y);
        let near = |w: &Rect| w.distance(at) < robot.radius + STANCE_SPARE;
        if scene.walls.iter().any(near) {
            continue;
        }
        let hit: Vec<usize> = (0..scene.rects.len()).filter(|&k| near(&scene.rects[k])).collect();
        let [q] = hit[..] else {
            continue;
        };
        if q == obstacle {
            continue;
        }
        let without: Vec<Rect> = (0..scene.rects.len())
            .filter(|&j| j != q)
            .map(|j| scene.rects[j])
            .collect();
        if scene
            .roadmap
            .route(&scene.roadmap.free(&without), scene.robot_at, at)
            .is_some()
        {
            out.push((
                q,
                Rect {
                    x: at.0,
                    y: at.1,
                    theta: 0.0,
                    hx: 1e-3,
                    hy: 1e-3,
                },
            ));
        }
    }
    out
}

/// The pose of an object at `pose` after moving for `tau` seconds with the
/// constant body twist `t` (object frame): exact, a rotation about the
/// twist's instantaneous centre, or a translation.
pub fn moved(pose: &Pose, t: [f64; 3], tau: f64) -> Pose {
    let [vx, vy, w] = t;
    let a = w * tau;
    let (dx, dy) = if w.abs() > 1e-9 {
        (
            (vx * a.sin() - vy * (1.0 - a.cos())) / w,
            (vx * (1.0 - a.cos()) + vy * a.sin()) / w,
        )
    } else {
        (vx * tau, vy * tau)
    };
    pose.compose(&Pose::new(dx, dy, a))
}

/// Where an object moving on its own along a twist ends ([`way_out`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Way {
    /// The way opens after this long (s).
    Opens(f64),
    /// It hits a wall first.
    Wall,
    /// It hits this table first (index into the scene's rectangles).
    Table(usize),
    /// Neither, within half a turn or 3 m.
    Never,
}

/// Moves obstacle `obstacle` (of `half`, at `pose`) on its own along body
/// twist `t`, the robot left out, every [`Search::check_every`] of it,
/// until the way from `scene.robot_at` to `scene.target` opens or it hits
/// a wall or a table (tables in `through` are taken away: they are to be
/// moved; tables in `past` it passes through, but they still stand in the
/// way: they are to be moved out of the poses it sweeps). Returns how it
/// ends and the poses it swept through.
#[allow(clippy::too_many_arguments)]
pub fn way_out(
    scene: &Scene<'_>,
    obstacle: usize,
    half: (f64, f64),
    pose: &Pose,
    t: [f64; 3],
    through: &[usize],
    past: &[usize],
    s: &Search,
) -> (Way, Vec<Rect>) {
    let standing: Vec<(usize, Rect)> = scene
        .rects
        .iter()
        .copied()
        .enumerate()
        .filter(|(k, _)| *k != obstacle && !through.contains(k))
        .collect();
    let fixed = scene
        .roadmap
        .free(&standing.iter().map(|(_, r)| *r).collect::<Vec<_>>());
    let rest: Vec<(usize, Rect)> = standing.into_iter().filter(|(k, _)| !past.contains(k)).collect();
    let speed = t[0].hypot(t[1]);
    let horizon = if t[2].abs() > 1e-9 {
        PI / t[2].abs()
    } else {
        3.0 / speed.max(1e-9)
    };
    let mut swept = Vec::new();
    let mut tau = s.check_every;
    while tau <= horizon {
        let o = rect_at(half, &moved(pose, t, tau));
        if scene.walls.iter().any(|w| o.overlaps(w)) {
            return (Way::Wall, swept);
        }
        if let Some((k, _)) = rest.iter().find(|(_, r)| o.overlaps(r)) {
            return (Way::Table(*k), swept);
        }
        swept.push(o);
        let free = scene.roadmap.free_with(&fixed, &o);
        if scene.roadmap.connected(&free, scene.robot_at, scene.target) {
            return (Way::Opens(tau), swept);
        }
        tau += s.check_every;
    }
    (Way::Never, swept)
}

/// Tables that stand in the way of obstacle `obstacle`'s own way out: for
/// each twist its policy proposes (believed `b`, now at `pose`), when the
/// object moving on its own ([`way_out`]) first meets another table, that
/// table is returned with the poses the object sweeps through (`(index
/// into scene.rects, rectangles)`), so it can be moved out of them first:
/// until the way opens with that table gone, or, when that table blocks
/// the way by itself (a second pivot in the same doorway), through it
/// until the way opens around it. Nothing for a twist whose way does not
/// open either way. A fixed-point table turning about its wheel into a
/// desk beside it is the common case; which tables to move is the
/// caller's.
pub fn hemmed_by(scene: &Scene<'_>, obstacle: usize, b: &Belief, pose: &Pose, s: &Search) -> Vec<(usize, Vec<Rect>)> {
    let (_, twists) = policy(b, &s.speeds);
    let mut out: Vec<(usize, Vec<Rect>)> = Vec::new();
    for t in twists {
        let (Way::Table(k), _) = way_out(scene, obstacle, b.half, pose, t, &[], &[], s) else {
            continue;
        };
        if out.iter().any(|(q, _)| *q == k) {
            continue;
        }
        // A table that separates nothing is gone once moved: the poses
        // swept until the way opens without it. One that blocks the way
        // itself still stands in it after it has made room: the poses swept
        // through it until the way opens around it.
        let without: Vec<Rect> = (0..scene.rects.len())
            .filter(|&j| j != k)
            .map(|j| scene.rects[j])
            .collect();
        let blocks = scene
            .roadmap
            .connected(&scene.roadmap.free(&without), scene.robot_at, scene.target);
        let (through, past): (&[usize], &[usize]) = if blocks { (&[], &[k]) } else { (&[k], &[]) };
        if let (Way::Opens(_), swept) = way_out(scene, obstacle, b.half, pose, t, through, past, s) {
            out.push((k, swept));
        }
    }
    out
}

/// Whether a fixed-point obstacle `obstacle` (believed `b`, at `pose`)
/// cannot open the way whatever the robot does: its only motion is the
/// turn about its wheel, and turned on its own either way it meets a wall
/// or a table for which `fixed` is true (believed static) before the way
/// opens. That settles it on the learned joint: it is boxed in. `None`
/// when a turn opens the way or meets a table that could be moved, or the
/// belief is not fixed-point (the policy's twists are not every motion of
/// the other classes); else what each way meets, once each.
pub fn boxed_in(
    scene: &Scene<'_>,
    obstacle: usize,
    b: &Belief,
    pose: &Pose,
    fixed: &[bool],
    s: &Search,
) -> Option<Vec<Way>> {
    if b.class() != Class::FixedPoint {
        return None;
    }
    let (_, twists) = policy(b, &s.speeds);
    let mut met = Vec::new();
    for t in twists {
        let (way, _) = way_out(scene, obstacle, b.half, pose, t, &[], &[], s);
        match way {
            Way::Wall => {}
            Way::Table(k) if fixed.get(k) == Some(&true) => {}
            _ => return None,
        }
        if !met.contains(&way) {
            met.push(way);
        }
    }
    Some(met)
}

/// How far along twist `t` (in seconds of it) the object went from `from`
/// to `to`: the turned angle over the twist's rate, or the displacement
/// along its velocity over its speed.
fn progress_along(from: &Pose, to: &Pose, t: [f64; 3]) -> f64 {
    if t[2].abs() > 1e-9 {
        wrap(to.theta - from.theta) / t[2]
    } else {
        let (c, s) = (from.theta.cos(), from.theta.sin());
        let v = (c * t[0] - s * t[1], s * t[0] + c * t[1]);
        ((to.x - from.x) * v.0 + (to.y - from.y) * v.1) / (v.0 * v.0 + v.1 * v.1)
    }
}

/// The best stage among the rollouts that open nothing (`partial`): for
/// each twist, how long the object alone would have to follow it to leave
/// the way open ([`way_out`]); a rollout along a twist that opens it
/// is worth the share of that way it covers before it stops being valid
/// (the table or the base would hit something, or the arms leave their
/// workspace). The largest share wins, if it is at least
/// [`Search::min_progress`]. Planned on the mean belief; the replan after
/// it corrects what the model got wrong.
#[allow(clippy::too_many_arguments)]
fn staged(
    scene: &Scene<'_>,
    obstacle: usize,
    b: &Belief,
    pose: &Pose,
    partial: Vec<(Grasp, [f64; 3], Scored)>,
    p: &RewardParams,
    s: &Search,
) -> Option<Plan> {
    let mut opening: Vec<([f64; 3], Option<f64>)> = Vec::new();
    let mut best: Option<(f64, f64, Grasp, [f64; 3], Scored)> = None;
    for (g, t, sc) in partial {
        let tau = match opening.iter().find(|(u, _)| *u == t) {
            Some((_, tau)) => *tau,
            None => {
                let tau = match way_out(scene, obstacle, b.half, pose, t, &[], &[], s).0 {
                    Way::Opens(tau) => Some(tau),
                    _ => None,
                };
                opening.push((t, tau));
                tau
            }
        };
        let Some(tau) = tau else { continue };
        let n = sc.valid_until;
        let share = (progress_along(pose, &sc.rollout.object[n], t) / tau).min(1.0);
        let reward = manipulation_reward(p, totals_until(&sc.rollout, &g.points, n, s.dt));
        if share < s.min_progress || best.as_ref().is_some_and(|(bs, br, ..)| (*bs, *br) >= (share, reward)) {
            continue;
        }
        best = Some((share, reward, g, t, sc));
    }
    let (share, reward, g, t, sc) = best?;
    let n = sc.valid_until;
    let mid = (
        0.5 * (g.points[0].0 + g.points[1].0),
        0.5 * (g.points[0].1 + g.points[1].1),
    );
    let mut r = sc.rollout;
    r.object.truncate(n + 1);
    r.base.truncate(n + 1);
    r.wrist.truncate(n);
    let max_force = r.wrist.iter().flatten().map(|w| w.0.hypot(w.1)).fold(0.0, f64::max);
    Some(Plan {
        object: b.name.clone(),
        obstacle,
        kind: kind_of(t, g.normal, mid),
        class: b.class(),
        grasp: g,
        start: *pose,
        twist: t,
        duration: n as f64 * s.dt,
        opens_at: n as f64 * s.dt,
        ramp: s.ramp,
        dt: s.dt,
        totals: totals_until(&r, &g.points, n, s.dt),
        max_force,
        object_path: r.object,
        base_path: r.base,
        wrist: r.wrist,
        reward,
        // A stage is worth the share of the way it covers, a step further
        // off than an opening (one more action before the region).
        q: reward + p.gamma * p.gamma * scene.value * share,
        success: share,
        value: scene.value,
        target: scene.target,
        region: 0,
        probe: false,
        staged: true,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn boundary_points_lie_on_the_face_the_angle_hits() {
        let half = (0.35, 0.7);
        let (p, n) = boundary(half, 0.0);
        assert_eq!((p, n), ((0.35, 0.0), (1.0, 0.0)));
        let (p, n) = boundary(half, FRAC_PI_2);
        assert!((p.0).abs() < 1e-9 && (p.1 - 0.7).abs() < 1e-9 && n == (0.0, 1.0));
        // Footnote 6 for a 1.4 x 0.7 table lying along x: 40.9 degrees
        // reaches the long face at 0.404 m from the centre.
        let a = (3.0_f64.sqrt() / 2.0).atan2(1.4 / 1.4);
        let (p, n) = boundary((0.7, 0.35), a);
        assert!((p.0 - 0.404).abs() < 1e-3 && n == (0.0, 1.0), "{p:?}");
    }

    #[test]
    fn a_grasp_puts_both_grippers_on_the_face_and_the_base_in_front() {
        let r = Robot::default();
        let g = grasp_at((0.45, 0.45), &Pose::new(1.0, 0.0, 0.0), PI, &r).unwrap();
        // The west face, the base west of it facing east.
        assert!((g.base.x - (1.0 - 0.45 - r.reach - r.standoff)).abs() < 1e-9);
        assert!(g.base.theta.abs() < 1e-9);
        // Left gripper (y > 0 for a robot facing east) at +spread.
        assert!((g.points[0].1 - r.spread).abs() < 1e-9 && (g.points[1].1 + r.spread).abs() < 1e-9);
        assert!(g.points.iter().all(|p| (p.0 + 0.45).abs() < 1e-9));
        // A face shorter than the grippers' spread is held with them
        // closer together, 3 cm from its corners; one under 26 cm cannot be
        // held.
        let g = grasp_at((0.45, 0.2), &Pose::default(), PI, &r).expect("a narrow face");
        assert!((g.points[0].1 - 0.17).abs() < 1e-9 && (g.points[1].1 + 0.17).abs() < 1e-9);
        assert!(grasp_at((0.45, 0.12), &Pose::default(), PI, &r).is_none());
    }

    /// Exp. 1's long table: a locked wheel at its north-west corner.
    /// A locked wheel at `(wx, wy)`: the simulator's braked caster's
    /// coefficients.
    fn locked_wheel(wx: f64, wy: f64) -> Joint {
        Joint {
            wx,
            wy,
            mu_x: 2.5,
            mu_y: 2.5,
            mu_theta: 0.2,
        }
    }

    fn exp1_pivot() -> Joint {
        locked_wheel(-0.315, 0.63)
    }

    #[test]
    fn the_policy_follows_the_model_class() {
        let mut b = Belief::prior("t", (0.35, 0.7));
        let (a, t) = policy(&b, &[0.2]);
        assert_eq!((a.len(), t.len()), (16, 6));
        b.joint = exp1_pivot();
        let (a, t) = policy(&b, &[0.2]);
        assert_eq!(t.len(), 2);
        // Rotation about the anchor: the anchor's velocity is zero.
        for tw in t {
            let (vx, vy) = (tw[0] - tw[2] * 0.63, tw[1] + tw[2] * -0.315);
            assert!(vx.abs() < 1e-12 && vy.abs() < 1e-12);
        }
        // Footnote 6's pair about -y (away from the anchor at +y): both on
        // the long faces near the south end; then each face's far end.
        for &ang in &a[..2] {
            let (p, n) = boundary(b.half, ang);
            assert!(n.1 == 0.0 && (p.1 + 0.404).abs() < 1e-3, "{p:?} {n:?}");
        }
        let far: Vec<_> = a[2..].iter().map(|&ang| boundary(b.half, ang)).collect();
        assert!(
            far.iter().all(|(p, _)| (p.0 + 0.315).hypot(p.1 - 0.63) > 0.7),
            "{far:?}"
        );
        assert!(
            far.iter().any(|(_, n)| *n == (0.0, -1.0)),
            "the far short face: {far:?}"
        );
        b.joint.mu_theta = 2.5;
        assert!(policy(&b, &[0.2]).1.is_empty(), "static: no manipulation");
    }

    #[test]
    fn pivot_grasps_lie_away_from_the_anchor_at_every_corner() {
        let half = (0.35, 0.7);
        for (sx, sy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            let anchor = (0.9 * sx * half.0, 0.9 * sy * half.1);
            let angles = pivot_grasp_angles(half, anchor);
            assert!(angles.len() >= 4, "{anchor:?}: {angles:?}");
            for ang in angles {
                let (p, _) = boundary(half, ang);
                // Every grasp is on the half of the table away from the
                // anchor along the long axis.
                assert!(p.1 * sy < 0.0, "{anchor:?}: grasp at {p:?}");
            }
        }
        // A pivot at the centre: grasps on all four faces.
        let faces: Vec<_> = pivot_grasp_angles(half, (0.0, 0.0))
            .into_iter()
            .map(|a| boundary(half, a).1)
            .collect();
        for n in [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)] {
            assert!(faces.contains(&n), "{n:?} missing from {faces:?}");
        }
    }

    #[test]
    fn a_static_fit_about_an_edge_joint_is_probed_turning_once() {
        let mut b = Belief::prior("t", (0.35, 0.7));
        b.joint = Joint {
            wx: -0.3,
            wy: -0.6,
            mu_x: 4.0,
            mu_y: 0.45,
            mu_theta: 0.36,
        };
        assert_eq!(b.class(), Class::Static);
        let (axis, p) = b.probe(70.0).expect("a turning probe");
        assert_eq!(axis, TURN);
        assert_eq!(p.class(), Class::FixedPoint);
        assert_eq!((p.joint.wx, p.joint.wy, p.mass), (-0.3, -0.6, 70.0));
        b.turned = true;
        assert!(b.probe(70.0).is_none(), "once");
        // About the centre: nothing to turn about.
        b.turned = false;
        b.joint.wx = 0.05;
        b.joint.wy = 0.1;
        assert!(b.probe(70.0).is_none());
        // It did not move at all: the axes are tried, x first.
        b.held = [0, 1];
        assert_eq!(b.probe(70.0).map(|(a, _)| a), Some(0));
    }

    #[test]
    fn a_twist_moves_a_pose_exactly() {
        let start = Pose::new(1.0, -0.5, 0.4);
        // About a point (the anchor): it stays where it is.
        let (wx, wy, w) = (-0.3, 0.6, 0.25);
        let t = [w * wy, -w * wx, w];
        let anchor = |p: &Pose| p.compose(&Pose::new(wx, wy, 0.0));
        let end = moved(&start, t, 3.0);
        let (a, b) = (anchor(&start), anchor(&end));
        assert!((a.x - b.x).hypot(a.y - b.y) < 1e-12, "{a:?} {b:?}");
        assert!((end.theta - start.theta - 0.75).abs() < 1e-12);
        // The same as small steps of the twist.
        let mut p = start;
        for _ in 0..30_000 {
            p = p.compose(&Pose::new(t[0] * 1e-4, t[1] * 1e-4, t[2] * 1e-4));
        }
        assert!((p.x - end.x).hypot(p.y - end.y) < 1e-4, "{p:?} {end:?}");
        // A translation along the body's x.
        let end = moved(&start, [0.2, 0.0, 0.0], 2.0);
        assert!((end.x - (1.0 + 0.4 * 0.4f64.cos())).abs() < 1e-12 && (end.theta - 0.4).abs() < 1e-12);
    }

    /// Office 153 of the sweep: a desk whose locked wheel is at the corner
    /// by the doorway's jamb, held at the end away from it.
    fn desk_153() -> (Belief, Pose, Grasp, Robot) {
        let mut b = Belief::prior("desk1", (0.275, 0.525));
        b.mass = 35.0;
        b.joint = Joint {
            wx: 0.25,
            wy: -0.47,
            mu_x: 2.5,
            mu_y: 2.5,
            mu_theta: 0.1,
        };
        let pose = Pose::new(-0.42, 1.13, 0.0);
        let r = Robot::default();
        let g = grasp_at(b.half, &pose, 2.31, &r).expect("the west face");
        (b, pose, g, r)
    }

    #[test]
    fn a_door_stance_turned_past_fifty_degrees_closes_the_grippers_in_and_keeps_them_in_reach() {
        let (b, pose, g, r) = desk_153();
        let yaw = door_yaw(&g, (b.joint.wx, b.joint.wy), &r);
        // The stance that turns with the desk is turned the most the
        // grippers allow, 70 degrees off the face; they close in so both
        // stay in their workspace.
        assert!(yaw.abs() > 60f64.to_radians(), "{}", yaw.to_degrees());
        let yawed = grasp_yawed(b.half, &pose, 2.31, &r, yaw).expect("a yawed grasp");
        let spread = 0.5 * (yawed.points[0].0 - yawed.points[1].0).hypot(yawed.points[0].1 - yawed.points[1].1);
        assert!(spread < r.spread - 0.05, "{spread}");
        // Turned anticlockwise about the wheel at 0.3 m/s (the far
        // corner), the grippers stay in reach through more than 80 degrees
        // (a stance turned 50 degrees loses them before 50).
        let w = 0.3 / (2.0 * b.half.0 - 0.025).hypot(2.0 * b.half.1 - 0.055);
        let twist = [w * b.joint.wy, -w * b.joint.wx, w];
        let turn = |g: &Grasp| {
            let m = Manipulation {
                body: Body {
                    half: b.half,
                    mass: b.mass,
                },
                joint: b.joint,
                object: pose,
                base: g.base,
                grasp: g.points,
                plan: (0..250).map(|i| ramped(twist, (i + 1) as f64 * 0.04, 0.4)).collect(),
                dt: 0.04,
                max_force: r.max_force,
                config: r.config,
            };
            let ro = rollout(&m);
            let n = ro.workspace_until.unwrap_or(ro.object.len() - 1);
            (ro.object[n].theta - pose.theta).to_degrees()
        };
        let wide = turn(&yawed);
        assert!(wide > 80.0, "{wide}");
        let old = grasp_yawed(b.half, &pose, 2.31, &r, 50f64.to_radians()).expect("a grasp");
        assert!(turn(&old) < wide - 20.0, "{} {wide}", turn(&old));
    }

    #[test]
    fn a_stance_hemmed_in_from_behind_steps_in() {
        let map = crate::fixtures::office();
        let pose = Pose::new(-0.45, -0.6, 0.0);
        let half = (0.35, 0.7);
        let r = Robot {
            radius: map.radius,
            ..Robot::default()
        };
        let g = grasp_at(half, &pose, PI, &r).expect("the west face");
        // Nothing behind: the rest stance.
        let same = on_office(&map, |scene| stepped_in(scene, half, &pose, &r, g)).expect("a clear stance");
        assert_eq!(same.nearer, 0.0);
        // A cabinet 0.3 m behind the rest stance's centre: the base steps
        // 10 cm in, clear of it, the grippers on the same face.
        let mut hemmed = map.clone();
        hemmed.obstacles.push((
            "cabinet".into(),
            Rect {
                x: g.base.x - 0.3 - 0.2,
                y: -0.6,
                theta: 0.0,
                hx: 0.2,
                hy: 0.6,
            },
        ));
        let stepped = on_office(&hemmed, |scene| {
            assert!(!stance_clear(scene, (g.base.x, g.base.y), &r));
            let s = stepped_in(scene, half, &pose, &r, g).expect("a stance stepped in");
            assert!(stance_clear(scene, (s.base.x, s.base.y), &r));
            s
        });
        assert_eq!(stepped.nearer, NEARER);
        assert!((stepped.base.x - g.base.x - NEARER).abs() < 1e-9 && stepped.points == g.points);
        // The grippers, 10 cm nearer the body, are still in the workspace.
        let ws = r.config.workspace;
        let ahead = pose.x + g.points[0].0 - stepped.base.x;
        assert!(ahead > ws.x.0 && ahead < ws.x.1, "{ahead}");
    }

    #[test]
    fn a_way_open_for_one_instant_is_not_an_opening() {
        // Exp. 1's office with one table across the doorway.
        let mut map = crate::fixtures::office();
        map.obstacles = vec![(
            "door_table".into(),
            Rect {
                x: -0.45,
                y: 0.0,
                theta: 0.0,
                hx: 0.35,
                hy: 0.75,
            },
        )];
        let s = Search::default();
        let every = (s.check_every / s.dt).round() as usize;
        let blocking = Pose::new(-0.45, 0.0, 0.0);
        let aside = Pose::new(-1.5, -1.6, 0.0);
        // A fabricated prediction: the table in the door, out of it at the
        // second check only (or from then on), in it again at the third.
        let predicted = |out: &dyn Fn(usize) -> bool| Rollout {
            object: (0..=4 * every)
                .map(|k| if out(k / every) { aside } else { blocking })
                .collect(),
            base: vec![Pose::new(-3.0, 1.5, 0.0); 4 * every + 1],
            wrist: vec![[(0.0, 0.0); 2]; 4 * every],
            ..Rollout::default()
        };
        on_office(&map, |scene| {
            let fixed = scene.roadmap.free(&[]);
            let instant = score(scene, &fixed, &[], (0.35, 0.75), predicted(&|c| c == 2), &s, 0);
            assert_eq!(instant.opens, None);
            let lasting = score(scene, &fixed, &[], (0.35, 0.75), predicted(&|c| c >= 2), &s, 0);
            assert_eq!(lasting.opens, Some(2 * every));
        });
    }

    /// `f` on a scene of `map` (an office of Exp. 1's shape) with the
    /// robot in the west and the way to open to the east.
    fn on_office<R>(map: &crate::regions::Map, f: impl FnOnce(&Scene<'_>) -> R) -> R {
        let roadmap = Roadmap::build(map, &crate::regions::Settings::default());
        let rects = map.rects();
        f(&Scene {
            roadmap: &roadmap,
            rects: &rects,
            walls: &map.walls,
            robot_at: (-3.0, 0.0),
            target: (3.0, 0.0),
            value: 0.0,
            make_room: None,
        })
    }

    #[test]
    fn a_table_in_the_way_a_pivot_turns_out_is_found() {
        let mut map = crate::fixtures::office();
        let mut b = Belief::prior("rectangular", (0.35, 0.7));
        b.joint = exp1_pivot();
        let pose = Pose::new(-0.45, -0.6, 0.0);
        let hemmed =
            |map: &crate::regions::Map| on_office(map, |scene| hemmed_by(scene, 1, &b, &pose, &Search::default()));
        // Exp. 1: turning about its wheel (clockwise) opens the door on
        // its own; anticlockwise it meets the wall. Nothing hems it in.
        assert!(hemmed(&map).is_empty());
        // A small table where its south end swings: that one, with the
        // poses the long table sweeps through until the door opens.
        map.obstacles.push((
            "stool".into(),
            Rect {
                x: -1.2,
                y: -1.0,
                theta: 0.0,
                hx: 0.2,
                hy: 0.2,
            },
        ));
        let found = hemmed(&map);
        assert_eq!(found.len(), 1, "{found:?}");
        let (k, swept) = &found[0];
        assert_eq!(*k, 2);
        assert!(swept.iter().any(|r| r.overlaps(&map.obstacles[2].1)));
        assert!(swept.iter().all(|r| map.walls.iter().all(|w| !r.overlaps(w))));
    }

    /// Office 032 of the sweep: two desks on locked wheels fill a 1.87 m
    /// doorway together, each blocking it by itself. The south one turned
    /// about its wheel meets the north one, and the way opens around the
    /// north one only once the south one has turned through part of it:
    /// the north desk is returned with those poses (before, a table that
    /// blocks the way itself was never returned, and the run ended
    /// `no_solution`).
    #[test]
    fn a_second_pivot_in_the_same_doorway_is_found_with_the_sweep_through_it() {
        let wall = crate::fixtures::rect;
        let (w, h) = (4.34, 2.275);
        let map = crate::regions::Map {
            bounds: (-w, w, -h, h),
            walls: vec![
                wall(0.0, h - 0.05, w, 0.05),
                wall(0.0, -h + 0.05, w, 0.05),
                wall(w - 0.05, 0.0, 0.05, h),
                wall(-w + 0.05, 0.0, 0.05, h),
                wall(0.0, -1.62, 0.05, 0.655),
                wall(0.0, 1.59, 0.05, 0.685),
            ],
            obstacles: vec![
                ("desk1".into(), wall(-0.4, 0.34, 0.3, 0.5)),
                ("table2".into(), wall(-0.39, -0.73, 0.3, 0.55)),
            ],
            radius: 0.3 + crate::regions::CLEARANCE,
        };
        let mut b = Belief::prior("table2", (0.3, 0.55));
        b.joint = locked_wheel(-0.27, -0.495);
        let pose = Pose::new(-0.39, -0.73, 0.0);
        on_office(&map, |scene| {
            // Either table alone leaves room for the robot.
            for k in 0..2 {
                let other = [scene.rects[1 - k]];
                assert!(
                    scene
                        .roadmap
                        .connected(&scene.roadmap.free(&other), scene.robot_at, scene.target)
                );
            }
            let found = hemmed_by(scene, 1, &b, &pose, &Search::default());
            assert_eq!(found.len(), 1, "{found:?}");
            let (k, swept) = &found[0];
            assert_eq!(*k, 0, "the north desk");
            assert!(swept.len() > 1, "a sweep, not one pose: {swept:?}");
            assert!(
                swept.iter().any(|r| r.overlaps(&scene.rects[0])),
                "through the north desk"
            );
            // The last pose leaves the way open around the north desk.
            let last = swept.last().unwrap();
            let free = scene.roadmap.free(&[scene.rects[0], *last]);
            assert!(scene.roadmap.connected(&free, scene.robot_at, scene.target));
        });
    }

    #[test]
    fn a_table_standing_where_the_robot_would_stand_to_turn_a_pivot_is_found() {
        let mut map = crate::fixtures::office();
        let mut b = Belief::prior("rectangular", (0.35, 0.7));
        b.joint = exp1_pivot();
        let pose = Pose::new(-0.45, -0.6, 0.0);
        let robot = Robot {
            radius: map.radius,
            ..Robot::default()
        };
        let s = Search::default();
        let found = |map: &crate::regions::Map| {
            on_office(map, |scene| {
                let free = scene.roadmap.free(scene.rects);
                let clear: Vec<(f64, f64)> = candidate_grasps(&b, &pose, &robot, &s)
                    .iter()
                    .map(|g| (g.base.x, g.base.y))
                    .filter(|&at| {
                        stance_clear(scene, at, &robot) && scene.roadmap.route(&free, scene.robot_at, at).is_some()
                    })
                    .collect();
                (stance_hemmed_by(scene, 1, &b, &pose, &robot, &s), clear)
            })
        };
        let (none, clear) = found(&map);
        assert!(none.iter().all(|(k, _)| *k != 2), "{none:?}");
        let at = *clear
            .first()
            .expect("Exp. 1 has a clear, reachable stance to turn the long table");
        // A stool beside that stance: found, with the stance, and the
        // stance is no longer one the search may use.
        map.obstacles.push((
            "stool".into(),
            Rect {
                x: at.0 - 0.3,
                y: at.1,
                theta: 0.0,
                hx: 0.2,
                hy: 0.2,
            },
        ));
        let (hemmed, clear) = found(&map);
        assert!(!clear.contains(&at));
        let stance = hemmed
            .iter()
            .find(|(k, _)| *k == 2)
            .map(|(_, r)| (r.x, r.y))
            .expect("the stool hems the stance in");
        assert!((stance.0 - at.0).hypot(stance.1 - at.1) < 1e-9, "{stance:?} vs {at:?}");
    }

    #[test]
    fn kinds_are_named_from_the_held_face() {
        let n = (-1.0, 0.0); // west face held
        assert_eq!(kind_of([0.2, 0.0, 0.0], n, (-0.45, 0.0)), Kind::Push);
        assert_eq!(kind_of([-0.2, 0.0, 0.0], n, (-0.45, 0.0)), Kind::Pull);
        assert_eq!(kind_of([0.0, 0.2, 0.0], n, (-0.45, 0.0)), Kind::Slide);
        assert_eq!(kind_of([0.0, 0.0, 0.3], n, (-0.45, 0.0)), Kind::Rotate);
        assert_eq!(kind_of([0.126, 0.063, -0.2], n, (-0.35, -0.4)), Kind::Rotate);
    }
}
