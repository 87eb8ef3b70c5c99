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

impl Wall {
    /// The four walls of a `w` x `h` room centred at the origin, `2 t` thick.
    pub fn around(w: f64, h: f64, t: f64) -> Vec<Wall> {
        vec![
            Wall {
                x: 0.0,
                y: h / 2.0 + t,
                hx: w / 2.0 + 2.0 * t,
                hy: t,
            },
            Wall {
                x: 0.0,
                y: -h / 2.0 - t,
                hx: w / 2.0 + 2.0 * t,
                hy: t,
            },
            Wall {
                x: w / 2.0 + t,
                y: 0.0,
                hx: t,
                hy: h / 2.0,
            },
            Wall {
                x: -w / 2.0 - t,
                y: 0.0,
                hx: t,
                hy: h / 2.0,
            },
        ]
    }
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
    /// The robot's two planar arms, if it has them.
    pub arms: Option<robot_interface::ArmsInfo>,
    /// Standard deviation of the wrist force readings (N).
    pub wrist_noise: f64,
    /// The task's goal point, if the world has one (served on the map).
    pub goal: Option<(f64, f64)>,
}

impl WorldSpec {
    /// The map a map server would give: walls, the objects' footprints
    /// and the goal.
    pub fn map(&self) -> robot_interface::WorldMap {
        let walls: Vec<robot_interface::MapRect> = self
            .walls
            .iter()
            .map(|w| robot_interface::MapRect {
                x: w.x,
                y: w.y,
                theta: 0.0,
                hx: w.hx,
                hy: w.hy,
            })
            .collect();
        let bounds = walls.iter().fold(
            (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY),
            |b, w| {
                (
                    b.0.min(w.x - w.hx),
                    b.1.max(w.x + w.hx),
                    b.2.min(w.y - w.hy),
                    b.3.max(w.y + w.hy),
                )
            },
        );
        let bounds = if bounds.0.is_finite() {
            bounds
        } else {
            (-5.0, 5.0, -5.0, 5.0)
        };
        robot_interface::WorldMap {
            bounds,
            walls,
            objects: self
                .boxes
                .iter()
                .map(|b| robot_interface::MapObject {
                    name: b.name.clone(),
                    half: b.half,
                })
                .collect(),
            goal: self.goal,
        }
    }
}

#[derive(Debug, Clone)]
struct Held {
    object: usize,
    /// Grasp points, object frame.
    points: [(f64, f64); 2],
    /// Gripper target points (world) one substep ago.
    last: Option<[(f64, f64); 2]>,
}

