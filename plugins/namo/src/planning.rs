//! `NamoPlan` (the NAMO-MDP on the current beliefs) and `GetGraspPoint`.

use std::time::Instant;

use mission_sdk::robot::link_outcome;
use mission_sdk::{Context, Outcome, Skill, SkillError};
use namo::manip::{Belief, Plan, Robot, Scene, grasp_placed};
use namo::planner::{Config, Decision, plan};
use namo::regions::{Map, Rect, Roadmap, Settings};
use rand::RngExt;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{Store, base_pose, connect_with_map, current_map, default_robot, object_pose, parse_param, r3};

/// A table this close (m) to a blocker with no manipulation hems it in.
const MAKE_ROOM_NEAR: f64 = 0.3;
/// How far (m) making room moves it from the blocker.
const MAKE_ROOM: f64 = 0.8;
/// How far (m) making room moves it from the poses a blocker sweeps
/// through on its own way out.
const SWEEP_CLEARANCE: f64 = 0.1;
/// The same for a blocker moved out of another blocker's way (the last
/// fallback before `no_solution`): both are usually pivots side by side in
/// one doorway, and one turned about its wheel cannot get 10 cm clear of
/// the other's sweep (office 022: it can by 2 cm). A contact the belief
/// world did not predict stops the next turn as an unexpected force, and
/// the replan goes on from there.
const BLOCKER_CLEARANCE: f64 = 0.02;
/// A blocker moved clear of another's footprint goes this much (m) farther
/// with each such move in a row (bounded by `namo::manip::MAX_STAGES`).
const CLEAR_STEP: f64 = 0.05;
/// Making room for a stance: the table ends this far (m) beyond the
/// footprint (its clearance included) from where the base would stand.
const STANCE_ROOM: f64 = 0.1;

/// Runs the NAMO planner.
#[derive(Debug)]
pub struct NamoPlan;

fn default_samples() -> usize {
    4
}

/// Parameters of [`NamoPlan`].
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NamoPlanParams {
    /// The robot's name.
    #[serde(default = "default_robot")]
    pub robot: String,
    /// The belief store (`{}` at the start of a run: priors for every
    /// object on the map).
    #[serde(default)]
    pub store: serde_json::Value,
    /// Replan only this object's manipulation (after a model update on the
    /// object being manipulated); empty: every object.
    #[serde(default)]
    pub only: String,
    /// Model samples per candidate manipulation (Monte Carlo).
    #[serde(default = "default_samples")]
    pub samples: usize,
}

/// A point (m).
#[derive(Debug, Clone, Copy, Default, Serialize, JsonSchema)]
pub struct Point {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
}

/// What [`NamoPlan`] returns.
#[derive(Debug, Serialize, JsonSchema)]
pub struct NamoPlanResults {
    /// The chosen manipulation (`null` when there is none).
    pub action: serde_json::Value,
    /// The store, with the search cache and counters updated.
    pub store: serde_json::Value,
    /// The task's goal.
    pub goal: Point,
    /// The chosen object ("" when none).
    pub object: String,
    /// Push, pull, slide or rotate.
    pub kind: String,
    /// The region the action opens.
    pub region: usize,
    /// Its expected Q-value.
    pub expected: f64,
    /// Every action considered, with its Q-value.
    pub actions: serde_json::Value,
    /// Number of free-space regions.
    pub regions: usize,
    /// Manipulation searches run (0: the decision came from the cache).
    pub searched: usize,
    /// Wall time of planning (s).
    pub planning_time: f64,
}

