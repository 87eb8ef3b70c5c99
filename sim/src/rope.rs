//! The rope world (seed 002) served as robot `arm` (`kind: "rope_arm"`): a
//! gripper holding a rigid handle tied to the rope's end; moves of eq. (14) in,
//! the gripper's state and the detected control points out. The physics is
//! [`rope::RopeWorld`], the same world the in-process experiments use.

use mission_bus::{Bus, BusError};
use robot_interface::{self as ri, ArmState, ClockMode, GripperMove, MoveReport, Pose, RopeDetection, RopeReset};
use rope::{Action, Plan, RopeParams, RopeWorld};
use serde::Deserialize;

use crate::physics::ESTOP_HOLD;
use crate::serve::{Clocked, Robot, WorldServer, publish, put_json, start_world};

/// The state period of a served rope (s): the camera's frame rate and the
/// lockstep client's unit of time.
pub const PERIOD: f64 = 0.02;

/// A rope world: the rope, the handle, the gripper and the camera.
#[derive(Debug, Clone, PartialEq)]
pub struct RopeSpec {
    /// World name.
    pub name: String,
    /// Every number of the world.
    pub params: RopeParams,
}

/// The shipped rope worlds: name, description, start curvature (rad/m).
pub const ROPE_WORLDS: &[(&str, &str, f64)] = &[
    (
        "rope",
        "a 1 m rope lying straight on a table, its end held by a gripper through a 0.5 m handle (seed 002, Fig. 5)",
        0.0,
    ),
    (
        "rope-bent",
        "the rope world with the rope lying in an arc (curvature 1 rad/m, bending to the left)",
        1.0,
    ),
];

