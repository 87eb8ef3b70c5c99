//! The NAMO planner: free-space regions of the current world
//! ([`crate::regions`]), one abstract action per (obstacle, neighbouring
//! region) pair whose reward comes from the manipulation planner
//! ([`crate::manip`]), and value iteration backwards from the goal region
//! ([`crate::mdp`]). The decision is the best action out of the robot's
//! region.
//!
//! Manipulation searches are the expensive part, so a decision carries them
//! as a cache: an action whose object has neither moved nor been re-learned
//! since it was searched keeps its plan. After a model update that renders
//! an object static only the MDP is solved again (the other objects' plans
//! stand), which is how one planner call serves Exp. 3 of Fig. 7.
//!
//! When the MDP has no plan, [`decide`] runs the fallbacks of `fallback`
//! (beyond the paper): probes, making room, strokes, and the proof that a
//! blocker is boxed in.

use serde::{Deserialize, Serialize};

use crate::control::Pose;
use crate::manip::{Belief, Plan, Robot, Scene, Search, search};
use crate::mdp::{Action, RewardParams, solve};
use crate::regions::{Map, Regions, Roadmap, Settings};

mod fallback;

pub use fallback::{Choice, decide};

/// A searched action kept for reuse.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Cached {
    /// The object.
    pub object: String,
    /// Its belief's update count when searched.
    pub updates: u32,
    /// Its pose when searched.
    pub pose: Pose,
    /// The point of the region the action opens.
    pub target: (f64, f64),
    /// The plan found, or `None` when nothing opened the way.
    pub plan: Option<Plan>,
}

/// One abstract action as evaluated.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Evaluated {
    /// The object to clear.
    pub object: String,
    /// Region the robot is in.
    pub from: usize,
    /// Region it opens.
    pub to: usize,
    /// Its Q-value, `None` when the policy found no manipulation.
    pub q: Option<f64>,
    /// The manipulation's kind, when there is one.
    pub kind: Option<String>,
    /// True when it was searched in this call (false: from the cache, or
    /// a static object).
    pub searched: bool,
}

/// A region, for display.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct RegionInfo {
    /// Mean position of its roadmap nodes.
    pub centroid: (f64, f64),
    /// A free point in it.
    pub point: (f64, f64),
    /// Its value (NaN-free: `None` when the goal cannot be reached from it).
    pub value: Option<f64>,
    /// Roadmap nodes.
    pub nodes: usize,
}

/// What the planner decided.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Decision {
    /// The regions.
    pub regions: Vec<RegionInfo>,
    /// The robot's region and the goal's.
    pub robot_region: Option<usize>,
    /// See `robot_region`.
    pub goal_region: Option<usize>,
    /// True when the goal is reachable already.
    pub open: bool,
    /// Every abstract action considered.
    pub actions: Vec<Evaluated>,
    /// The chosen manipulation.
    pub chosen: Option<Plan>,
    /// Manipulation searches run in this call.
    pub searched: usize,
    /// Rollouts those searches cost.
    pub rollouts: usize,
    /// The cache to pass to the next call.
    pub cache: Vec<Cached>,
}

/// Planner settings.
#[derive(Debug, Clone, Copy, Default)]
pub struct Config {
    /// Roadmap.
    pub roadmap: Settings,
    /// Manipulation search.
    pub search: Search,
    /// Reward constants.
    pub reward: RewardParams,
    /// The robot.
    pub robot: Robot,
}

fn same_pose(a: &Pose, b: &Pose) -> bool {
    (a.x - b.x).hypot(a.y - b.y) < 0.02 && (a.theta - b.theta).abs() < 0.02
}