impl Skill for NamoPlan {
    const NAME: &'static str = "NamoPlan";
    const DESCRIPTION: &'static str = "Plans the next NAMO action: free-space regions, manipulation searches on the current beliefs, and the MDP's choice";
    const OUTCOMES: &'static [&'static str] = &["planned", "open", "no_plan", mission_sdk::robot::LINK_LOST];
    type Params = NamoPlanParams;
    type Results = NamoPlanResults;

    fn run(p: NamoPlanParams, ctx: &mut Context) -> Result<Outcome<NamoPlanResults>, SkillError> {
        let mut store = Store::from_value(&p.store)?;
        let seed: u64 = ctx.rng().random();
        let (link, wm) = match connect_with_map(ctx, &p.robot) {
            Ok(x) => x,
            Err(e) => return link_outcome(e, None),
        };
        let goal = wm
            .goal
            .ok_or_else(|| SkillError::msg("the robot's map has no goal: NamoPlan needs one"))?;
        store.complete(&wm);
        let map = current_map(&link, &wm);
        let beliefs = store.ordered(&map)?;
        let mut cfg = Config::default();
        cfg.search.samples = p.samples.max(1);
        cfg.search.seed = seed;
        cfg.robot = Robot {
            radius: map.radius,
            max_force: link.info().arms.as_ref().map_or(cfg.robot.max_force, |a| a.max_force),
            ..cfg.robot
        };
        let here = base_pose(&link);
        let only = (!p.only.is_empty()).then_some(p.only.as_str());
        let t0 = Instant::now();
        let mut d = plan(&map, &beliefs, (here.x, here.y), goal, &cfg, only, &store.cache).map_err(SkillError::msg)?;
        // Before the way is called blocked: tables believed static from
        // one try are tried again (`probe`).
        let mut probing = String::new();
        // Whether the choice makes room for another table (counted as a
        // stage: bounded in a row, as strokes are).
        let mut room_made = false;
        // An object probed as turning about its fitted joint, so it is
        // probed so once.
        let mut turned: Option<String> = None;
        let heavy = namo::learn::Options::default().mass.1;
        // The fallbacks below (making room, the proof) share one roadmap,
        // built only when one of them runs.
        let rects = map.rects();
        let roadmap = std::cell::OnceCell::new();
        let roadmap = || roadmap.get_or_init(|| Roadmap::build(&map, &cfg.roadmap));
        if !d.open && d.chosen.is_none() && only.is_none() {
            let (said, probed) = probe(&mut d, &map, &beliefs, (here.x, here.y), goal, &cfg, heavy)?;
            probing = said;
            turned = probed.filter(|(_, axis)| *axis == namo::manip::TURN).map(|(n, _)| n);
        }
        // Still nothing: a blocker with no manipulation may be hemmed in
        // by a table that separates nothing (so the NAMO-MDP never moves
        // it): one beside it, or one in the way the blocker itself would
        // take out (a table turning about its wheel into a desk). Moving
        // that one away first makes room; the replan after it searches the
        // blocker again.
        if !d.open && d.chosen.is_none() && only.is_none() {
            let scene = scene(roadmap(), &rects, &map, (here.x, here.y), goal);
            if let Some(said) = make_room(&mut d, &scene, &beliefs, &cfg, heavy, false) {
                probing = format!("{probing}{said}");
                room_made = true;
            }
        }
        // Still nothing: no manipulation from one grasp opens the way.
        // One that takes a table part of the way out, from which the next
        // grasp can go on, is the last resort (`Plan::staged`).
        if !d.open && d.chosen.is_none() {
            let mut staged_cfg = cfg;
            staged_cfg.search.staged = true;
            // No cache: its entries say "no plan" for one grasp.
            let d2 = plan(&map, &beliefs, (here.x, here.y), goal, &staged_cfg, only, &[]).map_err(SkillError::msg)?;
            if let Some(c) = &d2.chosen {
                probing = format!("{probing}{}", stroke(c));
                let (searched, rollouts) = (d.searched + d2.searched, d.rollouts + d2.rollouts);
                d.chosen = d2.chosen;
                d.actions = d2.actions;
                d.cache = d2.cache;
                d.searched = searched;
                d.rollouts = rollouts;
            } else {
                d.searched += d2.searched;
                d.rollouts += d2.rollouts;
                // A table believed static from one try, tried in strokes.
                if only.is_none() {
                    let (tried, probed) = probe(&mut d, &map, &beliefs, (here.x, here.y), goal, &staged_cfg, heavy)?;
                    turned = probed.filter(|(_, axis)| *axis == namo::manip::TURN).map(|(n, _)| n);
                    if let Some(c) = d.chosen.as_ref().filter(|_| !tried.is_empty()) {
                        probing = format!("{probing}{tried}{}", stroke(c));
                    }
                }
            }
        }
        // Still nothing: two blockers may hem each other in (two pivots
        // filling a doorway, each turning into the other, or a table
        // believed static from one pull standing in a pivot's turn): one
        // is moved out of the way the other turns or moves through, and
        // the replan after it searches the other again. Last, so the
        // strokes above, which open the way by themselves, go first.
        if !d.open && d.chosen.is_none() && only.is_none() {
            let scene = scene(roadmap(), &rects, &map, (here.x, here.y), goal);
            if let Some(said) = make_room(&mut d, &scene, &beliefs, &cfg, heavy, true) {
                probing = format!("{probing}{said}");
                room_made = true;
            }
        }
        // No plan at all: say which movable blockers cannot open the way
        // whatever the robot does (every way they move meets a wall or a
        // table believed static), so a `no_solution` names its proof.
        if !d.open && d.chosen.is_none() {
            let scene = scene(roadmap(), &rects, &map, (here.x, here.y), goal);
            let fixed: Vec<bool> = beliefs
                .iter()
                .map(|b| b.class() == namo::model::Class::Static)
                .collect();
            for (k, b) in beliefs.iter().enumerate() {
                if fixed[k] || !d.actions.iter().any(|a| a.object == b.name && a.q.is_none()) {
                    continue;
                }
                let pose = namo::control::Pose::new(rects[k].x, rects[k].y, rects[k].theta);
                if let Some(met) = namo::manip::boxed_in(&scene, k, b, &pose, &fixed, &cfg.search) {
                    let met: Vec<String> = met
                        .iter()
                        .map(|w| match w {
                            namo::manip::Way::Table(q) => format!("{} (static)", beliefs[*q].name),
                            _ => "a wall".to_string(),
                        })
                        .collect();
                    probing = format!(
                        "{probing}; boxed in: {} ({}) meets {} whichever way it moves",
                        b.name,
                        b.class().name(),
                        met.join(" or ")
                    );
                }
            }
        }
        if let Some(n) = &turned
            && let Some(b) = store.beliefs.iter_mut().find(|b| &b.name == n)
        {
            b.turned = true;
        }
        // Stages in a row per object: bounded (namo::manip::MAX_STAGES).
        if let Some(c) = &d.chosen
            && let Some(b) = store.beliefs.iter_mut().find(|b| b.name == c.object)
        {
            b.stages = if c.staged || room_made { b.stages + 1 } else { 0 };
        }
        let planning_time = t0.elapsed().as_secs_f64();
        ctx.check()?;
        // Keep the cache entries of objects this call did not look at.
        let mut cache = d.cache.clone();
        for c in &store.cache {
            if !cache.iter().any(|k| k.object == c.object) {
                cache.push(c.clone());
            }
        }
        store.cache = cache;
        let actions = serde_json::to_value(&d.actions).unwrap_or_default();
        let mut results = NamoPlanResults {
            action: serde_json::Value::Null,
            store: serde_json::Value::Null,
            goal: Point { x: goal.0, y: goal.1 },
            object: String::new(),
            kind: String::new(),
            region: d.goal_region.unwrap_or(0),
            expected: 0.0,
            actions,
            regions: d.regions.len(),
            searched: d.searched,
            planning_time: r3(planning_time),
        };
        let summary = d
            .actions
            .iter()
            .map(|a| match (&a.kind, a.q) {
                (Some(k), Some(q)) => format!("{} {k} Q={q:.2}", a.object),
                _ => format!("{}: none", a.object),
            })
            .collect::<Vec<_>>()
            .join(", ");
        let outcome = if d.open {
            "open"
        } else if let Some(c) = &d.chosen {
            results.object = c.object.clone();
            results.kind = c.kind.name().to_string();
            results.expected = c.q;
            results.region = c.region;
            results.action = serde_json::to_value(c).map_err(SkillError::msg)?;
            "planned"
        } else {
            "no_plan"
        };
        results.store = serde_json::to_value(&store).map_err(SkillError::msg)?;
        let msg = format!(
            "{} regions; {summary}; {} searches, {} rollouts, {:.3} s{probing}",
            d.regions.len(),
            d.searched,
            d.rollouts,
            planning_time
        );
        Ok(Outcome::new(outcome).with_results(results).with_message(msg))
    }
}

