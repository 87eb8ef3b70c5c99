//! Free-space regions (Fig. 1): a probabilistic roadmap in the robot's
//! configuration space (a circular footprint, so positions suffice), its
//! connected components as regions, and which movable obstacle separates
//! which regions; opening detection is A* on the same roadmap. Collision
//! is parry2d's (a ball for a node, a capsule for the footprint swept along
//! an edge); graphs are petgraph's.
//!
//! The roadmap is built once against the fixed walls; movable obstacles are
//! applied per query ([`Roadmap::free`]), so checking whether a moved table
//! opened the way costs a few hundred microseconds rather than a new
//! roadmap.

use parry2d::math::{Pose as PPose, Vector};
use parry2d::query::intersection_test;
use parry2d::shape::{Capsule, Cuboid};
use petgraph::graph::{NodeIndex, UnGraph};
use petgraph::unionfind::UnionFind;
use petgraph::visit::{EdgeFiltered, EdgeRef};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use serde::{Deserialize, Serialize};

/// Clearance the NAMO skills keep between the robot's footprint and the
/// obstacles (m): the roadmap's radius is the footprint plus this, so what
/// the planner calls open, `Clear` and `NavToPt` agree on, with room for
/// tracking error.
pub const CLEARANCE: f64 = 0.05;

/// An oriented rectangle: centre, heading, half extents (m).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rect {
    /// Centre x.
    pub x: f64,
    /// Centre y.
    pub y: f64,
    /// Heading (rad).
    pub theta: f64,
    /// Half extent along the rectangle's x.
    pub hx: f64,
    /// Half extent along its y.
    pub hy: f64,
}

impl Rect {
    /// Axis-aligned bounds `(x0, x1, y0, y1)`, grown by `margin`.
    pub fn aabb(&self, margin: f64) -> (f64, f64, f64, f64) {
        let (c, s) = (self.theta.cos().abs(), self.theta.sin().abs());
        let (ex, ey) = (c * self.hx + s * self.hy + margin, s * self.hx + c * self.hy + margin);
        (self.x - ex, self.x + ex, self.y - ey, self.y + ey)
    }

    /// Distance from `p` to the rectangle (0 inside).
    pub fn distance(&self, p: (f64, f64)) -> f64 {
        let (c, s) = (self.theta.cos(), self.theta.sin());
        let (dx, dy) = (p.0 - self.x, p.1 - self.y);
        let (lx, ly) = (c * dx + s * dy, -s * dx + c * dy);
        let (ox, oy) = ((lx.abs() - self.hx).max(0.0), (ly.abs() - self.hy).max(0.0));
        ox.hypot(oy)
    }

    /// Whether it overlaps `other` (touching counts).
    pub fn overlaps(&self, other: &Rect) -> bool {
        let ((pa, ca), (pb, cb)) = (shape(self), shape(other));
        parry2d::query::intersection_test(&pa, &ca, &pb, &cb).map_or(true, |i| i.intersecting)
    }

    /// The gap between it and `other` (0 when they touch or overlap).
    pub fn gap(&self, other: &Rect) -> f64 {
        let ((pa, ca), (pb, cb)) = (shape(self), shape(other));
        parry2d::query::distance(&pa, &ca, &pb, &cb).map_or(0.0, |d| f64::from(d.distance))
    }
}

/// The world as the planner sees it.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Map {
    /// Sampling bounds: x min, x max, y min, y max (m).
    pub bounds: (f64, f64, f64, f64),
    /// Fixed obstacles.
    pub walls: Vec<Rect>,
    /// Movable obstacles, by name.
    pub obstacles: Vec<(String, Rect)>,
    /// Radius of the robot's footprint (m).
    pub radius: f64,
}

impl Map {
    /// The planner's map of a robot's world: the map server's walls and
    /// footprints (robot interface `map`), placed where `objects` says they
    /// are now; `radius` is the robot's footprint. Objects the map knows
    /// but `objects` does not report are left out.
    pub fn from_interface(map: &robot_interface::WorldMap, objects: &robot_interface::Objects, radius: f64) -> Self {
        let rect = |r: &robot_interface::MapRect| Rect {
            x: r.x,
            y: r.y,
            theta: r.theta,
            hx: r.hx,
            hy: r.hy,
        };
        Self {
            bounds: map.bounds,
            walls: map.walls.iter().map(rect).collect(),
            obstacles: map
                .objects
                .iter()
                .filter_map(|o| {
                    let s = objects.objects.iter().find(|s| s.name == o.name)?;
                    Some((
                        o.name.clone(),
                        Rect {
                            x: s.pose.x,
                            y: s.pose.y,
                            theta: s.pose.theta,
                            hx: o.half.0,
                            hy: o.half.1,
                        },
                    ))
                })
                .collect(),
            radius,
        }
    }

