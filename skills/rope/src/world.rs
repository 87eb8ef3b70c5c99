//! The rope world on rapier2d: the rope is a chain of rigid segments on revolute
//! joints whose position motors (target 0, force based) are its bending stiffness
//! and damping; Coulomb friction of the table acts on every segment (bounded
//! velocity motors to the table, solved with the joints); the gripper is
//! a kinematic body whose rigid handle ends at `p_0`, tied to the rope's first
//! segment by a joint as stiff as the rope's own.
//!
//! The rope lies flat and does not collide with itself or anything else: where it
//! crosses itself it lies over itself, as a rope on a table does.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use rapier2d::prelude::*;
use serde::{Deserialize, Serialize};

use crate::params::RopeParams;

const GRAVITY: f64 = 9.81;
/// Gain of the table's friction motors (N s/m): large, so below the friction
/// force a segment's velocity is held at zero.
const FRICTION_GAIN: f32 = 1000.0;

/// The action of eq. (14) in the gripper's frame: translate by `r` (m) in
/// direction `theta` (rad, from the gripper's heading), then rotate by `phi` (rad).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Action {
    /// Translation (m), within `±max_translation`.
    pub r: f64,
    /// Direction of the translation (rad) relative to the gripper's heading.
    pub theta: f64,
    /// Rotation (rad), within `±max_rotation`.
    pub phi: f64,
}

impl Action {
    /// `[r, θ, φ]`.
    pub fn from_slice(a: &[f64]) -> Option<Action> {
        match a {
            [r, theta, phi] if a.iter().all(|v| v.is_finite()) => Some(Action {
                r: *r,
                theta: *theta,
                phi: *phi,
            }),
            _ => None,
        }
    }

    /// `[r, θ, φ]`.
    pub fn to_vec(&self) -> Vec<f64> {
        vec![self.r, self.theta, self.phi]
    }
}

/// What executing one action did.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Motion {
    /// The action as executed: bounded, and cut short at the working area's edge.
    pub executed: Action,
    /// The action was bounded or cut short.
    pub clipped: bool,
    /// Simulated time the motion and the settling took (s).
    pub duration: f64,
    /// Highest speed of the gripper during the motion (m/s).
    pub peak_gripper_speed: f64,
    /// Highest speed of `p_0` during the motion (m/s).
    pub peak_end_speed: f64,
}

/// The simulated rope, handle and gripper.
#[derive(Clone)]
pub struct RopeWorld {
    params: RopeParams,
    world: planar::World,
    gripper: RigidBodyHandle,
    segments: Vec<RigidBodyHandle>,
    /// Gripper pose `[x, y, heading]` (heading 0: the handle along `+x`).
    pose: [f64; 3],
    rng: ChaCha8Rng,
    t: f64,
}

impl std::fmt::Debug for RopeWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RopeWorld")
            .field("pose", &self.pose)
            .field("t", &self.t)
            .finish_non_exhaustive()
    }
}

/// The state of eq. (13): `[l_0, θ_0, p_1 - p_0, ..., p_n - p_0, d]`, with
/// `(l_0, θ_0)` the polar coordinates of `p_0` about the gripper's home (θ
/// measured from the home heading) and `d` the gripper's distance from its home;
/// `points` are `p_0 .. p_n` and `gripper` is `[x, y, heading]`, both in the
/// home frame.
pub fn state_of(points: &[[f64; 2]], gripper: [f64; 3]) -> Vec<f64> {
    let Some(&p0) = points.first() else {
        return vec![0.0, 0.0, gripper[0].hypot(gripper[1])];
    };
    let mut s = Vec::with_capacity(2 * points.len() + 1);
    s.push(p0[0].hypot(p0[1]));
    s.push(p0[1].atan2(p0[0]));
    for p in &points[1..] {
        s.push(p[0] - p0[0]);
        s.push(p[1] - p0[1]);
    }
    s.push(gripper[0].hypot(gripper[1]));
    s
}

fn v2(x: f64, y: f64) -> Vector {
    Vector::new(x as f32, y as f32)
}

