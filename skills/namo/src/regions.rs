//! Free-space regions (Fig. 1): a probabilistic roadmap in the robot's
//! configuration space (a circular footprint, so positions suffice), its
//! connected components as regions, and which movable obstacle separates
//! which regions. Collision is parry2d's; graphs are petgraph's.

use parry2d::math::{Pose as PPose, Vector};
use parry2d::query::intersection_test;
use parry2d::shape::{Ball, Cuboid};
use petgraph::graph::{NodeIndex, UnGraph};
use petgraph::unionfind::UnionFind;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use serde::{Deserialize, Serialize};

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
            connect: 0.6,
            seed: 1,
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

/// The roadmap with what blocks each node and edge.
#[derive(Debug, Clone)]
pub struct Regions {
    /// Node positions.
    pub nodes: Vec<(f64, f64)>,
    /// Movable obstacles each node collides with.
    node_blockers: Vec<Vec<usize>>,
    /// Edges and the movable obstacles each collides with.
    edges: Vec<(usize, usize, Vec<usize>)>,
    /// Region of each node (free nodes only).
    pub region_of: Vec<Option<usize>>,
    /// The regions.
    pub regions: Vec<Region>,
    /// Which obstacle separates which regions.
    pub separators: Vec<Separator>,
}

struct Collider {
    ball: Ball,
    walls: Vec<(PPose, Cuboid)>,
    obstacles: Vec<(PPose, Cuboid)>,
}

fn shape(r: &Rect) -> (PPose, Cuboid) {
    (
        PPose::new(Vector::new(r.x as f32, r.y as f32), r.theta as f32),
        Cuboid::new(Vector::new(r.hx as f32, r.hy as f32)),
    )
}

impl Collider {
    fn new(map: &Map) -> Self {
        Self {
            ball: Ball::new(map.radius as f32),
            walls: map.walls.iter().map(shape).collect(),
            obstacles: map.obstacles.iter().map(|(_, r)| shape(r)).collect(),
        }
    }

    fn hits(&self, p: (f64, f64), what: &(PPose, Cuboid)) -> bool {
        let at = PPose::translation(p.0 as f32, p.1 as f32);
        intersection_test(&at, &self.ball, &what.0, &what.1).is_ok_and(|i| i.intersecting)
    }

    fn wall_free(&self, p: (f64, f64)) -> bool {
        !self.walls.iter().any(|w| self.hits(p, w))
    }

    fn blockers(&self, p: (f64, f64)) -> Vec<usize> {
        (0..self.obstacles.len())
            .filter(|&k| self.hits(p, &self.obstacles[k]))
            .collect()
    }

    /// Points along a segment, a quarter radius apart.
    fn along(&self, a: (f64, f64), b: (f64, f64)) -> impl Iterator<Item = (f64, f64)> {
        let d = (b.0 - a.0).hypot(b.1 - a.1);
        let n = (d / (0.25 * f64::from(self.ball.radius))).ceil().max(1.0) as usize;
        (0..=n).map(move |i| {
            let t = i as f64 / n as f64;
            (a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1))
        })
    }
}

fn merge(a: &mut Vec<usize>, b: &[usize]) {
    for x in b {
        if !a.contains(x) {
            a.push(*x);
        }
    }
}

