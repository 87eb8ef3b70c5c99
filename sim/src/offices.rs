//! A generator of NAMO offices the planner has never seen: a room split
//! by a wall with one or two doorways, two or three tables standing in or
//! beside them on the robot's side, with random sizes, masses (20-80 kg),
//! poses, casters and wrist noise. Every office is a scenario file (the
//! format of [`crate::scenario`]), a pure function of the seed and its
//! index, so a sweep over them can be re-run and any one office served
//! alone (`sim serve office-017.yaml`).
//!
//! Each table is given one of four caster sets, and the file says which
//! (a comment; the robot is never told):
//!
//! - `free`: four free casters, the unconstrained class;
//! - `pivot`: one wheel locked at a random corner, the fixed-point class;
//! - `braked`: the two wheels of one side locked, static for the robot;
//! - `cart`: four fixed wheels rolling along the table's x or y
//!   (`rolls_x`, `rolls_y`), the anisotropic class.
//!
//! Rooms are 7-9 m wide and 4.5-6 m deep (6-7.5 m with two doorways, at
//! least 1.2 m of wall between them). Doorways are 1.0-1.5 m wide, or
//! 1.7-2.0 m when two tables share one
//! (side by side in its mouth, as in the seed's experiments). A third
//! table stands behind a doorway's table or beside it along the wall.
//! Tables never overlap each other or a wall, and the robot's start and the
//! goal are clear of everything.

use std::fmt::Write as _;

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;

/// Thickness of the dividing wall (m).
const WALL: f64 = 0.1;

/// The caster set of a generated table.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Casters {
    /// Four free casters.
    Free,
    /// One locked wheel at corner `0..4` (+x+y, +x-y, -x+y, -x-y).
    Pivot(usize),
    /// Both wheels of one side locked (0: +x, 1: -x, 2: +y, 3: -y).
    Braked(usize),
    /// Four fixed wheels rolling along the table's x (`true`) or y.
    Cart(bool),
}

impl Casters {
    /// The four corner casters, in the scenario's order.
    pub fn corners(self) -> [&'static str; 4] {
        match self {
            Self::Free => ["free"; 4],
            Self::Pivot(k) => {
                let mut c = ["free"; 4];
                c[k] = "locked";
                c
            }
            Self::Braked(side) => {
                // Corners +x+y, +x-y, -x+y, -x-y.
                let on = match side {
                    0 => [0, 1],
                    1 => [2, 3],
                    2 => [0, 2],
                    _ => [1, 3],
                };
                let mut c = ["free"; 4];
                for k in on {
                    c[k] = "locked";
                }
                c
            }
            Self::Cart(x) => [if x { "rolls_x" } else { "rolls_y" }; 4],
        }
    }

    /// What it is, in words (the file's comment).
    pub fn describe(self) -> String {
        let corner = ["+x+y", "+x-y", "-x+y", "-x-y"];
        let side = ["+x", "-x", "+y", "-y"];
        match self {
            Self::Free => "free casters (unconstrained)".into(),
            Self::Pivot(k) => format!("one wheel locked at {} (fixed point)", corner[k]),
            Self::Braked(s) => format!("both wheels on its {} side locked (static)", side[s]),
            Self::Cart(x) => format!(
                "fixed wheels rolling along its {} (anisotropic)",
                if x { "x" } else { "y" }
            ),
        }
    }
}

/// One generated table.
#[derive(Debug, Clone, PartialEq)]
pub struct Table {
    /// Its name in the scenario.
    pub name: String,
    /// Full size along its own x and y (m).
    pub size: (f64, f64),
    /// Mass (kg).
    pub mass: f64,
    /// Pose (x, y, heading).
    pub pose: (f64, f64, f64),
    /// The casters.
    pub casters: Casters,
    /// The doorway it stands in or near.
    pub door: usize,
}

impl Table {
    /// Its footprint, as the planner's rectangles are.
    pub fn rect(&self) -> namo::regions::Rect {
        namo::regions::Rect {
            x: self.pose.0,
            y: self.pose.1,
            theta: self.pose.2,
            hx: self.size.0 / 2.0,
            hy: self.size.1 / 2.0,
        }
    }