    /// The movable obstacles' rectangles, in order.
    pub fn rects(&self) -> Vec<Rect> {
        self.obstacles.iter().map(|(_, r)| *r).collect()
    }
}

/// Roadmap settings.
#[derive(Debug, Clone, Copy)]
pub struct Settings {
    /// Samples drawn.
    pub samples: usize,
    /// Nodes closer than this are connected when the segment is free (m).
    pub connect: f64,
    /// Seed of the sampler.
    pub seed: u64,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            samples: 1500,
            connect: 0.45,
            seed: 1,
        }
    }
}

fn shape(r: &Rect) -> (PPose, Cuboid) {
    (
        PPose::new(Vector::new(r.x as f32, r.y as f32), r.theta as f32),
        Cuboid::new(Vector::new(r.hx as f32, r.hy as f32)),
    )
}

fn ball_hits(p: (f64, f64), radius: f64, r: &Rect) -> bool {
    r.distance(p) < radius
}

fn capsule_hits(a: (f64, f64), b: (f64, f64), radius: f64, r: &Rect) -> bool {
    let cap = Capsule::new(
        Vector::new(a.0 as f32, a.1 as f32),
        Vector::new(b.0 as f32, b.1 as f32),
        radius as f32,
    );
    let (pose, cub) = shape(r);
    intersection_test(&PPose::IDENTITY, &cap, &pose, &cub).map_or(true, |i| i.intersecting)
}

fn overlaps(a: (f64, f64, f64, f64), b: (f64, f64, f64, f64)) -> bool {
    a.0 <= b.1 && b.0 <= a.1 && a.2 <= b.3 && b.2 <= a.3
}

fn dist(a: (f64, f64), b: (f64, f64)) -> f64 {
    (a.0 - b.0).hypot(a.1 - b.1)
}

/// A roadmap of the space the walls leave free for the footprint.
#[derive(Debug, Clone)]
pub struct Roadmap {
    /// Node positions.
    pub nodes: Vec<(f64, f64)>,
    /// Node `i` is `NodeIndex(i)`, edge `k` is `EdgeIndex(k)`; weights are
    /// lengths.
    graph: UnGraph<(f64, f64), f64>,
    /// Each edge's axis-aligned bounds.
    edge_boxes: Vec<(f64, f64, f64, f64)>,
    /// The walls, for attaching query points.
    walls: Vec<Rect>,
    /// Footprint radius (m).
    pub radius: f64,
}

/// What movable obstacles block: per node and per edge, the obstacles
/// (indices into the list given to [`Roadmap::blockers`]) in the way.
#[derive(Debug, Clone)]
pub struct Blockers {
    nodes: Vec<Vec<usize>>,
    edges: Vec<Vec<usize>>,
    rects: Vec<Rect>,
}

/// The roadmap's free part with a set of obstacles in place.
#[derive(Debug, Clone)]
pub struct Free {
    nodes: Vec<bool>,
    edges: Vec<bool>,
    rects: Vec<Rect>,
}