impl Regions {
    /// Samples the roadmap of `map` and finds its regions and separators.
    pub fn build(map: &Map, s: &Settings) -> Self {
        let col = Collider::new(map);
        let mut rng = ChaCha8Rng::seed_from_u64(s.seed);
        let (x0, x1, y0, y1) = map.bounds;
        let mut nodes = Vec::new();
        let mut node_blockers = Vec::new();
        // A jittered grid of the sample count spreads nodes evenly, so
        // narrow passages are not missed by chance.
        let cell = ((x1 - x0) * (y1 - y0) / s.samples.max(1) as f64).sqrt();
        let (nx, ny) = (((x1 - x0) / cell).ceil() as usize, ((y1 - y0) / cell).ceil() as usize);
        for i in 0..nx {
            for j in 0..ny {
                let p = (
                    x0 + (i as f64 + rng.random_range(0.0..1.0)) * cell,
                    y0 + (j as f64 + rng.random_range(0.0..1.0)) * cell,
                );
                if p.0 < x1 && p.1 < y1 && col.wall_free(p) {
                    node_blockers.push(col.blockers(p));
                    nodes.push(p);
                }
            }
        }
        let mut edges = Vec::new();
        for a in 0..nodes.len() {
            for b in a + 1..nodes.len() {
                let (pa, pb) = (nodes[a], nodes[b]);
                if (pa.0 - pb.0).hypot(pa.1 - pb.1) > s.connect {
                    continue;
                }
                let mut blocked = Vec::new();
                let mut wall = false;
                for p in col.along(pa, pb) {
                    if !col.wall_free(p) {
                        wall = true;
                        break;
                    }
                    merge(&mut blocked, &col.blockers(p));
                }
                if !wall {
                    edges.push((a, b, blocked));
                }
            }
        }
        let mut r = Self {
            nodes,
            node_blockers,
            edges,
            region_of: Vec::new(),
            regions: Vec::new(),
            separators: Vec::new(),
        };
        r.label(map.obstacles.len());
        r
    }

    /// Components of the roadmap where the obstacles in `allowed` are
    /// treated as absent.
    fn components(&self, allowed: &[usize]) -> UnionFind<usize> {
        let ok = |bl: &[usize]| bl.iter().all(|o| allowed.contains(o));
        let mut uf = UnionFind::new(self.nodes.len());
        for (a, b, bl) in &self.edges {
            if ok(bl) && ok(&self.node_blockers[*a]) && ok(&self.node_blockers[*b]) {
                uf.union(*a, *b);
            }
        }
        uf
    }

    fn label(&mut self, obstacles: usize) {
        let free = self.components(&[]);
        let mut index = std::collections::HashMap::new();
        self.region_of = vec![None; self.nodes.len()];
        for n in 0..self.nodes.len() {
            if !self.node_blockers[n].is_empty() {
                continue;
            }
            let root = free.find(n);
            let k = *index.entry(root).or_insert_with(|| {
                self.regions.push(Region {
                    nodes: Vec::new(),
                    centroid: (0.0, 0.0),
                });
                self.regions.len() - 1
            });
            self.regions[k].nodes.push(n);
            self.region_of[n] = Some(k);
        }
        for reg in &mut self.regions {
            let n = reg.nodes.len() as f64;
            let (sx, sy) = reg
                .nodes
                .iter()
                .fold((0.0, 0.0), |a, &i| (a.0 + self.nodes[i].0, a.1 + self.nodes[i].1));
            reg.centroid = (sx / n, sy / n);
        }
        for o in 0..obstacles {
            let with = self.components(&[o]);
            for a in 0..self.regions.len() {
                for b in a + 1..self.regions.len() {
                    if with.equiv(self.regions[a].nodes[0], self.regions[b].nodes[0]) {
                        self.separators.push(Separator { obstacle: o, a, b });
                    }
                }
            }
        }
    }

