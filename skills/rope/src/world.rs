//! The rope world on rapier2d: the rope is a chain of rigid segments on revolute
//! joints whose position motors (target 0, force based) are its bending stiffness
//! and damping; Coulomb friction of the table acts on every segment; the gripper is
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
pub struct RopeWorld {
    params: RopeParams,
    bodies: RigidBodySet,
    colliders: ColliderSet,
    joints: ImpulseJointSet,
    multibody: MultibodyJointSet,
    soft: SoftBodySet,
    pipeline: PhysicsPipeline,
    broad: BroadPhaseBvh,
    narrow: NarrowPhase,
    islands: IslandManager,
    ccd: CCDSolver,
    integration: IntegrationParameters,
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

impl Clone for RopeWorld {
    fn clone(&self) -> Self {
        RopeWorld {
            params: self.params.clone(),
            bodies: self.bodies.clone(),
            colliders: self.colliders.clone(),
            joints: self.joints.clone(),
            multibody: self.multibody.clone(),
            soft: self.soft.clone(),
            pipeline: PhysicsPipeline::new(),
            broad: self.broad.clone(),
            narrow: self.narrow.clone(),
            islands: self.islands.clone(),
            ccd: self.ccd.clone(),
            integration: self.integration,
            gripper: self.gripper,
            segments: self.segments.clone(),
            pose: self.pose,
            rng: self.rng.clone(),
            t: self.t,
        }
    }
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
    /// The gripper at home and the rope lying straight, continuing the handle;
    /// `seed` seeds the camera's noise.
    pub fn new(params: &RopeParams, seed: u64) -> Result<RopeWorld, String> {
        params.check()?;
        let mut bodies = RigidBodySet::new();
        let mut joints = ImpulseJointSet::new();
        let gripper = bodies.insert(RigidBodyBuilder::kinematic_position_based().build());
        let n = params.segments;
        let ls = params.length / n as f64;
        let m = params.mass / n as f64;
        let mut segments = Vec::with_capacity(n);
        let mut parent = gripper;
        for k in 0..n {
            let x = params.handle + k as f64 * ls;
            let b = bodies.insert(
                RigidBodyBuilder::dynamic()
                    .translation(v2(x, 0.0))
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
            segments.push(b);
            parent = b;
        }
        let integration = IntegrationParameters {
            dt: params.dt as f32,
            ..IntegrationParameters::default()
        };
        Ok(RopeWorld {
            params: params.clone(),
            bodies,
            colliders: ColliderSet::new(),
            joints,
            multibody: MultibodyJointSet::new(),
            soft: SoftBodySet::new(),
            pipeline: PhysicsPipeline::new(),
            broad: BroadPhaseBvh::new(),
            narrow: NarrowPhase::new(),
            islands: IslandManager::new(),
            ccd: CCDSolver::new(),
            integration,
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
                let t = self.bodies[h].translation();
                [f64::from(t.x), f64::from(t.y)]
            })
            .collect();
        let last = &self.bodies[*self.segments.last().expect("segments")];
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

    /// The state of eq. (13) from detected control points:
    /// `[l_0, θ_0, p_1 - p_0, ..., p_n - p_0, d]`, with `(l_0, θ_0)` the polar
    /// coordinates of `p_0` about the gripper's home (θ measured from the home
    /// heading) and `d` the gripper's distance from its home (from the arm's own
    /// kinematics, without noise).
    pub fn state_of(&self, points: &[[f64; 2]]) -> Vec<f64> {
        let p0 = points[0];
        let mut s = Vec::with_capacity(self.params.state_dim());
        s.push(p0[0].hypot(p0[1]));
        s.push(p0[1].atan2(p0[0]));
        for p in &points[1..] {
            s.push(p[0] - p0[0]);
            s.push(p[1] - p0[1]);
        }
        s.push(self.pose[0].hypot(self.pose[1]));
        s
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
    /// the rope settle.
    pub fn act(&mut self, action: Action) -> Motion {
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
        let (lin, ang) = (p.linear_speed, p.angular_speed);
        let settle = p.settle;
        let start_t = self.t;
        let mut peak = (0.0f64, 0.0f64);
        let moved = [gx + r_in * ux, gy + r_in * uy, psi];
        let t1 = std::f64::consts::FRAC_PI_2 * r_in.abs() / lin;
        peak = max2(peak, self.drive(moved, t1));
        let turned = [moved[0], moved[1], heading];
        let t2 = std::f64::consts::FRAC_PI_2 * phi.abs() / ang;
        peak = max2(peak, self.drive(turned, t2));
        self.drive(turned, settle);
        Motion {
            executed: Action { r: r_in, theta, phi },
            clipped,
            duration: self.t - start_t,
            peak_gripper_speed: peak.0,
            peak_end_speed: peak.1,
        }
    }

    /// Moves the gripper to `to` over `duration` on a cosine profile, stepping
    /// the physics; returns the peak speeds of the gripper and of `p_0`.
    fn drive(&mut self, to: [f64; 3], duration: f64) -> (f64, f64) {
        let dt = self.params.dt;
        let steps = (duration / dt).ceil().max(0.0) as usize;
        let from = self.pose;
        let mut peak = (0.0f64, 0.0f64);
        for i in 1..=steps {
            let s = (1.0 - (std::f64::consts::PI * i as f64 / steps as f64).cos()) / 2.0;
            let pose: [f64; 3] = std::array::from_fn(|k| from[k] + s * (to[k] - from[k]));
            let (e0, e1) = (self.handle_end(self.pose), self.handle_end(pose));
            let g = (pose[0] - self.pose[0]).hypot(pose[1] - self.pose[1]) / dt;
            let e = (e1[0] - e0[0]).hypot(e1[1] - e0[1]) / dt;
            peak = (peak.0.max(g), peak.1.max(e));
            self.pose = pose;
            self.bodies[self.gripper].set_next_kinematic_position(Pose::new(v2(pose[0], pose[1]), pose[2] as f32));
            self.substep();
        }
        peak
    }

    fn substep(&mut self) {
        self.table_friction();
        self.pipeline.step(
            Vector::ZERO,
            &self.integration,
            &mut self.islands,
            &mut self.broad,
            &mut self.narrow,
            &mut self.bodies,
            &mut self.colliders,
            &mut self.joints,
            &mut self.multibody,
            &mut self.soft,
            &mut self.ccd,
            &(),
            &(),
        );
        self.t += self.params.dt;
    }

    /// Coulomb friction of the table on every segment, at the velocity level over
    /// one substep, so it never reverses a motion: sliding decelerates at `μ g`,
    /// spinning about the centre at `3 μ g / l` (a rod of length `l` under uniform
    /// pressure).
    fn table_friction(&mut self) {
        let dt = self.params.dt;
        let mu_g = self.params.table_friction * GRAVITY;
        let ls = self.params.length / self.params.segments as f64;
        for &h in &self.segments {
            let b = &mut self.bodies[h];
            let v = b.linvel();
            let speed = f64::from(v.length());
            if speed > 0.0 {
                let dv = (mu_g * dt).min(speed);
                b.set_linvel(v * (1.0 - dv / speed) as f32, true);
            }
            let w = f64::from(b.angvel());
            let dw = (3.0 * mu_g / ls * dt).min(w.abs());
            b.set_angvel((w - dw * w.signum()) as f32, true);
        }
    }

    /// Leaves the gripper still for `seconds`.
    pub fn wait(&mut self, seconds: f64) {
        let pose = self.pose;
        self.drive(pose, seconds);
    }
}

fn max2(a: (f64, f64), b: (f64, f64)) -> (f64, f64) {
    (a.0.max(b.0), a.1.max(b.1))
}
