//! The hand world on rapier2d: a static palm, two fingers of three links
//! each on revolute joints, one tendon per finger and a virtual torsional
//! spring per joint, and the object, a disc lying on the table (Coulomb
//! friction against it).
//!
//! Underactuation as on the real hand: a finger's tendon runs over an
//! idler at each joint, so a pull `T` puts `r_j T` of flexion torque on
//! joint `j` (`r_j` the moment arm); each joint's spring,
//! `K (rest - theta)`, extends it. The spring is the joint's position motor
//! (force based, so `K` is in N m/rad), which rapier integrates implicitly;
//! the tendon torques are applied to the links as equal and opposite pairs.

use rapier2d::prelude::*;
use serde::{Deserialize, Serialize};

use crate::params::{HandParams, ObjectParams, STEP, Side, pull_of_action};

/// The full state of the MDP (Section 3.1.1), planar: the thesis' 25 values
/// are the object's 3-D position, quaternion and 6 velocities plus 12 joint
/// values; in the plane they are these 18 (the out-of-plane ones are
/// identically zero).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct HandState {
    /// Object pose: x, y (m), rotation (rad, counter-clockwise).
    pub object: [f64; 3],
    /// Object velocity: vx, vy (m/s), angular (rad/s).
    pub object_vel: [f64; 3],
    /// Joint flexion angles (rad), `[right, left]`, proximal to tip.
    pub q: [[f64; 3]; 2],
    /// Joint flexion velocities (rad/s).
    pub qd: [[f64; 3]; 2],
}

impl HandState {
    /// The state as one vector: object pose, object velocity, right joints,
    /// left joints, right joint velocities, left joint velocities.
    pub fn to_vec(&self) -> Vec<f64> {
        let mut v = Vec::with_capacity(18);
        v.extend_from_slice(&self.object);
        v.extend_from_slice(&self.object_vel);
        for f in &self.q {
            v.extend_from_slice(f);
        }
        for f in &self.qd {
            v.extend_from_slice(f);
        }
        v
    }

    /// Whether every value is finite.
    pub fn is_finite(&self) -> bool {
        self.to_vec().iter().all(|x| x.is_finite())
    }
}

/// What touches the object, after a step.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Contacts {
    /// Each link of each finger (`[right, left]`, proximal to tip) touches
    /// the object.
    pub links: [[bool; 3]; 2],
    /// Normal force of each fingertip (distal link) on the object (N),
    /// the mean over the step.
    pub tip_force: [f64; 2],
}

impl Contacts {
    /// Both fingertips touch the object: the pinch of the in-hand task.
    pub fn pinched(&self) -> bool {
        self.links[0][2] && self.links[1][2]
    }

    /// Any link touches the object.
    pub fn any(&self) -> bool {
        self.links.iter().flatten().any(|&c| c)
    }
}

/// The simulated hand with its object.
#[derive(Clone)]
pub struct HandWorld {
    params: HandParams,
    object: ObjectParams,
    world: planar::World,
    links: [[RigidBodyHandle; 3]; 2],
    link_colliders: [[ColliderHandle; 3]; 2],
    body: RigidBodyHandle,
    body_collider: ColliderHandle,
    pull: [f64; 2],
    contacts: Contacts,
    t: f64,
}

impl std::fmt::Debug for HandWorld {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("HandWorld")
            .field("object", &self.object)
            .field("t", &self.t)
            .finish_non_exhaustive()
    }
}

/// A link closer to the object than this touches it (m): a light contact
/// carries an impulse in some substeps and none in others, and the
/// no-contact term of the cost must not flicker with it.
pub const TOUCH: f64 = 0.001;

/// Rapier's length unit for the hand (m): the size of its bodies.
const LENGTH_UNIT: f32 = 0.1;
/// Angular damping of the object (1/s).
const OBJECT_ANGULAR_DAMPING: f64 = 0.05;

fn v2(p: [f64; 2]) -> Vector {
    Vector::new(p[0] as f32, p[1] as f32)
}