/// Plans from the robot at `robot` in `map` (the obstacles at their current
/// poses, in the order of `beliefs`) to `goal`. With `only`, searches
/// only that object's actions (a model update on the object being
/// manipulated replans its manipulation alone).
pub fn plan(
    map: &Map,
    beliefs: &[Belief],
    robot: (f64, f64),
    goal: (f64, f64),
    cfg: &Config,
    only: Option<&str>,
    cache: &[Cached],
) -> Result<Decision, String> {
    if beliefs.len() != map.obstacles.len() {
        return Err(format!(
            "{} beliefs for {} obstacles",
            beliefs.len(),
            map.obstacles.len()
        ));
    }
    if let Some(o) = only
        && !beliefs.iter().any(|b| b.name == o)
    {
        return Err(format!("no belief about `{o}`"));
    }
    let rects = map.rects();
    let regions = Regions::on(Roadmap::build(map, &cfg.roadmap), &rects);
    let point_of = |k: usize| {
        let c = regions.regions[k].centroid;
        regions.regions[k]
            .nodes
            .iter()
            .map(|&i| regions.roadmap.nodes[i])
            .min_by(|a, b| ((a.0 - c.0).hypot(a.1 - c.1)).total_cmp(&(b.0 - c.0).hypot(b.1 - c.1)))
            .unwrap_or(c)
    };
    let robot_region = regions.region_at(robot);
    let goal_region = regions.region_at(goal);
    let mut d = Decision {
        regions: Vec::new(),
        robot_region,
        goal_region,
        open: false,
        actions: Vec::new(),
        chosen: None,
        searched: 0,
        rollouts: 0,
        cache: Vec::new(),
    };
    let info = |values: &[f64]| -> Vec<RegionInfo> {
        (0..regions.regions.len())
            .map(|k| RegionInfo {
                centroid: regions.regions[k].centroid,
                point: point_of(k),
                value: values.get(k).copied().filter(|v| v.is_finite()),
                nodes: regions.regions[k].nodes.len(),
            })
            .collect()
    };
    let (Some(r0), Some(g)) = (robot_region, goal_region) else {
        return Err(if robot_region.is_none() {
            format!("the robot at ({:.2}, {:.2}) is in no free region", robot.0, robot.1)
        } else {
            format!("the goal ({:.2}, {:.2}) is in no free region", goal.0, goal.1)
        });
    };
    if r0 == g {
        d.open = true;
        let mut values = vec![f64::NEG_INFINITY; regions.regions.len()];
        values[g] = cfg.reward.terminal;
        d.regions = info(&values);
        return Ok(d);
    }
    // Every (obstacle, from, to) pair, both ways.
    let mut pairs: Vec<(usize, usize, usize)> = Vec::new();
    for s in &regions.separators {
        if only.is_some_and(|o| o != beliefs[s.obstacle].name) {
            continue;
        }
        pairs.push((s.obstacle, s.a, s.b));
        pairs.push((s.obstacle, s.b, s.a));
    }
    let target_of = |k: usize| if k == g { goal } else { point_of(k) };
    let mut values = vec![f64::NEG_INFINITY; regions.regions.len()];
    values[g] = cfg.reward.terminal;
    let mut plans: Vec<Option<Option<Plan>>> = vec![None; pairs.len()];
    // Backwards from the goal: search the actions into regions whose value
    // is known, until no value improves.
    for _ in 0..regions.regions.len() {
        let mut changed = false;
        for (k, &(o, from, to)) in pairs.iter().enumerate() {
            if plans[k].is_some() || from == g || !values[to].is_finite() {
                continue;
            }
            let b = &beliefs[o];
            let pose = Pose::new(rects[o].x, rects[o].y, rects[o].theta);
            let target = target_of(to);
            let hit = cache.iter().find(|c| {
                c.object == b.name
                    && c.updates == b.updates
                    && same_pose(&c.pose, &pose)
                    && (c.target.0 - target.0).hypot(c.target.1 - target.1) < 1e-6
            });
            let (found, searched): (Option<Plan>, bool) = match hit {
                Some(c) => (c.plan.clone(), false),
                None if b.class() == crate::model::Class::Static => (None, false),
                None => {
                    let scene = Scene {
                        roadmap: &regions.roadmap,
                        rects: &rects,
                        walls: &map.walls,
                        robot_at: if from == r0 { robot } else { point_of(from) },
                        target,
                        value: values[to],
                        make_room: None,
                    };
                    let (found, rollouts) = search(&scene, o, b, &pose, &cfg.robot, &cfg.reward, &cfg.search);
                    d.searched += 1;
                    d.rollouts += rollouts;
                    (found, true)
                }
            };
            // Region ids are this call's; a cached plan gets today's.
            let found = found.map(|mut p| {
                p.region = to;
                p
            });
            d.cache.push(Cached {
                object: b.name.clone(),
                updates: b.updates,
                pose,
                target,
                plan: found.clone(),
            });
            d.actions.push(Evaluated {
                object: b.name.clone(),
                from,
                to,
                q: found.as_ref().map(|p| p.q),
                kind: found.as_ref().map(|p| p.kind.name().to_string()),
                searched,
            });
            if let Some(p) = &found
                && p.q > values[from]
            {
                values[from] = p.q;
                changed = true;
            }
            plans[k] = Some(found);
        }
        if !changed {
            break;
        }
    }
    // The MDP over the evaluated actions. A plan's Q already weighs the
    // reached region's value by its Monte Carlo success rate; `solve` adds
    // `gamma V(to)` itself, so it gets the rest as the action's reward.
    let actions: Vec<Action> = pairs
        .iter()
        .zip(&plans)
        .map(|(&(o, from, to), p)| Action {
            from,
            to,
            obstacle: o,
            reward: p
                .as_ref()
                .and_then(|p| p.as_ref())
                .map(|p| p.q - cfg.reward.gamma * p.value),
        })
        .collect();
    let sol = solve(&cfg.reward, regions.regions.len(), g, &actions);
    d.chosen = sol.policy[r0].and_then(|k| plans[k].clone().flatten());
    d.regions = info(&sol.values);
    Ok(d)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::office;
    use crate::manip::Kind;
    use crate::model::Joint;

    /// The prior of every obstacle of `map`.
    pub(super) fn priors(map: &Map) -> Vec<Belief> {
        map.obstacles
            .iter()
            .map(|(n, r)| Belief::prior(n, (r.hx, r.hy)))
            .collect()
    }

    /// The default settings for the office's footprint.
    pub(super) fn cfg() -> Config {
        let mut c = Config::default();
        c.robot.radius = office().radius;
        c
    }

    #[test]
    fn with_priors_the_lighter_table_is_cleared_and_the_searches_are_cached() {
        let map = office();
        let beliefs = priors(&map);
        let d = plan(&map, &beliefs, (-3.0, 0.0), (3.0, 0.0), &cfg(), None, &[]).unwrap();
        assert!(!d.open);
        assert_eq!(d.regions.len(), 2);
        assert_eq!(d.searched, 2, "one search per separating table");
        assert!(d.actions.iter().all(|a| a.q.is_some()), "{:?}", d.actions);
        let c = d.chosen.clone().expect("a plan");
        assert_eq!(c.object, "square", "33 vs 38 kg: the square table is cheaper");
        assert!(c.q > 150.0 && c.q <= 200.0, "{}", c.q);
        assert_eq!(c.target, (3.0, 0.0));
        assert!(c.max_force > 0.0 && c.max_force < 150.0 && !c.wrist.is_empty());
        // The same world again: all from the cache.
        let again = plan(&map, &beliefs, (-3.0, 0.0), (3.0, 0.0), &cfg(), None, &d.cache).unwrap();
        assert_eq!(again.searched, 0);
        assert_eq!(again.chosen.map(|p| (p.object, p.q)), Some((c.object, c.q)));
    }

    #[test]
    fn a_static_table_drops_out_and_the_other_tables_cached_plan_is_next() {
        let map = office();
        let mut beliefs = priors(&map);
        let d = plan(&map, &beliefs, (-3.0, 0.0), (3.0, 0.0), &cfg(), None, &[]).unwrap();
        beliefs[0].joint = Joint {
            wx: 0.0,
            wy: 0.0,
            mu_x: 0.9,
            mu_y: 0.9,
            mu_theta: 0.45,
        };
        beliefs[0].updates = 1;
        let d2 = plan(&map, &beliefs, (-1.7, 0.57), (3.0, 0.0), &cfg(), None, &d.cache).unwrap();
        assert_eq!(d2.searched, 0, "a static object needs no search, the other is cached");
        assert_eq!(d2.chosen.map(|p| p.object).as_deref(), Some("rectangular"));
        // Both static: no plan.
        beliefs[1].joint = beliefs[0].joint;
        beliefs[1].updates = 1;
        let d3 = plan(&map, &beliefs, (-1.7, 0.57), (3.0, 0.0), &cfg(), None, &d2.cache).unwrap();
        assert!(d3.chosen.is_none() && d3.actions.iter().all(|a| a.q.is_none()));
    }

    #[test]
    fn a_table_on_a_locked_wheel_is_turned_about_it_from_a_door_opening_stance() {
        let map = office();
        let mut beliefs = priors(&map);
        beliefs[1].joint = Joint {
            wx: -0.315,
            wy: 0.63,
            mu_x: 0.5,
            mu_y: 2.8,
            mu_theta: 0.27,
        };
        beliefs[1].updates = 1;
        let d = plan(
            &map,
            &beliefs,
            (-1.5, -0.6),
            (3.0, 0.0),
            &cfg(),
            Some("rectangular"),
            &[],
        )
        .unwrap();
        assert_eq!(d.searched, 1);
        assert!(d.actions.iter().all(|a| a.object == "rectangular"));
        let p = d.chosen.expect("a rotation opens the doorway");
        assert_eq!(p.kind, Kind::Rotate);
        // About the anchor: its velocity is zero.
        let (vx, vy) = (p.twist[0] - p.twist[2] * 0.63, p.twist[1] + p.twist[2] * -0.315);
        assert!(vx.abs() < 1e-9 && vy.abs() < 1e-9, "{:?}", p.twist);
        // Clockwise: the south end swings west, out of the doorway.
        assert!(p.twist[2] < 0.0);
        assert!(p.grasp.yaw.abs() > 0.2, "the base stands at an angle to the face");
        assert!(p.success > 0.0);
    }

    #[test]
    fn an_open_way_needs_no_action_and_bad_positions_are_errors() {
        let mut map = office();
        map.obstacles[0].1.x = -2.0;
        map.obstacles[0].1.y = 1.6;
        let d = plan(&map, &priors(&map), (-3.0, 0.0), (3.0, 0.0), &cfg(), None, &[]).unwrap();
        assert!(d.open && d.chosen.is_none() && d.searched == 0);
        let e = plan(&map, &priors(&map), (0.0, 2.0), (3.0, 0.0), &cfg(), None, &[]).unwrap_err();
        assert!(e.contains("no free region"), "{e}");
        let e = plan(&map, &priors(&map)[..1], (-3.0, 0.0), (3.0, 0.0), &cfg(), None, &[]).unwrap_err();
        assert!(e.contains("beliefs"), "{e}");
        let e = plan(&map, &priors(&map), (-3.0, 0.0), (3.0, 0.0), &cfg(), Some("sofa"), &[]).unwrap_err();
        assert!(e.contains("sofa"), "{e}");
    }
}