fn wrap(a: f64) -> f64 {
    let tau = std::f64::consts::TAU;
    let a = a.rem_euclid(tau);
    if a > std::f64::consts::PI { a - tau } else { a }
}

impl RopeWorld {
    /// The gripper at home and the rope continuing the handle, straight or bent
    /// by `start_curvature`; `seed` seeds the camera's noise.
    pub fn new(params: &RopeParams, seed: u64) -> Result<RopeWorld, String> {
        params.check()?;
        let mut bodies = RigidBodySet::new();
        let mut joints = ImpulseJointSet::new();
        let gripper = bodies.insert(RigidBodyBuilder::kinematic_position_based().build());
        let table = bodies.insert(RigidBodyBuilder::fixed().build());
        let n = params.segments;
        let ls = params.length / n as f64;
        let m = params.mass / n as f64;
        let mut segments = Vec::with_capacity(n);
        let mut parent = gripper;
        let (mut x, mut y) = (params.handle, 0.0);
        for k in 0..n {
            let heading = params.start_curvature * ls * (k as f64 + 0.5);
            let b = bodies.insert(
                RigidBodyBuilder::dynamic()
                    .translation(v2(x, y))
                    .rotation(heading as f32)
                    .additional_mass_properties(MassProperties::new(
                        v2(ls / 2.0, 0.0),
                        m as f32,
                        (m * ls * ls / 12.0) as f32,
                    ))
                    .build(),
            );
            let anchor = if k == 0 { v2(params.handle, 0.0) } else { v2(ls, 0.0) };
            let joint = RevoluteJointBuilder::new()
                .local_anchor1(anchor)
                .local_anchor2(Vector::ZERO)
                .motor_model(MotorModel::ForceBased)
                .motor_position(0.0, params.bend_stiffness as f32, params.bend_damping as f32)
                .contacts_enabled(false);
            joints.insert(parent, b, joint, true);
            // The table: Coulomb friction as velocity motors (target 0) whose force
            // is bounded by the friction force, solved with the joints, so bending
            // below friction does not creep. Sliding: `μ m g` along each table
            // axis; spinning about the centre: `μ m g l / 4` (a rod of length `l`
            // under uniform pressure).
            let slide = (params.table_friction * m * GRAVITY) as f32;
            let spin = slide * (ls / 4.0) as f32;
            let centre = v2(x + ls / 2.0 * heading.cos(), y + ls / 2.0 * heading.sin());
            let mut friction = GenericJointBuilder::new(JointAxesMask::empty())
                .local_anchor1(centre)
                .local_anchor2(v2(ls / 2.0, 0.0))
                .contacts_enabled(false);
            for (axis, max) in [
                (JointAxis::LinX, slide),
                (JointAxis::LinY, slide),
                (JointAxis::AngX, spin),
            ] {
                friction = friction
                    .motor_model(axis, MotorModel::ForceBased)
                    .motor_velocity(axis, 0.0, FRICTION_GAIN)
                    .motor_max_force(axis, max);
            }
            joints.insert(table, b, friction, true);
            segments.push(b);
            x += ls * heading.cos();
            y += ls * heading.sin();
            parent = b;
        }
        Ok(RopeWorld {
            params: params.clone(),
            world: planar::World::new(
                bodies,
                ColliderSet::new(),
                joints,
                planar::integration(params.dt as f32),
            ),
            gripper,
            segments,
            pose: [0.0; 3],
            rng: ChaCha8Rng::seed_from_u64(seed),
            t: 0.0,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &RopeParams {
        &self.params
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.t
    }

    /// The gripper's pose `[x, y, heading]` relative to its home.
    pub fn gripper(&self) -> [f64; 3] {
        self.pose
    }

    /// Where the handle ends for a gripper pose: `p_0`.
    fn handle_end(&self, pose: [f64; 3]) -> [f64; 2] {
        let h = self.params.handle;
        [pose[0] + h * pose[2].cos(), pose[1] + h * pose[2].sin()]
    }

    /// The rope's shape: the start of every segment and the free end.
    pub fn polyline(&self) -> Vec<[f64; 2]> {
        let ls = self.params.length / self.params.segments as f64;
        let mut pts: Vec<[f64; 2]> = self
            .segments
            .iter()
            .map(|&h| {
                let t = self.world.bodies[h].translation();
                [f64::from(t.x), f64::from(t.y)]
            })
            .collect();
        let last = &self.world.bodies[*self.segments.last().expect("segments")];
        let a = f64::from(last.rotation().angle());
        let t = last.translation();
        pts.push([f64::from(t.x) + ls * a.cos(), f64::from(t.y) + ls * a.sin()]);
        pts
    }

    /// The control points `p_0 .. p_n`, evenly spaced by arc length along the
    /// rope, without noise.
    pub fn control_points(&self) -> Vec<[f64; 2]> {
        let line = self.polyline();
        let n = self.params.control_points;
        let segs = self.params.segments;
        (0..n)
            .map(|i| {
                let s = i as f64 / (n - 1) as f64 * segs as f64;
                let k = (s.floor() as usize).min(segs - 1);
                let f = s - k as f64;
                let (a, b) = (line[k], line[k + 1]);
                [a[0] + f * (b[0] - a[0]), a[1] + f * (b[1] - a[1])]
            })
            .collect()
    }

    /// The control points as the camera detects them: each coordinate with
    /// Gaussian noise of `detection_noise`.
    pub fn detect(&mut self) -> Vec<[f64; 2]> {
        let noise = Normal::new(0.0, self.params.detection_noise).expect("a valid deviation");
        let pts = self.control_points();
        pts.into_iter()
            .map(|p| [p[0] + noise.sample(&mut self.rng), p[1] + noise.sample(&mut self.rng)])
            .collect()
    }

    /// The state of eq. (13) from detected control points (see [`state_of`]),
    /// with `d` from the arm's own kinematics, without noise.
    pub fn state_of(&self, points: &[[f64; 2]]) -> Vec<f64> {
        state_of(points, self.pose)
    }

    /// Detects the rope and returns the state of eq. (13).
    pub fn observe(&mut self) -> Vec<f64> {
        let pts = self.detect();
        self.state_of(&pts)
    }

    /// Executes an action: bounded to `±max_translation` and `±max_rotation`, the
    /// translation cut short at the working area's edge and the rotation kept
    /// within `±area_rotation` of the home heading; then translates, rotates (each
    /// on a cosine speed profile peaking at the gripper's speed limit) and lets
    /// the rope settle for `settle` seconds.
    pub fn act(&mut self, action: Action) -> Motion {
        let mut plan = self.plan(action, self.params.settle);
        self.advance(&mut plan, usize::MAX);
        plan.motion()
    }

    /// The motion that executes `action` from the gripper's pose now (bounded
    /// and cut short as [`RopeWorld::act`] says), followed by `settle` seconds
    /// of the gripper held still; run it with [`RopeWorld::advance`].
    pub fn plan(&self, action: Action, settle: f64) -> Plan {
        let p = &self.params;
        let r = action.r.clamp(-p.max_translation, p.max_translation);
        let mut phi = action.phi.clamp(-p.max_rotation, p.max_rotation);
        let theta = wrap(action.theta);
        let mut clipped = r != action.r || phi != action.phi;
        let [gx, gy, psi] = self.pose;
        let dir = psi + theta;
        let (ux, uy) = (dir.cos(), dir.sin());
        // The largest step along (ux, uy) that stays in the disc of area_radius.
        let b = gx * ux + gy * uy;
        let c = gx * gx + gy * gy - p.area_radius * p.area_radius;
        let disc = (b * b - c).max(0.0).sqrt();
        let (lo, hi) = (-b - disc, -b + disc);
        let r_in = r.clamp(lo.min(0.0), hi.max(0.0));
        if (r_in - r).abs() > 1e-12 {
            clipped = true;
        }
        let heading = (psi + phi).clamp(-p.area_rotation, p.area_rotation);
        if (heading - (psi + phi)).abs() > 1e-12 {
            clipped = true;
            phi = heading - psi;
        }
        let steps = |seconds: f64| (seconds / p.dt).ceil().max(0.0) as usize;
        let moved = [gx + r_in * ux, gy + r_in * uy, psi];
        let turned = [moved[0], moved[1], heading];
        let half_pi = std::f64::consts::FRAC_PI_2;
        let mut plan = Plan {
            legs: [
                Leg {
                    from: self.pose,
                    to: moved,
                    steps: steps(half_pi * r_in.abs() / p.linear_speed),
                },
                Leg {
                    from: moved,
                    to: turned,
                    steps: steps(half_pi * phi.abs() / p.angular_speed),
                },
                Leg {
                    from: turned,
                    to: turned,
                    steps: steps(settle.max(0.0)),
                },
            ],
            leg: 0,
            step: 0,
            motion: Motion {
                executed: Action { r: r_in, theta, phi },
                clipped,
                duration: 0.0,
                peak_gripper_speed: 0.0,
                peak_end_speed: 0.0,
            },
        };
        plan.skip_finished_legs();
        plan
    }

    /// Runs up to `substeps` physics substeps of `plan`; true when it is done.
    pub fn advance(&mut self, plan: &mut Plan, substeps: usize) -> bool {
        let dt = self.params.dt;
        for _ in 0..substeps {
            plan.skip_finished_legs();
            let Some(leg) = plan.legs.get(plan.leg).copied() else {
                return true;
            };
            plan.step += 1;
            let s = (1.0 - (std::f64::consts::PI * plan.step as f64 / leg.steps as f64).cos()) / 2.0;
            let pose: [f64; 3] = std::array::from_fn(|k| leg.from[k] + s * (leg.to[k] - leg.from[k]));
            let (e0, e1) = (self.handle_end(self.pose), self.handle_end(pose));
            let m = &mut plan.motion;
            m.peak_gripper_speed = m
                .peak_gripper_speed
                .max((pose[0] - self.pose[0]).hypot(pose[1] - self.pose[1]) / dt);
            m.peak_end_speed = m.peak_end_speed.max((e1[0] - e0[0]).hypot(e1[1] - e0[1]) / dt);
            m.duration += dt;
            self.pose = pose;
            self.substep();
        }
        plan.skip_finished_legs();
        plan.done()
    }

    /// Runs the physics for `substeps` substeps with the gripper held where it is.
    pub fn hold(&mut self, substeps: usize) {
        for _ in 0..substeps {
            self.substep();
        }
    }

    fn substep(&mut self) {
        let [x, y, heading] = self.pose;
        self.world.bodies[self.gripper].set_next_kinematic_position(Pose::new(v2(x, y), heading as f32));
        self.world.step();
        self.t += self.params.dt;
    }

    /// Leaves the gripper still for `seconds`.
    pub fn wait(&mut self, seconds: f64) {
        self.hold((seconds / self.params.dt).ceil().max(0.0) as usize);
    }
}

/// One straight leg of a motion: from pose to pose over `steps` substeps on a
/// cosine profile.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Leg {
    from: [f64; 3],
    to: [f64; 3],
    steps: usize,
}

/// Translate, rotate, settle: the legs of a motion.
const TRANSLATE: usize = 0;
const ROTATE: usize = 1;

/// A motion under way: translate, rotate, settle (see [`RopeWorld::plan`]).
#[derive(Debug, Clone, PartialEq)]
pub struct Plan {
    legs: [Leg; 3],
    leg: usize,
    step: usize,
    motion: Motion,
}

impl Plan {
    fn skip_finished_legs(&mut self) {
        while self.leg < self.legs.len() && self.step >= self.legs[self.leg].steps {
            self.leg += 1;
            self.step = 0;
        }
    }

    /// Every substep has run.
    pub fn done(&self) -> bool {
        self.leg >= self.legs.len()
    }

    /// The gripper is still moving (translating or rotating, not settling).
    pub fn moving(&self) -> bool {
        self.leg == TRANSLATE || self.leg == ROTATE
    }

    /// What the motion did so far.
    pub fn motion(&self) -> Motion {
        self.motion
    }

    /// Where the gripper ends (`[x, y, heading]` from home).
    pub fn target(&self) -> [f64; 3] {
        self.legs[2].to
    }
}
