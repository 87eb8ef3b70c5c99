//! Scenario files: a NAMO office (or any planar room) as YAML.
//!
//! ```yaml
//! name: namo-exp1
//! description: free text
//! room: {width: 8.0, height: 5.0}        # outer walls around the origin (m)
//! walls:                                 # more walls: centre and full size (m)
//!   - {at: [0.0, 1.75], size: [0.1, 1.5]}
//! robot: {start: [-3.0, 0.0, 0.0]}       # x, y (m), heading (rad); wrist_noise: N (default 2)
//! goal: [3.0, 0.0]
//! tables:
//!   - name: square
//!     size: [0.9, 0.9]                   # along the table's x and y (m)
//!     mass: 33                           # kg
//!     pose: [0.0, 0.55, 0.0]
//!     casters: [locked, locked, free, free]   # corners +x+y, +x-y, -x+y, -x-y
//! ```
//!
//! Each caster carries a quarter of the table's weight. A `free` caster
//! swivels and rolls (rolling resistance 0.03 in every direction); a
//! `locked` one neither swivels nor rolls (braked rubber, 2.5 in both
//! directions, 0.2 against turning on the spot): two of them hold a 33 kg
//! table against 400 N, more than the robot's arms give (2 x 150 N).
//! A directional caster is a fixed wheel: `rolls_x` rolls along the
//! table's x axis (0.03) and holds sideways, along its y (2.5, as a locked
//! one); `rolls_y` the other way round. A cart on four `rolls_x` wheels
//! moves along its x and not across it, and turns only as far as its
//! wheels can scrub: the anisotropic class of the seed's Section V-B. This is the simulator's
//! ground truth; the robot's belief is one joint per table (the `namo`
//! crate), and it is never told the casters.

use std::path::Path;

use namo::model::{Joint, Support};
use robot_interface::{BaseInfo, Pose};
use serde::Deserialize;
use serde_saphyr::Spanned;

use crate::physics::{BoxObject, Wall, WorldSpec};

/// A caster's state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Caster {
    /// Swivels and rolls.
    Free,
    /// Braked: neither swivels nor rolls.
    Locked,
    /// A fixed wheel rolling along the table's x axis, holding along its y.
    RollsX,
    /// A fixed wheel rolling along the table's y axis, holding along its x.
    RollsY,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Room {
    width: Spanned<f64>,
    height: Spanned<f64>,
    #[serde(default = "thickness")]
    thickness: f64,
}