    /// World-frame bounding box `(x0, y0, x1, y1)` grown by `m`.
    fn aabb(&self, m: f64) -> (f64, f64, f64, f64) {
        let (c, s) = (self.pose.2.cos().abs(), self.pose.2.sin().abs());
        let hx = 0.5 * (self.size.0 * c + self.size.1 * s) + m;
        let hy = 0.5 * (self.size.0 * s + self.size.1 * c) + m;
        (self.pose.0 - hx, self.pose.1 - hy, self.pose.0 + hx, self.pose.1 + hy)
    }
}

/// A generated office.
#[derive(Debug, Clone, PartialEq)]
pub struct Office {
    /// Its name (`office-NNN`).
    pub name: String,
    /// Room width and height (m).
    pub room: (f64, f64),
    /// Doorways in the dividing wall at x = 0: (centre y, width).
    pub doors: Vec<(f64, f64)>,
    /// The tables.
    pub tables: Vec<Table>,
    /// Robot start (x, y, heading).
    pub start: (f64, f64, f64),
    /// The goal.
    pub goal: (f64, f64),
    /// Wrist force noise (N).
    pub wrist_noise: f64,
}

fn overlaps(a: (f64, f64, f64, f64), b: (f64, f64, f64, f64)) -> bool {
    a.0 < b.2 && b.0 < a.2 && a.1 < b.3 && b.1 < a.3
}

fn pick_casters(rng: &mut ChaCha8Rng) -> Casters {
    let u: f64 = rng.random_range(0.0..1.0);
    if u < 0.3 {
        Casters::Free
    } else if u < 0.55 {
        Casters::Pivot(rng.random_range(0..4))
    } else if u < 0.75 {
        Casters::Braked(rng.random_range(0..4))
    } else {
        Casters::Cart(rng.random_range(0..2) == 0)
    }
}

/// A table's footprint: (along the wall, across it), by kind.
fn pick_size(rng: &mut ChaCha8Rng, min_along: f64) -> (f64, f64) {
    let r2 = |v: f64| (v * 20.0).round() / 20.0;
    match rng.random_range(0..3) {
        // A desk or a long table.
        0 => (
            r2(rng.random_range(1.2..1.6f64).max(min_along)),
            r2(rng.random_range(0.6..0.8)),
        ),
        // A square table.
        1 => {
            let s = r2(rng.random_range(0.8..1.0f64).max(min_along));
            (s, s)
        }
        // A cart.
        _ => (
            r2(rng.random_range(1.0..1.2f64).max(min_along)),
            r2(rng.random_range(0.5..0.6)),
        ),
    }
}

/// Rounded to the centimetre (or to 0.01 of whatever unit).
fn cm(v: f64) -> f64 {
    (v * 100.0).round() / 100.0
}

/// The tables per door and whether a door's two tables stand side by side
/// in it: each door one, a third (or a second with one door) shares a
/// door or stands behind/beside.
fn share_tables(rng: &mut ChaCha8Rng, n_doors: usize, n_tables: usize) -> (Vec<usize>, Vec<bool>) {
    let mut per_door = vec![1usize; n_doors];
    let extra = n_tables - n_doors;
    let mut paired = vec![false; n_doors];
    for _ in 0..extra {
        let d = rng.random_range(0..n_doors);
        per_door[d] += 1;
        paired[d] = rng.random_range(0.0..1.0) < 0.5;
    }
    (per_door, paired)
}

