//! A planar (top-down, no gravity) rigid-body world with one
//! differential-drive robot, on rapier2d.

use std::collections::HashMap;

use rapier2d::prelude::*;
use robot_interface::{BaseInfo, ClockMode, ObjectState, Objects, Pose, RobotInfo, RobotState, Twist};

/// How long an e-stop ignores twist commands (s of robot time).
pub const ESTOP_HOLD: f64 = 1.0;

/// An axis-aligned static wall: centre and half extents (m).
#[derive(Debug, Clone, Copy)]
pub struct Wall {
    /// Centre x.
    pub x: f64,
    /// Centre y.
    pub y: f64,
    /// Half width.
    pub hx: f64,
    /// Half height.
    pub hy: f64,
}

/// A free rectangular object on the floor.
#[derive(Debug, Clone)]
pub struct BoxObject {
    /// Name used in `objects` messages and contacts.
    pub name: String,
    /// Initial pose.
    pub pose: Pose,
    /// Half extents (m).
    pub half: (f64, f64),
    /// Mass (kg).
    pub mass: f64,
    /// Floor friction as velocity damping (1/s), linear and angular.
    pub damping: (f64, f64),
    /// Casters (anisotropic friction joints) carrying the object's weight;
    /// empty: damping only.
    pub casters: Vec<namo::model::Support>,
}

/// Everything needed to build a [`Sim`].
#[derive(Debug, Clone)]
pub struct WorldSpec {
    /// Name of the world.
    pub name: String,
    /// Static walls.
    pub walls: Vec<Wall>,
    /// Free objects.
    pub boxes: Vec<BoxObject>,
    /// Robot start pose.
    pub start: Pose,
    /// The base.
    pub base: BaseInfo,
    /// Robot mass (kg).
    pub robot_mass: f64,
    /// Control period (s).
    pub period: f64,
    /// Physics steps per control period.
    pub substeps: u32,
    /// Twist commands are held this long (s).
    pub cmd_timeout: f64,
}

/// A running world.
pub struct Sim {
    spec: WorldSpec,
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
    params: IntegrationParameters,
    robot: RigidBodyHandle,
    robot_collider: ColliderHandle,
    objects: Vec<(String, RigidBodyHandle)>,
    /// Per object: its belief-world body and casters (ground truth).
    casters: Vec<(namo::model::Body, Vec<namo::model::Support>)>,
    /// Forces held on objects during the next [`Sim::step`]: object index
    /// and wrench (point in the object frame, force in the world frame).
    forces: Vec<(usize, namo::model::Wrench)>,
    names: HashMap<ColliderHandle, String>,
    cmd: Twist,
    cmd_time: f64,
    estop_until: Option<f64>,
    applied: Twist,
    t: f64,
    seq: u64,
}

impl std::fmt::Debug for Sim {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Sim")
            .field("world", &self.spec.name)
            .field("t", &self.t)
            .finish_non_exhaustive()
    }
}

fn pose_of(b: &RigidBody) -> Pose {
    let p = b.translation();
    Pose {
        x: f64::from(p.x),
        y: f64::from(p.y),
        theta: f64::from(b.rotation().angle()),
    }
}