/// Making room for a blocker with no manipulation (each object of `d`'s
/// actions without a plan): a table that hems it in (beside it, in the way
/// it would turn or move out on its own, or where the robot would stand to
/// grasp it) is moved away first, and the replan after it searches the
/// blocker again. A blocker believed static that turned a little about a
/// wheel's place is hemmed in as its probing turn would be. Tables the
/// NAMO-MDP moves (other blockers) are left to it unless `among_blockers`:
/// then only other blockers are moved, out of the way one turns or moves
/// through (by [`BLOCKER_CLEARANCE`]), or else clear of where it stands
/// when they are within 30 cm of it ([`CLEAR_STEP`]).
/// The first table with a plan becomes `d`'s choice; returns what to add to
/// the message.
fn make_room(
    d: &mut Decision,
    scene: &Scene<'_>,
    beliefs: &[Belief],
    cfg: &Config,
    heavy: f64,
    among_blockers: bool,
) -> Option<String> {
    let rects = scene.rects;
    let blockers: Vec<usize> = beliefs
        .iter()
        .enumerate()
        .filter(|(_, b)| d.actions.iter().any(|a| a.object == b.name && a.q.is_none()))
        .map(|(k, _)| k)
        .collect();
    for &k in &blockers {
        let pose_k = namo::control::Pose::new(rects[k].x, rects[k].y, rects[k].theta);
        let turning = match beliefs[k].probe(heavy) {
            Some((namo::manip::TURN, p)) => p,
            _ => beliefs[k].clone(),
        };
        // (table, what it must stand clear of, how far, why).
        let mut rooms: Vec<(usize, Vec<Rect>, f64, &str)> =
            namo::manip::hemmed_by(scene, k, &turning, &pose_k, &cfg.search)
                .into_iter()
                .map(|(q, swept)| {
                    let margin = if among_blockers {
                        BLOCKER_CLEARANCE
                    } else {
                        SWEEP_CLEARANCE
                    };
                    (q, swept, margin, "out of the way it turns or moves through")
                })
                .collect();
        if among_blockers {
            // Or, when that sweep cannot be cleared, just clear of where it
            // stands (a pivot beside a cart turns away from it, office
            // 084): 10 cm, and 5 cm more with each such move in a row, so
            // a repeat asks for more than the last move gave.
            for q in 0..rects.len() {
                if q != k && rects[q].gap(&rects[k]) <= MAKE_ROOM_NEAR {
                    let margin = SWEEP_CLEARANCE + CLEAR_STEP * f64::from(beliefs[q].stages);
                    rooms.push((q, vec![rects[k]], margin, "clear of"));
                }
            }
        } else {
            for q in 0..rects.len() {
                if q != k && rects[q].gap(&rects[k]) <= MAKE_ROOM_NEAR {
                    rooms.push((q, vec![rects[k]], MAKE_ROOM, "away from"));
                }
            }
            // A table where the robot would stand to grasp the blocker.
            for (q, at) in namo::manip::stance_hemmed_by(scene, k, &turning, &pose_k, &cfg.robot, &cfg.search) {
                rooms.push((q, vec![at], cfg.robot.radius + STANCE_ROOM, "off the stance to grasp"));
            }
        }
        for (q, away, margin, why) in rooms {
            // Only tables still in the way, and not moved for the others
            // more than `MAX_STAGES` times in a row.
            let clear = away.iter().all(|r| rects[q].gap(r) >= margin);
            if blockers.contains(&q) != among_blockers || clear || beliefs[q].stages >= namo::manip::MAX_STAGES {
                continue;
            }
            let bq = &beliefs[q];
            // A static belief from one try is tried as a probe is.
            let (bq, probe) = if bq.class() == namo::model::Class::Static {
                match bq.probe(heavy) {
                    Some((_, p)) => (p, true),
                    None => continue,
                }
            } else {
                (bq.clone(), false)
            };
            let scene = Scene {
                make_room: Some((away, margin)),
                ..scene.clone()
            };
            let pose = namo::control::Pose::new(rects[q].x, rects[q].y, rects[q].theta);
            let (found, rollouts) = namo::manip::search(&scene, q, &bq, &pose, &cfg.robot, &cfg.reward, &cfg.search);
            d.searched += 1;
            d.rollouts += rollouts;
            if let Some(mut p) = found {
                // `Clear` checks for an opening to the goal; the plan runs
                // its course and the replan follows.
                p.target = scene.target;
                p.region = d.goal_region.unwrap_or(0);
                p.probe = probe;
                let said = format!("; making room: {} {} {why} {}", p.kind.name(), bq.name, beliefs[k].name);
                d.chosen = Some(p);
                return Some(said);
            }
        }
    }
    None
}