/// The doorways (centre y, width) in a wall of half height `half_h`, wide
/// ones where two tables stand side by side; `None` when they do not fit.
fn draw_doors(rng: &mut ChaCha8Rng, half_h: f64, paired: &[bool]) -> Option<Vec<(f64, f64)>> {
    let mut doors: Vec<(f64, f64)> = Vec::new();
    for &pair in paired {
        let w = cm(if pair {
            rng.random_range(1.7..2.0)
        } else {
            rng.random_range(1.0..1.5)
        });
        let lim = half_h - 0.7 - w / 2.0;
        if lim <= 0.0 {
            return None;
        }
        let c = cm(rng.random_range(-lim..lim));
        // At least 1.2 m of wall between two doorways.
        if doors.iter().any(|(c2, w2)| (c - c2).abs() < (w + w2) / 2.0 + 1.2) {
            return None;
        }
        doors.push((c, w));
    }
    Some(doors)
}

/// What the generated tables are called, by door.
const NAMES: [&str; 3] = ["desk", "table", "cart"];

/// Two tables side by side in the mouth of wide doorway `d` (centre `c`,
/// width `w`).
fn side_by_side(rng: &mut ChaCha8Rng, d: usize, (c, w): (f64, f64), tables: &mut Vec<Table>) {
    let split = c + rng.random_range(-0.2..0.2);
    for (k, sign) in [(0, 1.0), (1, -1.0)] {
        let along_need = (w / 2.0 + sign * (c - split)) - 0.3;
        let size = pick_size(rng, along_need.max(0.5));
        let gap = rng.random_range(0.02..0.12);
        let y = split + sign * (0.01 + size.0 / 2.0);
        tables.push(Table {
            name: format!("{}{}", NAMES[(d * 2 + k) % 3], tables.len() + 1),
            size: (size.1, size.0),
            mass: cm(rng.random_range(20.0..80.0)),
            pose: (cm(-WALL / 2.0 - gap - size.1 / 2.0), cm(y), 0.0),
            casters: pick_casters(rng),
            door: d,
        });
    }
}

/// One table across doorway `d` (centre `c`, width `w`); with `n_here`
/// two, a second one behind it or beside it along the wall.
fn across(rng: &mut ChaCha8Rng, d: usize, (c, w): (f64, f64), n_here: usize, tables: &mut Vec<Table>) {
    let size = pick_size(rng, w - 0.3);
    let gap = rng.random_range(0.02..0.15);
    let y = c + rng.random_range(-0.15..0.15);
    let first = Table {
        name: format!("{}{}", NAMES[d % 3], tables.len() + 1),
        size: (size.1, size.0),
        mass: cm(rng.random_range(20.0..80.0)),
        pose: (cm(-WALL / 2.0 - gap - size.1 / 2.0), cm(y), 0.0),
        casters: pick_casters(rng),
        door: d,
    };
    if n_here <= 1 {
        tables.push(first);
        return;
    }
    let size2 = pick_size(rng, 0.5);
    let behind = rng.random_range(0.0..1.0) < 0.5;
    let (x2, y2, heading) = if behind {
        // Behind the first one (further from the wall), turned either way.
        let turned = rng.random_range(0.0..1.0) < 0.5;
        let depth = if turned { size2.0 } else { size2.1 };
        let x = first.pose.0 - size.1 / 2.0 - rng.random_range(0.3..0.9) - depth / 2.0;
        (
            x,
            c + rng.random_range(-0.5..0.5),
            if turned { std::f64::consts::FRAC_PI_2 } else { 0.0 },
        )
    } else {
        let sign = if rng.random_range(0..2) == 0 { 1.0 } else { -1.0 };
        let y = first.pose.1 + sign * (size.0 / 2.0 + rng.random_range(0.02..0.3) + size2.0 / 2.0);
        (-WALL / 2.0 - rng.random_range(0.02..0.3) - size2.1 / 2.0, y, 0.0)
    };
    tables.push(first);
    tables.push(Table {
        name: format!("{}{}", NAMES[(d + 1) % 3], tables.len() + 1),
        // Its own x across the wall when not turned, along it when turned.
        size: (size2.1, size2.0),
        mass: cm(rng.random_range(20.0..80.0)),
        pose: (cm(x2), cm(y2), heading),
        casters: pick_casters(rng),
        door: d,
    });
}