impl Roadmap {
    /// Samples a roadmap of `map`'s free space, ignoring its movable
    /// obstacles.
    pub fn build(map: &Map, s: &Settings) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
        let (x0, x1, y0, y1) = map.bounds;
        let r = map.radius;
        let wall_free = |p: (f64, f64)| !map.walls.iter().any(|w| ball_hits(p, r, w));
        // A jittered grid of the sample count spreads nodes evenly, so
        // narrow passages are not missed by chance.
        let cell = ((x1 - x0) * (y1 - y0) / s.samples.max(1) as f64).sqrt();
        let (nx, ny) = (((x1 - x0) / cell).ceil() as usize, ((y1 - y0) / cell).ceil() as usize);
        let mut graph = UnGraph::new_undirected();
        let mut nodes = Vec::new();
        // Nodes by grid cell, for neighbour search.
        let mut grid: Vec<Vec<usize>> = vec![Vec::new(); nx * ny];
        for i in 0..nx {
            for j in 0..ny {
                let p = (
                    x0 + (i as f64 + rng.random_range(0.0..1.0)) * cell,
                    y0 + (j as f64 + rng.random_range(0.0..1.0)) * cell,
                );
                if p.0 < x1 && p.1 < y1 && wall_free(p) {
                    grid[i * ny + j].push(nodes.len());
                    graph.add_node(p);
                    nodes.push(p);
                }
            }
        }
        let reach = (s.connect / cell).ceil() as usize;
        let mut edge_boxes = Vec::new();
        for i in 0..nx {
            for j in 0..ny {
                for &a in &grid[i * ny + j] {
                    for di in i.saturating_sub(reach)..(i + reach + 1).min(nx) {
                        for dj in j.saturating_sub(reach)..(j + reach + 1).min(ny) {
                            for &b in &grid[di * ny + dj] {
                                if b <= a || dist(nodes[a], nodes[b]) > s.connect {
                                    continue;
                                }
                                let (pa, pb) = (nodes[a], nodes[b]);
                                let bx = (
                                    pa.0.min(pb.0) - r,
                                    pa.0.max(pb.0) + r,
                                    pa.1.min(pb.1) - r,
                                    pa.1.max(pb.1) + r,
                                );
                                let wall = map
                                    .walls
                                    .iter()
                                    .any(|w| overlaps(bx, w.aabb(0.0)) && capsule_hits(pa, pb, r, w));
                                if !wall {
                                    graph.add_edge(NodeIndex::new(a), NodeIndex::new(b), dist(pa, pb));
                                    edge_boxes.push(bx);
                                }
                            }
                        }
                    }
                }
            }
        }
        Self {
            nodes,
            graph,
            edge_boxes,
            walls: map.walls.clone(),
            radius: r,
        }
    }

    /// Number of edges.
    pub fn edge_count(&self) -> usize {
        self.edge_boxes.len()
    }

    /// Calls `node` for each node and `edge` for each edge that `rect`
    /// blocks.
    fn blocked_by(&self, rect: &Rect, mut node: impl FnMut(usize), mut edge: impl FnMut(usize)) {
        let r = self.radius;
        let bx = rect.aabb(r);
        for (i, p) in self.nodes.iter().enumerate() {
            if p.0 >= bx.0 && p.0 <= bx.1 && p.1 >= bx.2 && p.1 <= bx.3 && ball_hits(*p, r, rect) {
                node(i);
            }
        }
        let tight = rect.aabb(0.0);
        for e in self.graph.edge_references() {
            let i = e.id().index();
            if overlaps(self.edge_boxes[i], tight) {
                let (a, b) = (self.nodes[e.source().index()], self.nodes[e.target().index()]);
                if capsule_hits(a, b, r, rect) {
                    edge(i);
                }
            }
        }
    }

    /// Which of `rects` block which nodes and edges.
    pub fn blockers(&self, rects: &[Rect]) -> Blockers {
        let mut nodes = vec![Vec::new(); self.nodes.len()];
        let mut edges = vec![Vec::new(); self.edge_boxes.len()];
        for (k, rect) in rects.iter().enumerate() {
            self.blocked_by(rect, |i| nodes[i].push(k), |i| edges[i].push(k));
        }
        Blockers {
            nodes,
            edges,
            rects: rects.to_vec(),
        }
    }

    /// `fixed` with one more obstacle in place: a moving table checked
    /// against the others without redoing their blocking.
    pub fn free_with(&self, fixed: &Free, rect: &Rect) -> Free {
        let (mut nodes, mut edges) = (fixed.nodes.clone(), fixed.edges.clone());
        self.blocked_by(rect, |i| nodes[i] = false, |i| edges[i] = false);
        let mut rects = fixed.rects.clone();
        rects.push(*rect);
        Free { nodes, edges, rects }
    }

    /// The free roadmap with every obstacle in `rects` in place.
    pub fn free(&self, rects: &[Rect]) -> Free {
        self.blockers(rects).without(&[])
    }

    /// Whether the segment from `a` to `b` is clear of walls and of the
    /// obstacles in `free`.
    pub fn clear(&self, free: &Free, a: (f64, f64), b: (f64, f64)) -> bool {
        let r = self.radius;
        !self.walls.iter().chain(&free.rects).any(|w| capsule_hits(a, b, r, w))
    }

    /// Whether the footprint can go straight from `a` to `b`: clear of
    /// everything, except that an obstacle the footprint at `a` already
    /// overlaps (a robot standing within the clearance margin, or just
    /// bumped; its centre outside the obstacle) only has to be left
    /// behind: `b` farther from it and clear, and the leg never closer to
    /// it than `a` (a leg along a table's face that rounds its corner
    /// would scrape it).
    pub fn leaves(&self, free: &Free, a: (f64, f64), b: (f64, f64)) -> bool {
        let r = self.radius;
        self.walls.iter().chain(&free.rects).all(|w| {
            let (da, db) = (w.distance(a), w.distance(b));
            if da > 0.0 && da < r {
                db > da && db >= r && !capsule_hits(a, b, da - 1e-3, w)
            } else {
                !capsule_hits(a, b, r, w)
            }
        })
    }

    /// The nearest free node that `p` reaches in a straight line.
    fn attach(&self, free: &Free, p: (f64, f64)) -> Option<usize> {
        let mut near: Vec<(usize, f64)> = (0..self.nodes.len())
            .filter(|i| free.nodes[*i])
            .map(|i| (i, dist(self.nodes[i], p)))
            .filter(|(_, d)| *d < 1.0)
            .collect();
        near.sort_by(|a, b| a.1.total_cmp(&b.1));
        near.into_iter()
            .take(12)
            .find(|(i, _)| self.leaves(free, p, self.nodes[*i]))
            .map(|(i, _)| i)
    }

    fn components(&self, free: &Free) -> UnionFind<usize> {
        let mut uf = UnionFind::new(self.nodes.len());
        for e in self.graph.edge_references() {
            if free.edges[e.id().index()] {
                uf.union(e.source().index(), e.target().index());
            }
        }
        uf
    }

    /// Whether the footprint can go from `a` to `b` with `free`'s
    /// obstacles in place (the opening test of `Clear`).
    pub fn connected(&self, free: &Free, a: (f64, f64), b: (f64, f64)) -> bool {
        match (self.attach(free, a), self.attach(free, b)) {
            (Some(x), Some(y)) => self.components(free).equiv(x, y),
            _ => false,
        }
    }

    /// A collision-free path from `a` to `b` (A*), its ends included.
    pub fn route(&self, free: &Free, a: (f64, f64), b: (f64, f64)) -> Option<Vec<(f64, f64)>> {
        if self.clear(free, a, b) {
            return Some(vec![a, b]);
        }
        let (s0, g0) = (self.attach(free, a)?, self.attach(free, b)?);
        let goal = self.nodes[g0];
        let g = EdgeFiltered::from_fn(&self.graph, |e| free.edges[e.id().index()]);
        let (_, nodes) = petgraph::algo::astar(
            &g,
            NodeIndex::new(s0),
            |n| n.index() == g0,
            |e| *e.weight(),
            |n| dist(self.nodes[n.index()], goal),
        )?;
        let mut out = vec![a];
        out.extend(nodes.into_iter().map(|n| self.nodes[n.index()]));
        out.push(b);
        Some(shortcut(&out, |p, q| self.clear(free, p, q)))
    }
}