/// What the message says of a stroke (`Plan::staged`).
fn stroke(c: &Plan) -> String {
    format!(
        "; staged: {} {} {:.0}% of its way to an opening, to be grasped again",
        c.kind.name(),
        c.object,
        100.0 * c.success
    )
}

/// The world as a search on `map` sees it, the robot `here`, for opening
/// the way to `goal`.
fn scene<'a>(roadmap: &'a Roadmap, rects: &'a [Rect], map: &'a Map, here: (f64, f64), goal: (f64, f64)) -> Scene<'a> {
    Scene {
        roadmap,
        rects,
        walls: &map.walls,
        robot_at: here,
        target: goal,
        value: 0.0,
        make_room: None,
    }
}

/// Before the way is called blocked: a table believed static from one try
/// along one axis (it did not move at all) is tried once along the other,
/// planned as if it rolled that way (or along the same axis with a heavy
/// table's forces); the try's model update then says which it is. The
/// first belief and axis with a plan replaces `d`'s choice (marked a
/// probe); returns what to add to the message ("" when none had a plan),
/// and the object and axis probed ([`namo::manip::TURN`]: a turn about its
/// fitted joint).
fn probe(
    d: &mut Decision,
    map: &Map,
    beliefs: &[Belief],
    here: (f64, f64),
    goal: (f64, f64),
    cfg: &Config,
    heavy: f64,
) -> Result<(String, Option<(String, usize)>), SkillError> {
    for (k, b) in beliefs.iter().enumerate() {
        // Its axes in turn, until one has a plan.
        let mut next = b.clone();
        while let Some((axis, probe)) = next.probe(heavy) {
            match next.held.get_mut(axis) {
                Some(h) => *h = 2,
                None => next.turned = true,
            }
            let mut tried = beliefs.to_vec();
            tried[k] = probe;
            // No cache: the static belief's entry (no plan) must not answer
            // for the probe.
            let d2 = plan(map, &tried, here, goal, cfg, Some(&b.name), &[]).map_err(SkillError::msg)?;
            let (searched, rollouts) = (d.searched + d2.searched, d.rollouts + d2.rollouts);
            if d2.chosen.is_some() {
                let name = ["x", "y"];
                let said = if axis == namo::manip::TURN {
                    format!(
                        "; probing {} turning about ({:.2}, {:.2}) (it moved a little about that point)",
                        b.name, b.joint.wx, b.joint.wy
                    )
                } else if b.held[axis] == 0 {
                    format!(
                        "; probing {} along its {} (it held along its {} only)",
                        b.name,
                        name[axis],
                        name[1 - axis]
                    )
                } else {
                    format!(
                        "; probing {} along its {} again, with a heavy table's forces",
                        b.name, name[axis]
                    )
                };
                let actions = std::mem::take(&mut d.actions);
                *d = d2;
                if let Some(c) = d.chosen.as_mut() {
                    c.probe = true;
                }
                // Report every object, the probed one's entry replaced.
                d.actions = actions
                    .into_iter()
                    .filter(|a| a.object != b.name)
                    .chain(d.actions.iter().filter(|a| a.object == b.name).cloned())
                    .collect();
                // The probe's cached plan is not the static belief's.
                d.cache.retain(|c| c.object != b.name);
                d.searched = searched;
                d.rollouts = rollouts;
                return Ok((said, Some((b.name.clone(), axis))));
            }
            d.searched = searched;
            d.rollouts = rollouts;
        }
    }
    Ok((String::new(), None))
}