impl Sim {
    /// Builds the world of `spec`.
    pub fn new(spec: WorldSpec) -> Self {
        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        let mut names = HashMap::new();
        for (i, w) in spec.walls.iter().enumerate() {
            let c = ColliderBuilder::cuboid(w.hx as f32, w.hy as f32)
                .translation(Vector::new(w.x as f32, w.y as f32))
                .friction(0.3)
                .build();
            let h = colliders.insert(c);
            names.insert(h, format!("wall{i}"));
        }
        let mut objects = Vec::new();
        let mut casters = Vec::new();
        for b in &spec.boxes {
            casters.push((
                namo::model::Body {
                    half: b.half,
                    mass: b.mass,
                },
                b.casters.clone(),
            ));
            let area = (4.0 * b.half.0 * b.half.1) as f32;
            let body = RigidBodyBuilder::dynamic()
                .translation(Vector::new(b.pose.x as f32, b.pose.y as f32))
                .rotation(b.pose.theta as f32)
                .linear_damping(b.damping.0 as f32)
                .angular_damping(b.damping.1 as f32)
                .build();
            let h = bodies.insert(body);
            let c = ColliderBuilder::cuboid(b.half.0 as f32, b.half.1 as f32)
                .density(b.mass as f32 / area)
                .friction(0.4)
                .build();
            let ch = colliders.insert_with_parent(c, h, &mut bodies);
            names.insert(ch, b.name.clone());
            objects.push((b.name.clone(), h));
        }
        let r = spec.base.radius as f32;
        let robot = bodies.insert(
            RigidBodyBuilder::dynamic()
                .translation(Vector::new(spec.start.x as f32, spec.start.y as f32))
                .rotation(spec.start.theta as f32)
                .ccd_enabled(true)
                .build(),
        );
        let rc = ColliderBuilder::ball(r)
            .density(spec.robot_mass as f32 / (std::f32::consts::PI * r * r))
            .friction(0.5)
            .build();
        let robot_collider = colliders.insert_with_parent(rc, robot, &mut bodies);
        names.insert(robot_collider, "robot".into());
        let params = IntegrationParameters {
            dt: (spec.period / f64::from(spec.substeps.max(1))) as f32,
            ..IntegrationParameters::default()
        };
        Self {
            spec,
            bodies,
            colliders,
            joints: ImpulseJointSet::new(),
            multibody: MultibodyJointSet::new(),
            soft: SoftBodySet::new(),
            pipeline: PhysicsPipeline::new(),
            broad: BroadPhaseBvh::new(),
            narrow: NarrowPhase::new(),
            islands: IslandManager::new(),
            ccd: CCDSolver::new(),
            params,
            robot,
            robot_collider,
            objects,
            casters,
            forces: Vec::new(),
            names,
            cmd: Twist::default(),
            cmd_time: f64::NEG_INFINITY,
            estop_until: None,
            applied: Twist::default(),
            t: 0.0,
            seq: 0,
        }
    }

    /// The world's description.
    pub fn spec(&self) -> &WorldSpec {
        &self.spec
    }

    /// Robot time (s).
    pub fn time(&self) -> f64 {
        self.t
    }

    /// Sets the twist to hold (clamped to the base's limits). Ignored during
    /// an e-stop hold.
    pub fn set_twist(&mut self, t: Twist) {
        if self.estop_until.is_some_and(|u| self.t < u) {
            return;
        }
        self.estop_until = None;
        let b = &self.spec.base;
        let clamp = |x: f64, m: f64| if x.is_finite() { x.clamp(-m, m) } else { 0.0 };
        self.cmd = Twist {
            v: clamp(t.v, b.max_v),
            w: clamp(t.w, b.max_w),
        };
        self.cmd_time = self.t;
    }

    /// Emergency stop: zero command and velocity at once; twists are
    /// ignored for [`ESTOP_HOLD`] seconds.
    pub fn estop(&mut self) {
        self.cmd = Twist::default();
        self.applied = Twist::default();
        self.estop_until = Some(self.t + ESTOP_HOLD);
        let body = &mut self.bodies[self.robot];
        body.set_linvel(Vector::ZERO, true);
        body.set_angvel(0.0, true);
    }