/// A running world.
pub struct Sim {
    spec: WorldSpec,
    world: planar::World,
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
    grippers: [Pose; 2],
    gripper_cmd: robot_interface::GripperTwists,
    gripper_cmd_time: f64,
    held: Option<Held>,
    wrist: [robot_interface::Wrist; 2],
    noise: rand_chacha::ChaCha8Rng,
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

/// The walls, static colliders named `wall0`, `wall1`, ...
fn insert_walls(walls: &[Wall], colliders: &mut ColliderSet, names: &mut HashMap<ColliderHandle, String>) {
    for (i, w) in walls.iter().enumerate() {
        let c = ColliderBuilder::cuboid(w.hx as f32, w.hy as f32)
            .translation(Vector::new(w.x as f32, w.y as f32))
            .friction(0.3)
            .build();
        let h = colliders.insert(c);
        names.insert(h, format!("wall{i}"));
    }
}

/// The free objects: their bodies (named) and, per object, its
/// belief-world body and casters.
type Boxes = (
    Vec<(String, RigidBodyHandle)>,
    Vec<(namo::model::Body, Vec<namo::model::Support>)>,
);

/// The free objects, dynamic bodies with a collider each.
fn insert_boxes(
    boxes: &[BoxObject],
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
    names: &mut HashMap<ColliderHandle, String>,
) -> Boxes {
    let mut objects = Vec::new();
    let mut casters = Vec::new();
    for b in boxes {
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
        let ch = colliders.insert_with_parent(c, h, bodies);
        names.insert(ch, b.name.clone());
        objects.push((b.name.clone(), h));
    }
    (objects, casters)
}

/// The robot: a disc at its start pose, with continuous collision detection.
fn insert_robot(
    spec: &WorldSpec,
    bodies: &mut RigidBodySet,
    colliders: &mut ColliderSet,
) -> (RigidBodyHandle, ColliderHandle) {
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
    (robot, colliders.insert_with_parent(rc, robot, bodies))
}

impl Sim {
    /// Builds the world of `spec`.
    pub fn new(spec: WorldSpec) -> Self {
        let mut bodies = RigidBodySet::new();
        let mut colliders = ColliderSet::new();
        let mut names = HashMap::new();
        insert_walls(&spec.walls, &mut colliders, &mut names);
        let (objects, casters) = insert_boxes(&spec.boxes, &mut bodies, &mut colliders, &mut names);
        let (robot, robot_collider) = insert_robot(&spec, &mut bodies, &mut colliders);
        names.insert(robot_collider, "robot".into());
        let integration = planar::integration((spec.period / f64::from(spec.substeps.max(1))) as f32);
        Self {
            spec,
            world: planar::World::new(bodies, colliders, ImpulseJointSet::new(), integration),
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
            grippers: [
                Pose {
                    x: 0.55,
                    y: 0.3,
                    theta: 0.0,
                },
                Pose {
                    x: 0.55,
                    y: -0.3,
                    theta: 0.0,
                },
            ],
            gripper_cmd: robot_interface::GripperTwists::default(),
            gripper_cmd_time: f64::NEG_INFINITY,
            held: None,
            wrist: [robot_interface::Wrist::default(); 2],
            noise: rand_chacha::rand_core::SeedableRng::seed_from_u64(7),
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
        let body = &mut self.world.bodies[self.robot];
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
        let arms_on = !(watchdog_g(self) || self.estop_until.is_some_and(|u| self.t < u));
        self.wrist = [robot_interface::Wrist::default(); 2];
        for _ in 0..self.spec.substeps.max(1) {
            let body = &mut self.world.bodies[self.robot];
            let th = body.rotation().angle();
            let v = self.applied.v as f32;
            body.set_linvel(Vector::new(v * th.cos(), v * th.sin()), true);
            body.set_angvel(self.applied.w as f32, true);
            let sub = f64::from(self.world.dt());
            self.move_grippers(sub, arms_on);
            let grasp_forces = self.grasp_forces(sub);
            let n = f64::from(self.spec.substeps.max(1));
            for (i, (k, w)) in grasp_forces.iter().enumerate() {
                // Wrist readings: the mean over the period, object frame.
                let th = self.object_pose(*k).theta;
                let (c, s) = (th.cos(), th.sin());
                self.wrist[i].fx += (c * w.fx + s * w.fy) / n;
                self.wrist[i].fy += (-s * w.fx + c * w.fy) / n;
            }
            // Forces, then the casters' friction, at the velocity level;
            // rapier integrates and handles contacts.
            for k in 0..self.objects.len() {
                let wrenches: Vec<namo::model::Wrench> = self
                    .forces
                    .iter()
                    .chain(&grasp_forces)
                    .filter(|(j, _)| *j == k)
                    .map(|(_, w)| *w)
                    .collect();
                let (model, supports) = &self.casters[k];
                if wrenches.is_empty() && supports.is_empty() {
                    continue;
                }
                let mut st = self.object_state(k);
                namo::model::push(model, &mut st, &wrenches, sub);
                namo::model::resist(model, supports, &mut st, sub, namo::model::ITERATIONS);
                let b = &mut self.world.bodies[self.objects[k].1];
                b.set_linvel(Vector::new(st.vx as f32, st.vy as f32), true);
                b.set_angvel(st.w as f32, true);
            }
            self.world.step();
        }
        self.forces.clear();
        if self.held.is_some() && self.spec.wrist_noise > 0.0 {
            for r in &mut self.wrist {
                r.fx += self.spec.wrist_noise * gauss(&mut self.noise);
                r.fy += self.spec.wrist_noise * gauss(&mut self.noise);
            }
        }
        self.t += self.spec.period;
        self.seq += 1;
    }

    /// Sets the gripper twists to hold (base frame), like [`Sim::set_twist`].
    pub fn set_grippers(&mut self, g: robot_interface::GripperTwists) {
        if self.estop_until.is_some_and(|u| self.t < u) {
            return;
        }
        let ok = |v: &[f64; 3]| v.iter().all(|x| x.is_finite());
        self.gripper_cmd = if ok(&g.left) && ok(&g.right) {
            g
        } else {
            robot_interface::GripperTwists::default()
        };
        self.gripper_cmd_time = self.t;
    }

    fn object_pose(&self, k: usize) -> Pose {
        pose_of(&self.world.bodies[self.objects[k].1])
    }

    /// Object `k` as the belief-world physics sees it.
    fn object_state(&self, k: usize) -> namo::model::State {
        let b = &self.world.bodies[self.objects[k].1];
        let (p, v) = (pose_of(b), b.linvel());
        namo::model::State {
            x: p.x,
            y: p.y,
            theta: p.theta,
            vx: f64::from(v.x),
            vy: f64::from(v.y),
            w: f64::from(b.angvel()),
        }
    }

    /// The grippers in the world frame.
    fn grippers_world(&self) -> [(f64, f64); 2] {
        let b = pose_of(&self.world.bodies[self.robot]);
        let (c, s) = (b.theta.cos(), b.theta.sin());
        self.grippers
            .map(|g| (b.x + c * g.x - s * g.y, b.y + s * g.x + c * g.y))
    }

    /// Grasps object `name` with both grippers where they are; each must be
    /// within the arms' grasp distance of the object's boundary.
    pub fn grasp(&mut self, name: &str) -> Result<robot_interface::GraspReply, String> {
        let arms = self.spec.arms.clone().ok_or("this robot has no arms")?;
        let k = self
            .objects
            .iter()
            .position(|(n, _)| n == name)
            .ok_or_else(|| format!("no object named `{name}`"))?;
        let o = self.object_pose(k);
        let (hx, hy) = self.spec.boxes[k].half;
        let (c, s) = (o.theta.cos(), o.theta.sin());
        let mut points = [(0.0, 0.0); 2];
        for (i, (gx, gy)) in self.grippers_world().into_iter().enumerate() {
            let (dx, dy) = (gx - o.x, gy - o.y);
            let (px, py) = (c * dx + s * dy, -s * dx + c * dy);
            // Nearest boundary point.
            let (cx, cy) = (px.clamp(-hx, hx), py.clamp(-hy, hy));
            let (bx, by) = if cx.abs() < hx && cy.abs() < hy {
                if hx - cx.abs() < hy - cy.abs() {
                    (hx * cx.signum(), cy)
                } else {
                    (cx, hy * cy.signum())
                }
            } else {
                (cx, cy)
            };
            let d = (px - bx).hypot(py - by);
            if d > arms.grasp_distance {
                let side = if i == 0 { "left" } else { "right" };
                return Err(format!(
                    "the {side} gripper is {d:.2} m from `{name}`, more than the grasp distance {:.2} m",
                    arms.grasp_distance
                ));
            }
            points[i] = (bx, by);
        }
        // The fingers close on the face: each gripper ends where it holds.
        let b = pose_of(&self.world.bodies[self.robot]);
        let (bc, bs) = (b.theta.cos(), b.theta.sin());
        for (g, (px, py)) in self.grippers.iter_mut().zip(points) {
            let (wx, wy) = (o.x + c * px - s * py, o.y + s * px + c * py);
            let (dx, dy) = (wx - b.x, wy - b.y);
            g.x = bc * dx + bs * dy;
            g.y = -bs * dx + bc * dy;
        }
        self.held = Some(Held {
            object: k,
            points,
            last: None,
        });
        Ok(robot_interface::GraspReply {
            grasped: Some(name.to_string()),
            points: points.to_vec(),
        })
    }

    /// Lets go.
    pub fn release(&mut self) -> robot_interface::GraspReply {
        self.held = None;
        robot_interface::GraspReply {
            grasped: None,
            points: Vec::new(),
        }
    }

    fn move_grippers(&mut self, dt: f64, on: bool) {
        let Some(arms) = &self.spec.arms else { return };
        if !on {
            return;
        }
        let cmds = [self.gripper_cmd.left, self.gripper_cmd.right];
        for (i, (g, v)) in self.grippers.iter_mut().zip(cmds).enumerate() {
            g.x = (g.x + v[0] * dt).clamp(arms.reach_x.0, arms.reach_x.1);
            let (lo, hi) = if i == 0 {
                arms.reach_y
            } else {
                (-arms.reach_y.1, -arms.reach_y.0)
            };
            g.y = (g.y + v[1] * dt).clamp(lo, hi);
            g.theta += v[2] * dt;
        }
    }

    /// The impedance forces of a grasp for this substep.
    fn grasp_forces(&mut self, dt: f64) -> Vec<(usize, namo::model::Wrench)> {
        let Some(max) = self.spec.arms.as_ref().map(|a| a.max_force) else {
            return Vec::new();
        };
        let targets = self.grippers_world();
        let Some(object) = self.held.as_ref().map(|h| h.object) else {
            return Vec::new();
        };
        let st = self.object_state(object);
        let Some(held) = &mut self.held else { return Vec::new() };
        let last = held.last.unwrap_or(targets);
        let out = (0..2)
            .map(|i| {
                let (px, py) = held.points[i];
                let vel = ((targets[i].0 - last[i].0) / dt, (targets[i].1 - last[i].1) / dt);
                let (fx, fy) = namo::plan::grasp_force(targets[i], vel, &st, (px, py), max);
                (held.object, namo::model::Wrench { px, py, fx, fy })
            })
            .collect();
        held.last = Some(targets);
        out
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

    /// The map a map server would give: walls, the objects' footprints
    /// and the goal ([`WorldSpec::map`]).
    pub fn map(&self) -> robot_interface::WorldMap {
        self.spec.map()
    }

    /// The robot's state now.
    pub fn state(&self) -> RobotState {
        let b = &self.world.bodies[self.robot];
        let pose = pose_of(b);
        let lv = b.linvel();
        let v = f64::from(lv.x) * pose.theta.cos() + f64::from(lv.y) * pose.theta.sin();
        let mut contacts: Vec<String> = self
            .world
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
            grippers: if self.spec.arms.is_some() {
                self.grippers.to_vec()
            } else {
                Vec::new()
            },
            grasped: self.held.as_ref().map(|h| self.objects[h.object].0.clone()),
            wrist: if self.held.is_some() {
                self.wrist.to_vec()
            } else {
                Vec::new()
            },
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
                    let b = &self.world.bodies[*h];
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
            arms: self.spec.arms.clone(),
            rejected: Default::default(),
        }
    }
}

fn watchdog_g(s: &Sim) -> bool {
    s.t - s.gripper_cmd_time > s.spec.cmd_timeout
}

/// A standard normal draw (Box-Muller).
fn gauss(rng: &mut rand_chacha::ChaCha8Rng) -> f64 {
    use rand::RngExt;
    let u: f64 = rng.random_range(1e-12..1.0);
    let v: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}