/// Where each joint and the tip of finger `side` are for joint angles `q`
/// (forward kinematics, Table 2.1 in the plane), and each link's absolute
/// angle (0 pointing down, counter-clockwise positive).
pub fn finger_points(params: &HandParams, side: Side, q: &[f64; 3]) -> ([[f64; 2]; 4], [f64; 3]) {
    let s = side.sign();
    let mut p = [[0.0; 2]; 4];
    let mut phi = [0.0; 3];
    p[0] = params.base(side);
    let mut a = 0.0;
    for j in 0..3 {
        a += s * q[j];
        phi[j] = a;
        let l = params.links[j];
        p[j + 1] = [p[j][0] + l * a.sin(), p[j][1] - l * a.cos()];
    }
    (p, phi)
}

impl HandWorld {
    /// Builds the hand with its fingers at joint angles `q` and the object
    /// at rest at `(x, y)`; the tendons start slack.
    pub fn new(params: &HandParams, object: &ObjectParams, q: [[f64; 3]; 2], at: [f64; 2]) -> Self {
        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        let mut joints = ImpulseJointSet::new();
        let palm = bodies.insert(RigidBodyBuilder::fixed().build());
        let palm_half = (params.base_x + 0.02) as f32;
        colliders.insert_with_parent(
            ColliderBuilder::cuboid(palm_half, 0.008)
                .translation(Vector::new(0.0, 0.008 + params.link_radius as f32))
                .friction(params.pad_friction as f32)
                .build(),
            palm,
            &mut bodies,
        );
        let mut links = [[palm; 3]; 2];
        let mut link_colliders = [[ColliderHandle::invalid(); 3]; 2];
        for side in Side::BOTH {
            let (pts, phi) = finger_points(params, side, &q[side.index()]);
            let s = side.sign() as f32;
            let mut parent = palm;
            for j in 0..3 {
                let l = params.links[j] as f32;
                let b = bodies.insert(
                    RigidBodyBuilder::dynamic()
                        .pose(Pose::new(v2(pts[j]), phi[j] as f32))
                        .build(),
                );
                let c = colliders.insert_with_parent(
                    ColliderBuilder::capsule_from_endpoints(
                        Vector::ZERO,
                        Vector::new(0.0, -l),
                        params.link_radius as f32,
                    )
                    .mass(params.link_mass[j] as f32)
                    .friction(params.pad_friction as f32)
                    .friction_combine_rule(CoefficientCombineRule::Average)
                    .build(),
                    b,
                    &mut bodies,
                );
                let anchor = if j == 0 {
                    v2(pts[0])
                } else {
                    Vector::new(0.0, -(params.links[j - 1] as f32))
                };
                let (lo, hi) = params.joint_limits[j];
                let (lo, hi) = ((s * lo as f32).min(s * hi as f32), (s * lo as f32).max(s * hi as f32));
                let joint = RevoluteJointBuilder::new()
                    .local_anchor1(anchor)
                    .local_anchor2(Vector::ZERO)
                    .limits([lo, hi])
                    .motor_model(MotorModel::ForceBased)
                    .motor_position(
                        s * params.spring_rest as f32,
                        params.spring_k as f32,
                        params.joint_damping as f32,
                    )
                    .contacts_enabled(false);
                joints.insert(parent, b, joint, true);
                links[side.index()][j] = b;
                link_colliders[side.index()][j] = c;
                parent = b;
            }
        }
        let r = object.radius as f32;
        let body = bodies.insert(
            RigidBodyBuilder::dynamic()
                .translation(v2(at))
                .angular_damping(OBJECT_ANGULAR_DAMPING as f32)
                .build(),
        );
        let body_collider = colliders.insert_with_parent(
            ColliderBuilder::ball(r)
                .mass(object.mass as f32)
                .friction(object.friction as f32)
                .friction_combine_rule(CoefficientCombineRule::Average)
                .build(),
            body,
            &mut bodies,
        );
        let integration = IntegrationParameters {
            // Rapier's tolerances scale with the size of the bodies: the
            // default (1 m) lets contacts overlap by 5 mm and counts
            // bodies 2 cm apart as in contact, on links 12 mm thick.
            length_unit: LENGTH_UNIT,
            // One Gauss-Seidel sweep per internal substep (the default)
            // leaves a chain of three joints unconverged: a free finger
            // held by its tendon settled up to 0.25 rad from the angles
            // where tendon and springs balance. Four sweeps settle it
            // within 0.01 rad.
            num_internal_pgs_iterations: 4,
            ..planar::integration((STEP / f64::from(params.substeps.max(1))) as f32)
        };
        Self {
            params: params.clone(),
            object: *object,
            world: planar::World::new(bodies, colliders, joints, integration),
            links,
            link_colliders,
            body,
            body_collider,
            pull: [0.0; 2],
            contacts: Contacts::default(),
            t: 0.0,
        }
    }

