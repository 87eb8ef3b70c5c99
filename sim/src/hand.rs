//! The two-finger hand world (the BATA hand of seed 001) served as robot
//! `hand`: tendon commands in; joint state, contacts and the object out.
//! The physics is [`hand::world::HandWorld`], the same world MPPI rolls out.

use hand::params::{HandParams, ObjectParams, STEP, TENDON_MAX};
use hand::task::{Condition, START_PINCH, mirrored_goal, pinched_world};
use hand::world::HandWorld;
use mission_bus::{Bus, BusError};
use robot_interface::{self as ri, ClockMode, Fingers, ObjectState, Objects, Pose};

use crate::physics::ESTOP_HOLD;
use crate::serve::{Clocked, Robot, WorldServer, put_json, start_world};

/// Name of the object in `objects` messages.
pub const OBJECT: &str = "object";

/// A hand world: the hand, the object and the task.
#[derive(Debug, Clone, PartialEq)]
pub struct HandSpec {
    /// World name.
    pub name: String,
    /// The hand.
    pub params: HandParams,
    /// The object.
    pub object: ObjectParams,
    /// Where the object is placed between the fingers (m); the goal is the
    /// mirror image of where it settles.
    pub start_x: f64,
    /// Pull on both tendons while the fingers close on it (N).
    pub pinch: f64,
}

/// The shipped hand worlds: Chapter 4's conditions
/// ([`hand::task::CONDITIONS`]).
pub use hand::task::CONDITIONS as HAND_WORLDS;

/// The hand world `name`, if it is one.
pub fn hand_world(name: &str) -> Option<HandSpec> {
    Condition::named(name).map(|c| HandSpec {
        name: c.name.to_string(),
        params: HandParams::default(),
        object: c.object(),
        start_x: c.start_x,
        pinch: START_PINCH,
    })
}

/// A running hand world with the robot-side rules: clamping, e-stop,
/// bad input.
#[derive(Debug)]
pub struct HandSim {
    spec: HandSpec,
    world: HandWorld,
    goal: [f64; 2],
    estop_until: Option<f64>,
    seq: u64,
}

impl HandSim {
    /// Builds the world: the fingers closed on the object at its start.
    pub fn new(spec: HandSpec) -> Self {
        let world = pinched_world(&spec.params, &spec.object, spec.start_x, [spec.pinch; 2]);
        let goal = mirrored_goal(&world).position;
        Self {
            spec,
            world,
            goal,
            estop_until: None,
            seq: 0,
        }
    }

    /// The world's description.
    pub fn spec(&self) -> &HandSpec {
        &self.spec
    }

    /// The physics.
    pub fn world(&self) -> &HandWorld {
        &self.world
    }

    /// The task's goal (m).
    pub fn goal(&self) -> [f64; 2] {
        self.goal
    }

    fn estopped(&self) -> bool {
        self.estop_until.is_some_and(|u| self.world.time() < u)
    }

    /// Sets the tendon forces (N, `[-10, 0]`, negative pulls); ignored
    /// during an e-stop hold.
    pub fn set_tendons(&mut self, cmd: ri::TendonCommand) {
        if self.estopped() {
            return;
        }
        // Commands are negative pulls; the world clamps and zeroes bad ones.
        self.world.set_pull([-cmd.right, -cmd.left]);
    }

    /// Emergency stop: both tendons slack at once, commands ignored for
    /// [`ESTOP_HOLD`] seconds.
    pub fn estop(&mut self) {
        self.world.set_pull([0.0, 0.0]);
        self.estop_until = Some(self.world.time() + ESTOP_HOLD);
    }

    /// Advances one period (one MDP step, 0.01 s).
    pub fn step(&mut self) {
        self.world.step();
        self.seq += 1;
    }

    /// What the robot says about itself.
    pub fn info(&self, robot: &str, clock: ClockMode) -> ri::HandInfo {
        let p = &self.spec.params;
        ri::HandInfo {
            interface: ri::INTERFACE_VERSION,
            robot: robot.to_string(),
            kind: "bata_hand".into(),
            clock,
            period: STEP,
            world: self.spec.name.clone(),
            hand: ri::HandGeometry {
                base_x: p.base_x,
                links: p.links,
                link_radius: p.link_radius,
                tendon_max: TENDON_MAX,
            },
            object: ri::HandObject {
                name: OBJECT.into(),
                mass: self.spec.object.mass,
                radius: self.spec.object.radius,
            },
            goal: Some(self.goal),
            rejected: Default::default(),
        }
    }

    /// The robot's state message.
    pub fn state(&self) -> ri::HandState {
        let s = self.world.state();
        let c = self.world.contacts();
        let pull = self.world.pull();
        let pair = |v: [[f64; 3]; 2]| Fingers {
            right: v[0],
            left: v[1],
        };
        ri::HandState {
            seq: self.seq,
            t: self.world.time(),
            joints: pair(s.q),
            joint_rates: pair(s.qd),
            tendons: Fingers {
                right: -pull[0],
                left: -pull[1],
            },
            contacts: Fingers {
                right: c.links[0],
                left: c.links[1],
            },
            tip_force: Fingers {
                right: c.tip_force[0],
                left: c.tip_force[1],
            },
            estopped: self.estopped(),
        }
    }

    /// The object, as motion capture would report it.
    pub fn objects(&self) -> Objects {
        let s = self.world.state();
        Objects {
            t: self.world.time(),
            objects: vec![ObjectState {
                name: OBJECT.into(),
                pose: Pose {
                    x: s.object[0],
                    y: s.object[1],
                    theta: s.object[2],
                },
                vx: s.object_vel[0],
                vy: s.object_vel[1],
                w: s.object_vel[2],
            }],
        }
    }
}

impl Clocked for HandSim {
    fn tick(&mut self) {
        self.step();
    }
    fn period(&self) -> f64 {
        STEP
    }
    fn state_json(&self) -> Result<Vec<u8>, String> {
        serde_json::to_vec(&self.state()).map_err(|e| e.to_string())
    }
}

/// A hand world being served. Dropping it stops the clock and withdraws
/// the liveliness token.
pub type HandServer = WorldServer<HandSim>;

impl Robot for HandSim {
    fn time(&self) -> f64 {
        self.world.time()
    }
    fn publish_state(&self, bus: &Bus, robot: &str) {
        put_json(bus, robot, ri::STATE, &self.state());
        put_json(bus, robot, ri::OBJECTS, &self.objects());
    }
    fn estop(&mut self) {
        HandSim::estop(self);
    }
}

impl HandServer {
    /// Serves `sim` as robot `robot` on `bus` with the given clock.
    pub fn start(bus: &Bus, sim: HandSim, robot: &str, clock: ClockMode) -> Result<Self, BusError> {
        let info = serde_json::to_vec(&sim.info(robot, clock)).map_err(|e| BusError::Zenoh(e.to_string()))?;
        start_world(bus, sim, robot, clock, info, |d| {
            // An unreadable command leaves both tendons slack (0 N).
            d.command::<ri::TendonCommand>(
                ri::CMD_TENDONS,
                |w, t| w.set_tendons(t),
                |w| {
                    w.set_tendons(ri::TendonCommand::default());
                },
            )?;
            d.answer_json(ri::OBJECTS, HandSim::objects)
        })
    }
}