fn thickness() -> f64 {
    0.1
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWall {
    at: [f64; 2],
    size: Spanned<[f64; 2]>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawRobot {
    start: [f64; 3],
    /// Standard deviation of the wrist force readings (N).
    #[serde(default = "wrist_noise")]
    wrist_noise: f64,
}

fn wrist_noise() -> f64 {
    2.0
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawTable {
    name: Spanned<String>,
    size: Spanned<[f64; 2]>,
    mass: Spanned<f64>,
    pose: [f64; 3],
    casters: Spanned<Vec<Caster>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: Spanned<String>,
    #[serde(default)]
    #[allow(dead_code)]
    description: Option<String>,
    room: Room,
    #[serde(default)]
    walls: Vec<RawWall>,
    robot: RawRobot,
    goal: [f64; 2],
    #[serde(default)]
    tables: Vec<RawTable>,
}

/// A scenario, ready to simulate.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// The world to build.
    pub spec: WorldSpec,
    /// Where the robot must go.
    pub goal: (f64, f64),
    /// The casters of each table, in file order (ground truth).
    pub casters: Vec<(String, Vec<Caster>)>,
}

/// Where the four casters of a table of half extents `half` stand (table
/// frame), in the file's order (+x+y, +x-y, -x+y, -x-y): 0.9 of the way
/// to each corner.
pub fn caster_points(half: (f64, f64)) -> [(f64, f64); 4] {
    let (hx, hy) = (0.9 * half.0, 0.9 * half.1);
    [(hx, hy), (hx, -hy), (-hx, hy), (-hx, -hy)]
}

/// Load weight and coefficients of one caster at corner `(x, y)`.
pub fn caster_support(c: Caster, x: f64, y: f64) -> Support {
    let (mu_x, mu_y, mt) = match c {
        Caster::Free => (0.03, 0.03, 0.0),
        Caster::Locked => (2.5, 2.5, 0.2),
        Caster::RollsX => (0.03, 2.5, 0.0),
        Caster::RollsY => (2.5, 0.03, 0.0),
    };
    Support {
        joint: Joint {
            wx: x,
            wy: y,
            mu_x,
            mu_y,
            mu_theta: mt,
        },
        load: 0.25,
    }
}

fn located(file: &str, l: &serde_saphyr::Location, msg: impl std::fmt::Display, help: &str) -> String {
    format!(
        "{file}:{}:{}: error: {msg}\n  help: {help}",
        l.line(),
        l.column().max(1)
    )
}

/// Deserialises YAML `text`; a mistake reads `FILE:LINE:COL: error: ...`
/// naming the key on that line, with `help`.
pub(crate) fn from_yaml<T: serde::de::DeserializeOwned>(file: &str, text: &str, help: &str) -> Result<T, String> {
    let options = serde_saphyr::options! { with_snippet: false, strict_booleans: true };
    serde_saphyr::from_str_with_options(text, options).map_err(|e| {
        let mut msg = e.without_snippet().to_string();
        if let Some(i) = msg.rfind(" at line ") {
            msg.truncate(i);
        }
        let (line, col) = e.location().map_or((1, 1), |l| (l.line().max(1), l.column().max(1)));
        // Name the key on that line, when the message does not.
        let key = text
            .lines()
            .nth(line.saturating_sub(1) as usize)
            .and_then(|l| l.split(':').next())
            .map(|k| k.trim().trim_start_matches("- ").trim_start_matches('{').trim())
            .filter(|k| !k.is_empty() && !msg.contains(k));
        let msg = match key {
            Some(k) => format!("`{k}`: {msg}"),
            None => msg,
        };
        format!("{file}:{line}:{col}: error: {msg}\n  help: {help}")
    })
}

/// `v` if it is a positive number; else an error at its place, naming it
/// `what`.
fn positive(file: &str, v: &Spanned<f64>, what: &str) -> Result<f64, String> {
    if v.value.is_finite() && v.value > 0.0 {
        Ok(v.value)
    } else {
        Err(located(
            file,
            &v.referenced,
            format!("{what} must be a positive number, got {}", v.value),
            "use metres and kilograms",
        ))
    }
}

/// The room's outer walls and the file's other walls.
fn walls(file: &str, room: &Room, (w, h): (f64, f64), more: &[RawWall]) -> Result<Vec<Wall>, String> {
    let t = room.thickness.max(0.01) / 2.0;
    let mut walls = Wall::around(w, h, t);
    for wall in more {
        let [sx, sy] = wall.size.value;
        if !(sx > 0.0 && sy > 0.0) {
            return Err(located(
                file,
                &wall.size.referenced,
                "a wall's size must be positive",
                "size: [width, height] in metres",
            ));
        }
        walls.push(Wall {
            x: wall.at[0],
            y: wall.at[1],
            hx: sx / 2.0,
            hy: sy / 2.0,
        });
    }
    Ok(walls)
}

/// Table `tb` as a free object on its casters, checked against the tables
/// before it (`boxes`) and the room (`inside`).
fn table(
    file: &str,
    tb: &RawTable,
    boxes: &[BoxObject],
    inside: impl Fn(f64, f64) -> bool,
) -> Result<BoxObject, String> {
    let name = tb.name.value.clone();
    if boxes.iter().any(|b: &BoxObject| b.name == name) {
        return Err(located(
            file,
            &tb.name.referenced,
            format!("two tables are named `{name}`"),
            "give each table its own name",
        ));
    }
    let [sx, sy] = tb.size.value;
    if !(sx > 0.0 && sy > 0.0) {
        return Err(located(
            file,
            &tb.size.referenced,
            "a table's size must be positive",
            "size: [length, width] in metres",
        ));
    }
    let mass = positive(file, &tb.mass, "mass")?;
    if tb.casters.value.len() != 4 {
        return Err(located(
            file,
            &tb.casters.referenced,
            format!("a table has 4 casters, this one lists {}", tb.casters.value.len()),
            "list them as [+x+y, +x-y, -x+y, -x-y], each `free`, `locked`, `rolls_x` or `rolls_y`",
        ));
    }
    let [x, y, th] = tb.pose;
    if !inside(x, y) {
        return Err(located(
            file,
            &tb.name.referenced,
            format!("table `{name}` is outside the room"),
            "its pose must be within the room",
        ));
    }
    let (hx, hy) = (sx / 2.0, sy / 2.0);
    let supports = tb
        .casters
        .value
        .iter()
        .zip(caster_points((hx, hy)))
        .map(|(c, (cx, cy))| caster_support(*c, cx, cy))
        .collect();
    Ok(BoxObject {
        name,
        pose: Pose { x, y, theta: th },
        half: (hx, hy),
        mass,
        damping: (0.0, 0.0),
        casters: supports,
    })
}

/// The NAMO robot every scenario drives: its base, arms and timing, at
/// `start`, with the file's wrist noise and goal.
fn office_spec(raw: &RawScenario, walls: Vec<Wall>, boxes: Vec<BoxObject>) -> WorldSpec {
    let [rx, ry, rth] = raw.robot.start;
    WorldSpec {
        name: raw.name.value.clone(),
        walls,
        boxes,
        start: Pose {
            x: rx,
            y: ry,
            theta: rth,
        },
        base: BaseInfo {
            radius: 0.3,
            max_v: 0.6,
            max_w: 1.5,
        },
        robot_mass: 120.0,
        period: 0.02,
        substeps: 4,
        cmd_timeout: 0.5,
        arms: Some(robot_interface::ArmsInfo {
            reach_x: (0.3, 0.8),
            reach_y: (0.05, 0.55),
            max_force: 150.0,
            grasp_distance: 0.08,
        }),
        wrist_noise: raw.robot.wrist_noise.max(0.0),
        goal: Some((raw.goal[0], raw.goal[1])),
    }
}

/// Parses scenario `text`; `file` names it in errors, which read
/// `FILE:LINE:COL: error: ...` with a help line.
pub fn parse(file: &str, text: &str) -> Result<Scenario, String> {
    let raw: RawScenario = from_yaml(
        file,
        text,
        "see the scenario format in sim/src/scenario.rs or docs/namo.md",
    )?;
    let (w, h) = (
        positive(file, &raw.room.width, "room width")?,
        positive(file, &raw.room.height, "room height")?,
    );
    let walls = walls(file, &raw.room, (w, h), &raw.walls)?;
    let inside = |x: f64, y: f64| x.abs() < w / 2.0 && y.abs() < h / 2.0;
    let mut boxes = Vec::new();
    let mut casters = Vec::new();
    for tb in &raw.tables {
        boxes.push(table(file, tb, &boxes, inside)?);
        casters.push((tb.name.value.clone(), tb.casters.value.clone()));
    }
    let [rx, ry, _] = raw.robot.start;
    if !inside(rx, ry) || !inside(raw.goal[0], raw.goal[1]) {
        return Err(located(
            file,
            &raw.name.referenced,
            "the robot's start and the goal must be inside the room",
            "check robot.start and goal",
        ));
    }
    Ok(Scenario {
        spec: office_spec(&raw, walls, boxes),
        goal: (raw.goal[0], raw.goal[1]),
        casters,
    })
}

/// The largest scenario file read.
pub const MAX_BYTES: u64 = 1 << 20;

/// Reads and parses a scenario file.
pub fn load(path: &Path) -> Result<Scenario, String> {
    if let Ok(m) = std::fs::metadata(path)
        && m.len() > MAX_BYTES
    {
        return Err(format!(
            "{}:1:1: error: the file is {} bytes, more than the {} MiB a scenario may be\n  help: a scenario is a room, its boxes and a goal: a few kilobytes",
            path.display(),
            m.len(),
            MAX_BYTES >> 20
        ));
    }
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    parse(&path.display().to_string(), &text)
}

/// The shipped scenarios, by name (embedded, so they work from any
/// directory).
pub const SHIPPED: &[(&str, &str)] = &[
    ("namo-exp1", include_str!("../scenarios/namo-exp1.yaml")),
    ("namo-exp2", include_str!("../scenarios/namo-exp2.yaml")),
    ("namo-exp3", include_str!("../scenarios/namo-exp3.yaml")),
];