/// The rope world `name`, if it is one.
pub fn rope_world(name: &str) -> Option<RopeSpec> {
    ROPE_WORLDS.iter().find(|w| w.0 == name).map(|w| RopeSpec {
        name: w.0.to_string(),
        params: RopeParams {
            start_curvature: w.2,
            ..RopeParams::default()
        },
    })
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRopeScenario {
    name: String,
    #[serde(default)]
    #[allow(dead_code)]
    description: Option<String>,
    rope: RopeParams,
}

/// A rope scenario file: `name`, an optional `description`, and `rope:` with any
/// of [`RopeParams`]' fields (the rest keep their defaults):
///
/// ```yaml
/// name: stiff-cable
/// rope: {length: 0.8, segments: 16, bend_stiffness: 0.05, table_friction: 0.3}
/// ```
///
/// Errors read `FILE:LINE:COL: error: ...` with a help line.
pub fn parse_scenario(file: &str, text: &str) -> Result<RopeSpec, String> {
    const HELP: &str = "see the rope scenario format in sim/src/rope.rs or docs/rope.md";
    let raw: RawRopeScenario = crate::scenario::from_yaml(file, text, HELP)?;
    if let Err(e) = raw.rope.check() {
        // The message names the parameter: point at its line.
        let (line, col) = e
            .split('`')
            .nth(1)
            .and_then(|key| {
                text.lines()
                    .enumerate()
                    .find_map(|(i, l)| l.find(&format!("{key}:")).map(|c| (i + 1, c + 1)))
            })
            .unwrap_or((1, 1));
        return Err(format!("{file}:{line}:{col}: error: {e}\n  help: {HELP}"));
    }
    Ok(RopeSpec {
        name: raw.name,
        params: raw.rope,
    })
}

/// Whether a scenario file describes a rope world (it has a top-level `rope:`).
pub fn is_rope_scenario(text: &str) -> bool {
    text.lines().any(|l| l.starts_with("rope:"))
}

/// A running rope world with the robot-side rules: bounded moves, e-stop,
/// fail-safe bad input, reset.
#[derive(Debug)]
pub struct RopeSim {
    spec: RopeSpec,
    world: RopeWorld,
    seed: u64,
    resets: u64,
    /// Robot time before the last reset (s): time never goes back.
    t0: f64,
    plan: Option<Plan>,
    report: Option<MoveReport>,
    detection: RopeDetection,
    estop_until: Option<f64>,
    seq: u64,
}

impl RopeSim {
    /// Builds the world: the gripper home, the rope laid out; `seed` seeds the
    /// camera's noise.
    pub fn new(spec: RopeSpec, seed: u64) -> Result<Self, String> {
        let mut world = RopeWorld::new(&spec.params, seed)?;
        let detection = RopeDetection {
            t: 0.0,
            points: world.detect(),
        };
        Ok(Self {
            spec,
            world,
            seed,
            resets: 0,
            t0: 0.0,
            plan: None,
            report: None,
            detection,
            estop_until: None,
            seq: 0,
        })
    }

    /// The world's description.
    pub fn spec(&self) -> &RopeSpec {
        &self.spec
    }

    /// The physics.
    pub fn world(&self) -> &RopeWorld {
        &self.world
    }

    /// Robot time (s).
    pub fn time(&self) -> f64 {
        self.t0 + self.world.time()
    }

    fn estopped(&self) -> bool {
        self.estop_until.is_some_and(|u| self.time() < u)
    }

    fn substeps(&self) -> usize {
        (PERIOD / self.spec.params.dt).round().max(1.0) as usize
    }

    /// Starts a move, replacing the one under way; ignored during an e-stop.
    /// A move with a value that is not a finite number stops the gripper where
    /// it is instead: a robot does not go on with a command it cannot read.
    pub fn set_move(&mut self, m: GripperMove) {
        if self.estopped() {
            return;
        }
        let Some(action) = Action::from_slice(&[m.r, m.theta, m.phi]) else {
            self.stop();
            return;
        };
        let plan = self.world.plan(action, 0.0);
        let e = plan.motion().executed;
        self.report = Some(MoveReport {
            id: m.id,
            executed: [e.r, e.theta, e.phi],
            clipped: plan.motion().clipped,
            done: plan.done(),
            stopped: false,
        });
        self.plan = Some(plan);
    }

    /// Stops the move under way where the gripper is.
    pub fn stop(&mut self) {
        if self.plan.take().is_some()
            && let Some(r) = &mut self.report
        {
            r.done = true;
            r.stopped = true;
        }
    }

    /// Emergency stop: the gripper stands at once, moves are ignored for
    /// [`ESTOP_HOLD`] seconds.
    pub fn estop(&mut self) {
        self.stop();
        self.estop_until = Some(self.time() + ESTOP_HOLD);
    }

    /// Lays the rope out again with the gripper home (a move under way is
    /// stopped); the camera's noise goes on with a new stream.
    pub fn reset(&mut self, r: RopeReset) -> Result<(), String> {
        let params = RopeParams {
            start_curvature: r.curvature.unwrap_or(self.spec.params.start_curvature),
            ..self.spec.params.clone()
        };
        self.resets += 1;
        let world = RopeWorld::new(&params, self.seed.wrapping_add(self.resets.wrapping_mul(0x9E37_79B9)))?;
        self.stop();
        self.t0 = self.time();
        self.world = world;
        self.detection = RopeDetection {
            t: self.time(),
            points: self.world.detect(),
        };
        Ok(())
    }

    /// Advances one period: the move goes on (or the gripper holds), then the
    /// camera takes an image.
    pub fn step(&mut self) {
        let n = self.substeps();
        match &mut self.plan {
            Some(plan) => {
                if self.world.advance(plan, n) {
                    self.plan = None;
                    if let Some(r) = &mut self.report {
                        r.done = true;
                    }
                }
            }
            None => self.world.hold(n),
        }
        self.detection = RopeDetection {
            t: self.time(),
            points: self.world.detect(),
        };
        self.seq += 1;
    }

    /// What the robot says about itself.
    pub fn info(&self, robot: &str, clock: ClockMode) -> ri::RopeArmInfo {
        let p = &self.spec.params;
        ri::RopeArmInfo {
            interface: ri::INTERFACE_VERSION,
            robot: robot.to_string(),
            kind: "rope_arm".into(),
            clock,
            period: PERIOD,
            world: self.spec.name.clone(),
            handle: p.handle,
            max_translation: p.max_translation,
            max_rotation: p.max_rotation,
            linear_speed: p.linear_speed,
            angular_speed: p.angular_speed,
            area_radius: p.area_radius,
            area_rotation: p.area_rotation,
            rope: ri::RopeInfo {
                length: p.length,
                control_points: p.control_points,
                detection_noise: p.detection_noise,
            },
            can_reset: true,
            rejected: Default::default(),
        }
    }

    /// The robot's state message.
    pub fn state(&self) -> ArmState {
        let [x, y, theta] = self.world.gripper();
        ArmState {
            seq: self.seq,
            t: self.time(),
            gripper: Pose { x, y, theta },
            moving: self.plan.as_ref().is_some_and(Plan::moving),
            last_move: self.report,
            estopped: self.estopped(),
        }
    }

    /// The latest detection of the control points.
    pub fn detection(&self) -> &RopeDetection {
        &self.detection
    }
}

impl Clocked for RopeSim {
    fn tick(&mut self) {
        self.step();
    }
    fn period(&self) -> f64 {
        PERIOD
    }
    fn state_json(&self) -> Result<Vec<u8>, String> {
        serde_json::to_vec(&self.state()).map_err(|e| e.to_string())
    }
}

/// A rope world being served. Dropping it stops the clock and withdraws the
/// liveliness token.
pub type RopeServer = WorldServer<RopeSim>;

impl Robot for RopeSim {
    fn time(&self) -> f64 {
        RopeSim::time(self)
    }
    fn publish_state(&self, bus: &Bus, robot: &str) {
        put_json(bus, robot, ri::STATE, &self.state());
        put_json(bus, robot, ri::ROPE, self.detection());
    }
    fn estop(&mut self) {
        RopeSim::estop(self);
    }
}

impl RopeServer {
    /// Serves `sim` as robot `robot` on `bus` with the given clock.
    pub fn start(bus: &Bus, sim: RopeSim, robot: &str, clock: ClockMode) -> Result<Self, BusError> {
        let info = serde_json::to_vec(&sim.info(robot, clock)).map_err(|e| BusError::Zenoh(e.to_string()))?;
        start_world(bus, sim, robot, clock, info, |d| {
            // A move that cannot be read stops the gripper: fail safe.
            d.command::<GripperMove>(ri::CMD_MOVE, RopeSim::set_move, RopeSim::stop)?;
            d.answer_json(ri::ROPE, |w| w.detection().clone())?;
            let (bus, robot) = (d.bus.clone(), d.robot.clone());
            d.answer(ri::RESET, move |w, payload| {
                let r: RopeReset = if payload.is_empty() {
                    RopeReset::default()
                } else {
                    serde_json::from_slice(payload)
                        .map_err(|e| format!("a reset request is {{\"curvature\": RAD_PER_M}} or empty: {e}"))?
                };
                w.reset(r)?;
                publish(w, &bus, &robot);
                w.state_json()
            })
        })
    }
}