    /// The region of the free node nearest to `p` (within the connection
    /// radius of twice the footprint), if any.
    pub fn region_at(&self, p: (f64, f64)) -> Option<usize> {
        self.nodes
            .iter()
            .enumerate()
            .filter(|(i, _)| self.region_of[*i].is_some())
            .map(|(i, q)| (i, (q.0 - p.0).hypot(q.1 - p.1)))
            .filter(|(_, d)| *d < 0.8)
            .min_by(|a, b| a.1.total_cmp(&b.1))
            .and_then(|(i, _)| self.region_of[i])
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

/// Opening detection: is there a collision-free path for the circular
/// footprint from `from` to `to` in `map` as it is now? A* over a roadmap
/// of the current map.
pub fn path(map: &Map, from: (f64, f64), to: (f64, f64), s: &Settings) -> Option<Vec<(f64, f64)>> {
    let r = Regions::build(map, s);
    let col = Collider::new(map);
    let mut g: UnGraph<(f64, f64), f64> = UnGraph::new_undirected();
    let free: Vec<Option<NodeIndex>> = (0..r.nodes.len())
        .map(|i| r.region_of[i].map(|_| g.add_node(r.nodes[i])))
        .collect();
    for (a, b, bl) in &r.edges {
        if let (Some(na), Some(nb), true) = (free[*a], free[*b], bl.is_empty()) {
            let (pa, pb) = (r.nodes[*a], r.nodes[*b]);
            g.add_edge(na, nb, (pa.0 - pb.0).hypot(pa.1 - pb.1));
        }
    }
    let clear = |p: (f64, f64), q: (f64, f64)| col.along(p, q).all(|x| col.wall_free(x) && col.blockers(x).is_empty());
    let attach = |p: (f64, f64)| {
        let mut near: Vec<(usize, f64)> = (0..r.nodes.len())
            .filter(|i| free[*i].is_some())
            .map(|i| (i, (r.nodes[i].0 - p.0).hypot(r.nodes[i].1 - p.1)))
            .collect();
        near.sort_by(|a, b| a.1.total_cmp(&b.1));
        near.into_iter()
            .take(8)
            .find(|(i, _)| clear(p, r.nodes[*i]))
            .and_then(|(i, _)| free[i])
    };
    let (s0, g0) = (attach(from)?, attach(to)?);
    let goal = g[g0];
    let (_, route) = petgraph::algo::astar(
        &g,
        s0,
        |n| n == g0,
        |e| *e.weight(),
        |n| {
            let p = g[n];
            (p.0 - goal.0).hypot(p.1 - goal.1)
        },
    )?;
    let mut out = vec![from];
    out.extend(route.into_iter().map(|n| g[n]));
    out.push(to);
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The office of the NAMO experiments: a wall at x = 0 with a 2 m
    /// passage, blocked by two tables.
    fn office() -> Map {
        let wall = |x: f64, y: f64, hx: f64, hy: f64| Rect {
            x,
            y,
            theta: 0.0,
            hx,
            hy,
        };
        Map {
            bounds: (-4.0, 4.0, -2.5, 2.5),
            walls: vec![
                wall(0.0, 2.55, 4.1, 0.05),
                wall(0.0, -2.55, 4.1, 0.05),
                wall(4.05, 0.0, 0.05, 2.5),
                wall(-4.05, 0.0, 0.05, 2.5),
                wall(0.0, 1.75, 0.05, 0.75),
                wall(0.0, -1.75, 0.05, 0.75),
            ],
            obstacles: vec![
                (
                    "square".into(),
                    Rect {
                        x: 0.0,
                        y: 0.5,
                        theta: 0.0,
                        hx: 0.45,
                        hy: 0.45,
                    },
                ),
                (
                    "rectangular".into(),
                    Rect {
                        x: 0.0,
                        y: -0.55,
                        theta: 0.0,
                        hx: 0.7,
                        hy: 0.35,
                    },
                ),
            ],
            radius: 0.3,
        }
    }

    #[test]
    fn the_office_has_two_regions_separated_by_each_table() {
        let map = office();
        let r = Regions::build(&map, &Settings::default());
        let (west, east) = (r.region_at((-3.0, 0.0)).unwrap(), r.region_at((3.0, 0.0)).unwrap());
        assert_ne!(west, east, "the tables block the passage");
        let mut sep = r.separating(west, east);
        sep.sort();
        assert_eq!(sep, [0, 1], "either table, moved alone, opens the way");
        assert!(path(&map, (-3.0, 0.0), (3.0, 0.0), &Settings::default()).is_none());
    }

    #[test]
    fn moving_a_table_out_of_the_way_opens_a_path() {
        let mut map = office();
        map.obstacles[0].1.x = -2.0;
        map.obstacles[0].1.y = 1.5;
        let p =
            path(&map, (-3.0, 0.0), (3.0, 0.0), &Settings::default()).expect("a path once the square table is moved");
        assert!(p.len() > 2);
        let r = Regions::build(&map, &Settings::default());
        assert_eq!(r.region_at((-3.0, 0.0)), r.region_at((3.0, 0.0)));
    }
}