/// Drops the waypoints a straight line can skip.
fn shortcut(path: &[(f64, f64)], clear: impl Fn((f64, f64), (f64, f64)) -> bool) -> Vec<(f64, f64)> {
    let mut out = vec![path[0]];
    let mut i = 0;
    while i + 1 < path.len() {
        let mut j = path.len() - 1;
        while j > i + 1 && !clear(path[i], path[j]) {
            j -= 1;
        }
        out.push(path[j]);
        i = j;
    }
    out
}

impl Blockers {
    /// The free roadmap when the obstacles in `absent` are taken away.
    pub fn without(&self, absent: &[usize]) -> Free {
        let ok = |bl: &Vec<usize>| bl.iter().all(|o| absent.contains(o));
        Free {
            nodes: self.nodes.iter().map(ok).collect(),
            edges: self.edges.iter().map(ok).collect(),
            rects: self
                .rects
                .iter()
                .enumerate()
                .filter(|(k, _)| !absent.contains(k))
                .map(|(_, r)| *r)
                .collect(),
        }
    }
}

/// A free-space region.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Region {
    /// Roadmap nodes in it.
    pub nodes: Vec<usize>,
    /// Mean position of its nodes.
    pub centroid: (f64, f64),
}

/// Movable obstacle `obstacle` separates regions `a` and `b`: removing it
/// alone would join them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Separator {
    /// Index into [`Map::obstacles`].
    pub obstacle: usize,
    /// A region.
    pub a: usize,
    /// The other region.
    pub b: usize,
}