    /// The hand's parameters.
    pub fn params(&self) -> &HandParams {
        &self.params
    }

    /// The object's parameters.
    pub fn object(&self) -> &ObjectParams {
        &self.object
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Sets the tendon pulls (N, clamped to `0..=10`; non-finite is slack),
    /// `[right, left]`, held until changed.
    pub fn set_pull(&mut self, pull: [f64; 2]) {
        self.pull = pull.map(crate::params::clamp_pull);
    }

    /// Sets the normalised action of the MDP (`[-1, 1]` per finger).
    pub fn set_action(&mut self, a: [f64; 2]) {
        self.set_pull([pull_of_action(a[0]), pull_of_action(a[1])]);
    }

    /// The tendon pulls being applied (N).
    pub fn pull(&self) -> [f64; 2] {
        self.pull
    }

    /// Holds the object still (`true`, a kinematic body: a hand placing it)
    /// or lets it go.
    pub fn hold_object(&mut self, hold: bool) {
        let b = &mut self.world.bodies[self.body];
        let kind = if hold {
            RigidBodyType::KinematicVelocityBased
        } else {
            RigidBodyType::Dynamic
        };
        b.set_body_type(kind, true);
        if hold {
            b.set_linvel(Vector::ZERO, true);
            b.set_angvel(0.0, true);
        }
    }

    /// Advances one MDP step (0.01 s) with the current tendon pulls.
    pub fn step(&mut self) {
        let n = self.params.substeps.max(1);
        let mut contacts = Contacts::default();
        for _ in 0..n {
            for side in Side::BOTH {
                let i = side.index();
                let s = side.sign() as f32;
                let t = self.pull[i] as f32;
                for j in 0..3 {
                    self.world.bodies[self.links[i][j]].reset_torques(true);
                }
                for j in 0..3 {
                    let tau = s * self.params.moment_arm[j] as f32 * t;
                    self.world.bodies[self.links[i][j]].add_torque(tau, true);
                    if j > 0 {
                        self.world.bodies[self.links[i][j - 1]].add_torque(-tau, true);
                    }
                }
            }
            self.table_friction();
            self.world.step();
            let dt = f64::from(self.world.dt());
            for side in Side::BOTH {
                let i = side.index();
                for j in 0..3 {
                    // Touching: pushing, or closer than TOUCH (rapier
                    // keeps contact points out to its prediction distance).
                    if let Some(pair) = self
                        .world
                        .narrow
                        .contact_pair(self.body_collider, self.link_colliders[i][j])
                    {
                        let impulse = f64::from(pair.total_impulse_magnitude());
                        let near = pair
                            .find_deepest_contact()
                            .is_some_and(|(_, c)| f64::from(c.dist) < TOUCH);
                        if impulse > 0.0 || near {
                            contacts.links[i][j] = true;
                        }
                        if j == 2 {
                            contacts.tip_force[i] += impulse / dt / f64::from(n);
                        }
                    }
                }
            }
        }
        self.contacts = contacts;
        self.t += STEP;
    }

    /// Coulomb friction of the table on the object, at the velocity level
    /// over one substep: it never reverses the motion.
    fn table_friction(&mut self) {
        let dt = self.world.dt();
        let mu_g = (self.params.table_friction * 9.81) as f32;
        let r = self.object.radius as f32;
        let b = &mut self.world.bodies[self.body];
        if !b.is_dynamic() {
            return;
        }
        let v = b.linvel();
        let speed = v.length();
        if speed > 0.0 {
            let dv = (mu_g * dt).min(speed);
            b.set_linvel(v * (1.0 - dv / speed), true);
        }
        // The contact patch resists spinning; modelled as a ring of radius r/2.
        let w = b.angvel();
        let dw = (2.0 * mu_g * dt / r).min(w.abs());
        b.set_angvel(w - dw * w.signum(), true);
    }

    /// What touched the object during the last step.
    pub fn contacts(&self) -> &Contacts {
        &self.contacts
    }

    /// The masses and inertias rapier gives the bodies: link masses and
    /// inertias about their centres of mass (proximal to tip, the same for
    /// both fingers), then the object's mass and inertia.
    pub fn inertias(&self) -> ([f64; 3], [f64; 3], f64, f64) {
        let props = |h: RigidBodyHandle| {
            let m = &self.world.bodies[h].mass_properties().local_mprops;
            (f64::from(m.mass()), f64::from(m.principal_inertia()))
        };
        let links = [0, 1, 2].map(|j| props(self.links[0][j]));
        let (m, i) = props(self.body);
        (links.map(|l| l.0), links.map(|l| l.1), m, i)
    }

    /// The object's angular damping (1/s).
    pub fn object_angular_damping(&self) -> f64 {
        OBJECT_ANGULAR_DAMPING
    }

    fn angle(&self, h: RigidBodyHandle) -> f64 {
        f64::from(self.world.bodies[h].rotation().angle())
    }

    /// The state of the MDP.
    pub fn state(&self) -> HandState {
        let ob = &self.world.bodies[self.body];
        let p = ob.translation();
        let v = ob.linvel();
        let mut st = HandState {
            object: [f64::from(p.x), f64::from(p.y), f64::from(ob.rotation().angle())],
            object_vel: [f64::from(v.x), f64::from(v.y), f64::from(ob.angvel())],
            ..HandState::default()
        };
        for side in Side::BOTH {
            let i = side.index();
            let s = side.sign();
            let (mut prev, mut prev_w) = (0.0, 0.0);
            for j in 0..3 {
                let b = &self.world.bodies[self.links[i][j]];
                let a = self.angle(self.links[i][j]);
                let w = f64::from(b.angvel());
                st.q[i][j] = s * wrap(a - prev);
                st.qd[i][j] = s * (w - prev_w);
                prev = a;
                prev_w = w;
            }
        }
        st
    }

    /// Puts the world in state `st` (forward kinematics for the links, and
    /// their velocities from the joint rates): how a controller sets its
    /// model to what the robot reports.
    pub fn set_state(&mut self, st: &HandState) {
        for side in Side::BOTH {
            let i = side.index();
            let s = side.sign();
            let (pts, phi) = finger_points(&self.params, side, &st.q[i]);
            // Velocity of each joint point and each link's angular rate.
            let (mut vx, mut vy, mut w) = (0.0, 0.0, 0.0);
            for j in 0..3 {
                if j > 0 {
                    let (dx, dy) = (pts[j][0] - pts[j - 1][0], pts[j][1] - pts[j - 1][1]);
                    vx += -w * dy;
                    vy += w * dx;
                }
                w += s * st.qd[i][j];
                let b = &mut self.world.bodies[self.links[i][j]];
                b.set_position(Pose::new(v2(pts[j]), phi[j] as f32), true);
                let com = b.center_of_mass();
                let (cx, cy) = (f64::from(com.x) - pts[j][0], f64::from(com.y) - pts[j][1]);
                b.set_linvel(Vector::new((vx - w * cy) as f32, (vy + w * cx) as f32), true);
                b.set_angvel(w as f32, true);
            }
        }
        let ob = &mut self.world.bodies[self.body];
        ob.set_position(Pose::new(v2([st.object[0], st.object[1]]), st.object[2] as f32), true);
        ob.set_linvel(v2([st.object_vel[0], st.object_vel[1]]), true);
        ob.set_angvel(st.object_vel[2] as f32, true);
    }
}

/// Gap between the fingertip (distal link) of finger `side` at joint
/// angles `q` and a disc of radius `r` centred at `c` (m; negative when
/// they overlap).
pub fn tip_gap(params: &HandParams, side: Side, q: &[f64; 3], c: [f64; 2], r: f64) -> f64 {
    let (p, _) = finger_points(params, side, q);
    let (a, b) = (p[2], p[3]);
    let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
    let len2 = (dx * dx + dy * dy).max(1e-12);
    let t = (((c[0] - a[0]) * dx + (c[1] - a[1]) * dy) / len2).clamp(0.0, 1.0);
    let (px, py) = (a[0] + t * dx, a[1] + t * dy);
    (c[0] - px).hypot(c[1] - py) - r - params.link_radius
}

/// An angle wrapped to `(-pi, pi]`.
pub fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let w = (a + std::f64::consts::PI).rem_euclid(t) - std::f64::consts::PI;
    if w <= -std::f64::consts::PI { w + t } else { w }
}