    /// Advances one control period.
    pub fn step(&mut self) {
        let watchdog = self.t - self.cmd_time > self.spec.cmd_timeout;
        self.applied = if watchdog || self.estop_until.is_some_and(|u| self.t < u) {
            Twist::default()
        } else {
            self.cmd
        };
        for _ in 0..self.spec.substeps.max(1) {
            let body = &mut self.bodies[self.robot];
            let th = body.rotation().angle();
            let v = self.applied.v as f32;
            body.set_linvel(Vector::new(v * th.cos(), v * th.sin()), true);
            body.set_angvel(self.applied.w as f32, true);
            let sub = f64::from(self.params.dt);
            for (k, w) in &self.forces {
                let (h, model) = (self.objects[*k].1, self.casters[*k].0);
                let b = &mut self.bodies[h];
                let th = f64::from(b.rotation().angle());
                let (rx, ry) = (th.cos() * w.px - th.sin() * w.py, th.sin() * w.px + th.cos() * w.py);
                let tau = rx * w.fy - ry * w.fx;
                let v = b.linvel();
                b.set_linvel(
                    Vector::new(
                        v.x + (sub * w.fx / model.mass) as f32,
                        v.y + (sub * w.fy / model.mass) as f32,
                    ),
                    true,
                );
                b.set_angvel(b.angvel() + (sub * tau / model.inertia()) as f32, true);
            }
            for ((_, h), (model, supports)) in self.objects.iter().zip(&self.casters) {
                if supports.is_empty() {
                    continue;
                }
                let b = &mut self.bodies[*h];
                let p = b.translation();
                let v = b.linvel();
                let mut st = namo::model::State {
                    x: f64::from(p.x),
                    y: f64::from(p.y),
                    theta: f64::from(b.rotation().angle()),
                    vx: f64::from(v.x),
                    vy: f64::from(v.y),
                    w: f64::from(b.angvel()),
                };
                namo::model::resist(model, supports, &mut st, sub, namo::model::ITERATIONS);
                b.set_linvel(Vector::new(st.vx as f32, st.vy as f32), true);
                b.set_angvel(st.w as f32, true);
            }
            self.pipeline.step(
                Vector::ZERO,
                &self.params,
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
        }
        self.forces.clear();
        self.t += self.spec.period;
        self.seq += 1;
    }

    /// Holds a force on object `name` during the next [`Sim::step`]: at
    /// `(px, py)` in the object's frame, `(fx, fy)` in the world frame (N).
    pub fn apply_force(&mut self, name: &str, px: f64, py: f64, fx: f64, fy: f64) -> Result<(), String> {
        let k = self
            .objects
            .iter()
            .position(|(n, _)| n == name)
            .ok_or_else(|| format!("no object named `{name}`"))?;
        self.forces.push((k, namo::model::Wrench { px, py, fx, fy }));
        Ok(())
    }

    /// The robot's state now.
    pub fn state(&self) -> RobotState {
        let b = &self.bodies[self.robot];
        let pose = pose_of(b);
        let lv = b.linvel();
        let v = f64::from(lv.x) * pose.theta.cos() + f64::from(lv.y) * pose.theta.sin();
        let mut contacts: Vec<String> = self
            .narrow
            .contact_pairs_with(self.robot_collider)
            .filter(|p| p.has_any_active_contact())
            .filter_map(|p| {
                let other = if p.collider1 == self.robot_collider {
                    p.collider2
                } else {
                    p.collider1
                };
                self.names.get(&other).cloned()
            })
            .collect();
        contacts.sort();
        RobotState {
            seq: self.seq,
            t: self.t,
            pose,
            twist: Twist {
                v,
                w: f64::from(b.angvel()),
            },
            cmd: self.applied,
            contacts,
            estopped: self.estop_until.is_some_and(|u| self.t < u),
        }
    }

    /// The tracked objects now.
    pub fn objects(&self) -> Objects {
        Objects {
            t: self.t,
            objects: self
                .objects
                .iter()
                .map(|(name, h)| {
                    let b = &self.bodies[*h];
                    let v = b.linvel();
                    ObjectState {
                        name: name.clone(),
                        pose: pose_of(b),
                        vx: f64::from(v.x),
                        vy: f64::from(v.y),
                        w: f64::from(b.angvel()),
                    }
                })
                .collect(),
        }
    }

    /// What the robot says about itself on `robots/{robot}/info`.
    pub fn info(&self, robot: &str, clock: ClockMode) -> RobotInfo {
        RobotInfo {
            interface: robot_interface::INTERFACE_VERSION,
            robot: robot.to_string(),
            kind: "diff_drive".into(),
            clock,
            period: self.spec.period,
            cmd_timeout: self.spec.cmd_timeout,
            base: self.spec.base.clone(),
            world: self.spec.name.clone(),
        }
    }
}