/// The regions of a map and what separates them.
#[derive(Debug, Clone)]
pub struct Regions {
    /// The roadmap (walls only).
    pub roadmap: Roadmap,
    /// What the map's movable obstacles block.
    pub blockers: Blockers,
    /// Region of each node (free nodes only).
    pub region_of: Vec<Option<usize>>,
    /// The regions.
    pub regions: Vec<Region>,
    /// Which obstacle separates which regions.
    pub separators: Vec<Separator>,
}

impl Regions {
    /// Samples the roadmap of `map` and finds its regions and separators.
    pub fn build(map: &Map, s: &Settings) -> Self {
        Self::on(Roadmap::build(map, s), &map.rects())
    }

    /// The regions of `roadmap` with the obstacles `rects` in place.
    pub fn on(roadmap: Roadmap, rects: &[Rect]) -> Self {
        let blockers = roadmap.blockers(rects);
        let free = blockers.without(&[]);
        let uf = roadmap.components(&free);
        let mut index = std::collections::HashMap::new();
        let mut regions: Vec<Region> = Vec::new();
        let mut region_of = vec![None; roadmap.nodes.len()];
        for (n, slot) in region_of.iter_mut().enumerate() {
            if !free.nodes[n] {
                continue;
            }
            let k = *index.entry(uf.find(n)).or_insert_with(|| {
                regions.push(Region {
                    nodes: Vec::new(),
                    centroid: (0.0, 0.0),
                });
                regions.len() - 1
            });
            regions[k].nodes.push(n);
            *slot = Some(k);
        }
        for reg in &mut regions {
            let n = reg.nodes.len() as f64;
            let (sx, sy) = reg
                .nodes
                .iter()
                .fold((0.0, 0.0), |a, &i| (a.0 + roadmap.nodes[i].0, a.1 + roadmap.nodes[i].1));
            reg.centroid = (sx / n, sy / n);
        }
        let mut separators = Vec::new();
        for o in 0..rects.len() {
            let with = roadmap.components(&blockers.without(&[o]));
            for a in 0..regions.len() {
                for b in a + 1..regions.len() {
                    if with.equiv(regions[a].nodes[0], regions[b].nodes[0]) {
                        separators.push(Separator { obstacle: o, a, b });
                    }
                }
            }
        }
        Self {
            roadmap,
            blockers,
            region_of,
            regions,
            separators,
        }
    }

    /// The region of `p`: that of the nearest free node it reaches in a
    /// straight line.
    pub fn region_at(&self, p: (f64, f64)) -> Option<usize> {
        let free = self.blockers.without(&[]);
        // A robot wedged closer to a wall and a table than its clearance
        // (a manipulation that ran off its plan) reaches no node in a
        // straight line: the region of the nearest free node within a
        // metre is where it stands (a point inside a wall or table stays
        // in none).
        let outside = self
            .roadmap
            .walls
            .iter()
            .chain(&self.blockers.rects)
            .all(|w| w.distance(p) > 0.0);
        let near = || {
            (0..self.roadmap.nodes.len())
                .filter(|&i| free.nodes[i])
                .map(|i| (i, dist(self.roadmap.nodes[i], p)))
                .filter(|(_, d)| *d < 1.0)
                .min_by(|a, b| a.1.total_cmp(&b.1))
                .map(|(i, _)| i)
        };
        self.roadmap
            .attach(&free, p)
            .or_else(|| outside.then(near).flatten())
            .and_then(|i| self.region_of[i])
    }

    /// The obstacles that separate regions `a` and `b`.
    pub fn separating(&self, a: usize, b: usize) -> Vec<usize> {
        self.separators
            .iter()
            .filter(|s| (s.a == a && s.b == b) || (s.a == b && s.b == a))
            .map(|s| s.obstacle)
            .collect()
    }
}

