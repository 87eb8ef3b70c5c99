//! The worlds `sim serve` knows, by name.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use robot_interface::{BaseInfo, Pose};

use crate::physics::{BoxObject, Wall, WorldSpec};

/// Names and one-line descriptions of the built-in worlds.
pub const WORLDS: &[(&str, &str)] = &[
    (
        "room",
        "a 4 m x 3 m walled room, a differential-drive robot on the west side and a free 0.4 m box (8 kg) east of it",
    ),
    (
        "namo-exp1",
        "NAMO office, Exp. 1: square table static (two locked casters), rectangular one with a locked wheel on its left",
    ),
    ("namo-exp2", "NAMO office, Exp. 2: both tables free"),
    (
        "namo-exp3",
        "NAMO office, Exp. 3: square table static, rectangular one free",
    ),
];

/// Every world `sim serve` knows, office and hand worlds: name and a
/// one-line description.
pub fn list() -> Vec<(&'static str, &'static str)> {
    WORLDS
        .iter()
        .copied()
        .chain(crate::hand::HAND_WORLDS.iter().map(|w| (w.name, w.description)))
        .chain(crate::rope::ROPE_WORLDS.iter().map(|w| (w.0, w.1)))
        .collect()
}

/// A world of either kind.
#[derive(Debug, Clone)]
pub enum World {
    /// A differential-drive robot in a room or office (robot `base`).
    Office(WorldSpec),
    /// The two-finger hand with its object (robot `hand`).
    Hand(crate::hand::HandSpec),
    /// A rope on a table and an arm holding its end (robot `arm`).
    Rope(crate::rope::RopeSpec),
}

impl World {
    /// The name its robot is served under by default.
    pub fn robot(&self) -> &'static str {
        match self {
            World::Office(_) => "base",
            World::Hand(_) => "hand",
            World::Rope(_) => "arm",
        }
    }
}

/// Builds world `name` of any kind (see [`build`] for the office ones); a
/// scenario file with a top-level `rope:` is a rope world.
pub fn build_any(name: &str, seed: u64) -> Result<World, String> {
    if let Some(h) = crate::hand::hand_world(name) {
        return Ok(World::Hand(h));
    }
    if let Some(r) = crate::rope::rope_world(name) {
        return Ok(World::Rope(r));
    }
    if name.ends_with(".yaml") || name.ends_with(".yml") {
        let text = std::fs::read_to_string(name).map_err(|e| format!("{name}: {e}"))?;
        if crate::rope::is_rope_scenario(&text) {
            return crate::rope::parse_scenario(name, &text).map(World::Rope);
        }
    }
    build(name, seed).map(World::Office)
}

/// A world being served, of either kind.
#[derive(Debug)]
pub enum Served {
    /// An office world.
    Office(crate::Server),
    /// A hand world.
    Hand(crate::hand::HandServer),
    /// A rope world.
    Rope(crate::rope::RopeServer),
}

impl Served {
    /// Messages received that did not parse.
    pub fn bad_messages(&self) -> u64 {
        match self {
            Served::Office(s) => s.bad_messages(),
            Served::Hand(s) => s.bad_messages(),
            Served::Rope(s) => s.bad_messages(),
        }
    }
}

/// Serves `world` as robot `robot` (its default name when `None`); `seed` seeds
/// the rope's camera noise.
pub fn serve(
    bus: &mission_bus::Bus,
    world: World,
    robot: Option<&str>,
    clock: robot_interface::ClockMode,
    seed: u64,
) -> Result<Served, mission_bus::BusError> {
    let name = robot.unwrap_or(world.robot()).to_string();
    Ok(match world {
        World::Office(spec) => Served::Office(crate::Server::start(bus, crate::Sim::new(spec), &name, clock)?),
        World::Hand(spec) => Served::Hand(crate::hand::HandServer::start(
            bus,
            crate::hand::HandSim::new(spec),
            &name,
            clock,
        )?),
        World::Rope(spec) => Served::Rope(crate::rope::RopeServer::start(
            bus,
            crate::rope::RopeSim::new(spec, seed).map_err(mission_bus::BusError::Zenoh)?,
            &name,
            clock,
        )?),
    })
}

/// Builds office world `name`; `seed` jitters initial poses by up to 1 cm so runs
/// differ between seeds and repeat for one.
pub fn build(name: &str, seed: u64) -> Result<WorldSpec, String> {
    if let Some((_, text)) = crate::scenario::SHIPPED.iter().find(|(n, _)| *n == name) {
        return crate::scenario::parse(&format!("sim/scenarios/{name}.yaml"), text).map(|s| s.spec);
    }
    if name.ends_with(".yaml") || name.ends_with(".yml") {
        return crate::scenario::load(std::path::Path::new(name)).map(|s| s.spec);
    }
    match name {
        "room" => Ok(room(seed)),
        other => {
            let known: Vec<&str> = list().iter().map(|w| w.0).collect();
            Err(format!(
                "unknown world `{other}`; known worlds: {} (`sim worlds` describes them)",
                known.join(", ")
            ))
        }
    }
}

fn room(seed: u64) -> WorldSpec {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut jitter = || rng.random_range(-0.01..=0.01);
    WorldSpec {
        name: "room".into(),
        walls: Wall::around(4.0, 3.0, 0.05),
        boxes: vec![BoxObject {
            name: "box".into(),
            pose: Pose {
                x: 0.3 + jitter(),
                y: jitter(),
                theta: 0.0,
            },
            half: (0.2, 0.2),
            mass: 8.0,
            damping: (3.0, 3.0),
            casters: Vec::new(),
        }],
        start: Pose {
            x: -1.2,
            y: 0.0,
            theta: 0.0,
        },
        base: BaseInfo {
            radius: 0.25,
            max_v: 0.8,
            max_w: 2.0,
        },
        robot_mass: 60.0,
        period: 0.02,
        substeps: 2,
        cmd_timeout: 0.5,
        arms: None,
        wrist_noise: 0.0,
        goal: None,
    }
}