/// Finds where the base stands to grasp the planned object (Fig. 4).
#[derive(Debug)]
pub struct GetGraspPoint;

/// Parameters of [`GetGraspPoint`].
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct GetGraspPointParams {
    /// The robot's name.
    #[serde(default = "default_robot")]
    pub robot: String,
    /// The object to grasp.
    pub object: String,
    /// The planned action (from `NamoPlan`): its grasp angle.
    pub action: serde_json::Value,
}

/// The grasp pose.
#[derive(Debug, Serialize, JsonSchema)]
pub struct GraspPoint {
    /// Base x (m).
    pub x: f64,
    /// Base y (m).
    pub y: f64,
    /// Base heading (rad).
    pub theta: f64,
    /// The grasp angle (rad, object frame).
    pub angle: f64,
}

impl Skill for GetGraspPoint {
    const NAME: &'static str = "GetGraspPoint";
    const DESCRIPTION: &'static str =
        "The base pose from which to grasp an object at the planned grasp angle, if a collision-free path reaches it";
    const OUTCOMES: &'static [&'static str] = &["found", "unreachable", mission_sdk::robot::LINK_LOST];
    type Params = GetGraspPointParams;
    type Results = GraspPoint;

    fn run(p: GetGraspPointParams, ctx: &mut Context) -> Result<Outcome<GraspPoint>, SkillError> {
        let plan: Plan = parse_param("action", &p.action)?;
        if plan.object != p.object {
            return Err(SkillError::msg(format!(
                "the action manipulates `{}`, not `{}`",
                plan.object, p.object
            )));
        }
        let (link, wm) = match connect_with_map(ctx, &p.robot) {
            Ok(x) => x,
            Err(e) => return link_outcome(e, None),
        };
        let half = wm
            .objects
            .iter()
            .find(|o| o.name == p.object)
            .map(|o| o.half)
            .ok_or_else(|| SkillError::msg(format!("`{}` is not on the robot's map", p.object)))?;
        let pose = object_pose(&link, &p.object)
            .ok_or_else(|| SkillError::msg(format!("the robot does not see `{}`", p.object)))?;
        let robot = Robot {
            radius: link.info().base.radius + crate::CLEARANCE,
            ..Robot::default()
        };
        let Some(g) = grasp_placed(half, &pose, plan.grasp.angle, &robot, plan.grasp.yaw, plan.grasp.nearer) else {
            return Ok(Outcome::new("unreachable").with_message("the face is too short for both grippers"));
        };
        let map = current_map(&link, &wm);
        let rm = Roadmap::build(&map, &Settings::default());
        let free = rm.free(&map.rects());
        let here = base_pose(&link);
        let result = GraspPoint {
            x: r3(g.base.x),
            y: r3(g.base.y),
            theta: r3(g.base.theta),
            angle: r3(g.angle),
        };
        if !rm.clear(&free, (g.base.x, g.base.y), (g.base.x, g.base.y))
            || rm.route(&free, (here.x, here.y), (g.base.x, g.base.y)).is_none()
        {
            return Ok(Outcome::new("unreachable")
                .with_results(result)
                .with_message("no collision-free path reaches the grasp point"));
        }
        Ok(Outcome::new("found").with_results(result))
    }
}