/// Opening detection on a fresh roadmap: a collision-free path for the
/// circular footprint from `from` to `to` in `map` as it is now (A*).
pub fn path(map: &Map, from: (f64, f64), to: (f64, f64), s: &Settings) -> Option<Vec<(f64, f64)>> {
    let rm = Roadmap::build(map, s);
    let free = rm.free(&map.rects());
    rm.route(&free, from, to)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::office;

    #[test]
    fn the_office_has_two_regions_separated_by_each_table() {
        let map = office();
        let r = Regions::build(&map, &Settings::default());
        let (west, east) = (r.region_at((-3.0, 0.0)).unwrap(), r.region_at((3.0, 0.0)).unwrap());
        assert_ne!(west, east, "the tables block the doorway");
        let mut sep = r.separating(west, east);
        sep.sort();
        assert_eq!(sep, [0, 1], "either table, moved alone, opens the way");
        assert!(path(&map, (-3.0, 0.0), (3.0, 0.0), &Settings::default()).is_none());
    }

    #[test]
    fn moving_a_table_out_of_the_way_opens_a_path_around_it() {
        let mut map = office();
        map.obstacles[0].1.x = -2.0;
        map.obstacles[0].1.y = 1.5;
        let p =
            path(&map, (-3.0, 0.0), (3.0, 0.0), &Settings::default()).expect("a path once the square table is moved");
        assert!(p.len() > 2);
        let rm = Roadmap::build(&map, &Settings::default());
        let free = rm.free(&map.rects());
        // Every leg of the path keeps the footprint clear.
        assert!(p.windows(2).all(|w| rm.clear(&free, w[0], w[1])));
        assert!(rm.connected(&free, (-3.0, 0.0), (3.0, 0.0)));
        let r = Regions::build(&map, &Settings::default());
        assert_eq!(r.region_at((-3.0, 0.0)), r.region_at((3.0, 0.0)));
    }

    #[test]
    fn a_robot_inside_the_clearance_margin_may_still_leave() {
        let map = office();
        let rm = Roadmap::build(&map, &Settings::default());
        let free = rm.free(&map.rects());
        // 0.2 m from the square table's west face: within the footprint.
        let at = (-1.2, 0.57);
        assert!(!rm.clear(&free, at, (-2.0, 0.57)));
        assert!(rm.leaves(&free, at, (-2.0, 0.57)), "moving away is allowed");
        assert!(!rm.leaves(&free, at, (-1.1, 0.57)), "moving closer is not");
        assert!(rm.route(&free, at, (-3.0, -1.5)).is_some());
    }

    /// Office 181 of the sweep: a stroke left the base 0.25 m from a
    /// table's face, near its corner, and the path out rounded the corner:
    /// the leg ends farther from the table but passes 15 cm from its
    /// corner, so the base rubbed along it and `NavToPt` gave up.
    #[test]
    fn a_robot_inside_the_clearance_margin_leaves_without_rounding_the_corner() {
        let map = office();
        let rm = Roadmap::build(&map, &Settings::default());
        let free = rm.free(&map.rects());
        // 0.25 m north of the square table, 0.2 m in from its north-west
        // corner (-1.0, 1.02).
        let (corner, at) = ((-1.0, 1.02), (-0.8, 1.27));
        let t = free
            .rects
            .iter()
            .find(|r| r.distance(corner) < 1e-6)
            .expect("the square table");
        let da = t.distance(at);
        assert!(da > 0.0 && da < rm.radius, "the start is within the clearance ({da})");
        let round = (-1.6, 0.9);
        assert!(t.distance(round) > rm.radius, "that point is clear of the table");
        assert!(!rm.leaves(&free, at, round), "a leg round the corner scrapes it");
        let route = rm.route(&free, at, (-3.0, -1.5)).expect("a way out");
        let (a, b) = (route[0], route[1]);
        let closest = (0..=100)
            .map(|i| f64::from(i) / 100.0)
            .map(|s| t.distance((a.0 + s * (b.0 - a.0), a.1 + s * (b.1 - a.1))))
            .fold(f64::INFINITY, f64::min);
        assert!(
            closest >= da - 2e-3,
            "the first leg comes to {closest} m of the table (start {da})"
        );
    }
}