/// Every table is inside the room, clear of the dividing wall's segments
/// and of each other.
fn tables_fit(room: (f64, f64), tables: &[Table]) -> bool {
    let half_h = room.1 / 2.0;
    let inner = (-room.0 / 2.0 + 0.15, -half_h + 0.15, room.0 / 2.0 - 0.15, half_h - 0.15);
    tables.iter().enumerate().all(|(i, t)| {
        let b = t.aabb(0.0);
        let inside = !(b.0 < inner.0 || b.1 < inner.1 || b.2 > inner.2 || b.3 > inner.3);
        inside && b.2 <= -WALL / 2.0 - 0.01 && !tables[..i].iter().any(|u| overlaps(u.aabb(0.01), b))
    })
}

impl Office {
    /// Office `index` of the family `seed`.
    pub fn generate(seed: u64, index: usize) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed.wrapping_mul(0x9e37_79b9_7f4a_7c15) ^ index as u64);
        // The numbers of doorways and tables are drawn once, so the
        // placements a crowded office rejects more often do not bias the
        // family.
        let n_doors = rng.random_range(1..=2usize);
        let n_tables = rng.random_range(2..=3usize);
        for _ in 0..10_000 {
            if let Some(o) = Self::attempt(&mut rng, index, n_doors, n_tables) {
                return o;
            }
        }
        unreachable!("an office is found within a few hundred attempts")
    }

    fn attempt(rng: &mut ChaCha8Rng, index: usize, n_doors: usize, n_tables: usize) -> Option<Self> {
        // Two doorways need a taller wall between them.
        let height = if n_doors == 1 {
            rng.random_range(4.5..6.0)
        } else {
            rng.random_range(6.0..7.5)
        };
        let room = (cm(rng.random_range(7.0..9.0)), cm(height));
        let half_h = room.1 / 2.0;
        let (per_door, paired) = share_tables(rng, n_doors, n_tables);
        let doors = draw_doors(rng, half_h, &paired)?;
        let mut tables: Vec<Table> = Vec::new();
        for (d, &(c, w)) in doors.iter().enumerate() {
            if paired[d] {
                side_by_side(rng, d, (c, w), &mut tables);
            } else {
                across(rng, d, (c, w), per_door[d], &mut tables);
            }
        }
        if !tables_fit(room, &tables) {
            return None;
        }
        let start = (
            cm(-room.0 / 2.0 + 0.8),
            cm(rng.random_range(-half_h + 0.8..half_h - 0.8)),
            cm(rng.random_range(-1.5..1.5)),
        );
        let goal = (
            cm(room.0 / 2.0 - 0.8),
            cm(rng.random_range(-half_h + 0.8..half_h - 0.8)),
        );
        if tables.iter().any(|t| {
            let b = t.aabb(0.5);
            b.0 < start.0 && start.0 < b.2 && b.1 < start.1 && start.1 < b.3
        }) {
            return None;
        }
        Some(Self {
            name: format!("office-{index:03}"),
            room,
            doors,
            tables,
            start,
            goal,
            wrist_noise: cm(rng.random_range(1.0..5.0)),
        })
    }

    /// The dividing wall's segments between the doorways: (centre y, length).
    pub fn wall_segments(&self) -> Vec<(f64, f64)> {
        let half_h = self.room.1 / 2.0;
        let mut doors = self.doors.clone();
        doors.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut out = Vec::new();
        let mut from = -half_h;
        for (c, w) in doors {
            let to = c - w / 2.0;
            out.push(((from + to) / 2.0, to - from));
            from = c + w / 2.0;
        }
        out.push(((from + half_h) / 2.0, half_h - from));
        out
    }

    /// The office as a scenario file.
    pub fn to_yaml(&self, seed: u64) -> String {
        let mut s = String::new();
        let doors: Vec<String> = self
            .doors
            .iter()
            .map(|(c, w)| format!("{w:.2} m at y = {c:.2}"))
            .collect();
        let _ = writeln!(s, "# Generated by `sim offices --seed {seed}` (office {}).", self.name);
        let _ = writeln!(s, "# Doorways in the wall at x = 0: {}.", doors.join("; "));
        let _ = writeln!(s, "# Ground truth, not told to the robot:");
        for t in &self.tables {
            let _ = writeln!(s, "#   {}: {} kg, {}.", t.name, t.mass, t.casters.describe());
        }
        let _ = writeln!(s, "name: {}", self.name);
        let _ = writeln!(
            s,
            "description: \"A generated office: {} doorway(s), {} tables.\"",
            self.doors.len(),
            self.tables.len()
        );
        let _ = writeln!(s, "room: {{width: {}, height: {}}}", self.room.0, self.room.1);
        let _ = writeln!(s, "walls:");
        for (c, len) in self.wall_segments() {
            let _ = writeln!(s, "  - {{at: [0.0, {:.3}], size: [{WALL}, {:.3}]}}", c, len);
        }
        let _ = writeln!(
            s,
            "robot: {{start: [{}, {}, {}], wrist_noise: {}}}",
            self.start.0, self.start.1, self.start.2, self.wrist_noise
        );
        let _ = writeln!(s, "goal: [{}, {}]", self.goal.0, self.goal.1);
        let _ = writeln!(s, "tables:");
        for t in &self.tables {
            let _ = writeln!(s, "  - name: {}", t.name);
            let _ = writeln!(s, "    size: [{}, {}]", t.size.0, t.size.1);
            let _ = writeln!(s, "    mass: {}", t.mass);
            let _ = writeln!(s, "    pose: [{}, {}, {:.4}]", t.pose.0, t.pose.1, t.pose.2);
            let _ = writeln!(s, "    casters: [{}]", t.casters.corners().join(", "));
        }
        s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn offices_are_seeded_valid_and_varied() {
        let a: Vec<Office> = (0..200).map(|i| Office::generate(0, i)).collect();
        assert_eq!(a[17], Office::generate(0, 17), "a pure function of seed and index");
        assert_ne!(a[17], Office::generate(1, 17), "another seed, another office");
        let mut kinds = [0usize; 4];
        let (mut one_door, mut three) = (0, 0);
        for o in &a {
            assert!(
                (1..=2).contains(&o.doors.len()) && (2..=3).contains(&o.tables.len()),
                "{o:?}"
            );
            one_door += usize::from(o.doors.len() == 1);
            three += usize::from(o.tables.len() == 3);
            for (i, t) in o.tables.iter().enumerate() {
                assert!((20.0..=80.0).contains(&t.mass), "{t:?}");
                // West of the dividing wall, clear of every other table.
                assert!(t.aabb(0.0).2 < -WALL / 2.0, "{t:?}");
                for u in &o.tables[i + 1..] {
                    assert!(!overlaps(t.aabb(0.0), u.aabb(0.0)), "{t:?} overlaps {u:?}");
                }
                kinds[match t.casters {
                    Casters::Free => 0,
                    Casters::Pivot(_) => 1,
                    Casters::Braked(_) => 2,
                    Casters::Cart(_) => 3,
                }] += 1;
            }
            assert!((1.0..=5.0).contains(&o.wrist_noise));
            // It loads as a user's scenario file does.
            let text = o.to_yaml(0);
            let sc = crate::scenario::parse(&format!("{}.yaml", o.name), &text).expect("a valid scenario");
            assert_eq!(sc.casters.len(), o.tables.len());
        }
        assert!(kinds.iter().all(|&k| k >= 40), "every caster set is common: {kinds:?}");
        assert!((50..150).contains(&one_door), "one or two doorways: {one_door}");
        assert!(three >= 40, "three tables in some: {three}");
    }

    #[test]
    fn the_wall_leaves_exactly_the_doorways_open() {
        for i in 0..50 {
            let o = Office::generate(3, i);
            let open: f64 = o.doors.iter().map(|d| d.1).sum();
            let wall: f64 = o.wall_segments().iter().map(|s| s.1).sum();
            assert!((open + wall - o.room.1).abs() < 1e-9, "{o:?}");
            assert!(o.wall_segments().iter().all(|s| s.1 > 0.0));
        }
    }
}
