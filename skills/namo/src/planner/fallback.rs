//! When the NAMO-MDP has no plan (beyond the paper): before the way is
//! called blocked, a table believed static from one try is tried again
//! ([`Belief::probe`]); a table that hems a blocker in is moved away
//! first ([`hemmed_by`], [`stance_hemmed_by`]); a stroke takes a table part
//! of the way out ([`Plan::staged`]); two blockers that hem each other in
//! are moved out of each other's way; and with no plan at all, the
//! blockers that cannot open the way whatever the robot does are named
//! ([`boxed_in`]). [`decide`] runs them in that order.

use std::cell::OnceCell;

use super::{Cached, Config, Decision, plan};
use crate::control::Pose;
use crate::manip::{Belief, MAX_STAGES, Plan, Scene, TURN, Way, boxed_in, hemmed_by, search, stance_hemmed_by};
use crate::model::Class;
use crate::regions::{Map, Rect, Roadmap};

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
/// with each such move in a row (bounded by [`MAX_STAGES`]).
const CLEAR_STEP: f64 = 0.05;
/// Making room for a stance: the table ends this far (m) beyond the
/// footprint (its clearance included) from where the base would stand.
const STANCE_ROOM: f64 = 0.1;

/// The planner's decision after its fallbacks ([`decide`]).
#[derive(Debug, Clone)]
pub struct Choice {
    /// The decision, its choice possibly a fallback's.
    pub decision: Decision,
    /// What the fallbacks say, to add to a message ("" when none said
    /// anything; else each part starts with "; ").
    pub said: String,
    /// An object probed as turning about its fitted joint, so it is probed
    /// so once ([`Belief::turned`]).
    pub turned: Option<String>,
    /// Whether the choice makes room for another table (counted as a
    /// stage: bounded in a row, as strokes are).
    pub room_made: bool,
}

impl Choice {
    /// Whether neither the way is open nor an action chosen.
    fn stuck(&self) -> bool {
        !self.decision.open && self.decision.chosen.is_none()
    }

    /// Writes what the choice implies into the `beliefs` kept across
    /// calls: the probed turn, and the stages in a row of the chosen
    /// object (bounded by [`MAX_STAGES`]; a choice that is neither a
    /// stroke nor making room resets them).
    pub fn mark(&self, beliefs: &mut [Belief]) {
        if let Some(n) = &self.turned
            && let Some(b) = beliefs.iter_mut().find(|b| &b.name == n)
        {
            b.turned = true;
        }
        if let Some(c) = &self.decision.chosen
            && let Some(b) = beliefs.iter_mut().find(|b| b.name == c.object)
        {
            b.stages = if c.staged || self.room_made { b.stages + 1 } else { 0 };
        }
    }

    /// The cache to keep: this call's entries, and those of `old` for the
    /// objects this call did not look at.
    pub fn merged_cache(&self, old: &[Cached]) -> Vec<Cached> {
        let mut cache = self.decision.cache.clone();
        for c in old {
            if !cache.iter().any(|k| k.object == c.object) {
                cache.push(c.clone());
            }
        }
        cache
    }
}

/// What one planner call works on, shared by the fallbacks.
struct World<'a> {
    map: &'a Map,
    beliefs: &'a [Belief],
    here: (f64, f64),
    goal: (f64, f64),
    cfg: &'a Config,
    only: Option<&'a str>,
    /// The heaviest plausible mass (kg), a probe's.
    heavy: f64,
    rects: Vec<Rect>,
    /// Built only when a fallback needs it.
    roadmap: OnceCell<Roadmap>,
}

impl World<'_> {
    /// The world as a search sees it, for opening the way to the goal.
    fn scene(&self) -> Scene<'_> {
        Scene {
            roadmap: self.roadmap.get_or_init(|| Roadmap::build(self.map, &self.cfg.roadmap)),
            rects: &self.rects,
            walls: &self.map.walls,
            robot_at: self.here,
            target: self.goal,
            value: 0.0,
            make_room: None,
        }
    }
}

/// [`plan`] (same arguments), then, while the way is not open and nothing
/// is chosen, the fallbacks in turn: probes (not with `only`), making room
/// for a blocker, a stroke (and probes in strokes), making room among the
/// blockers, and last the proof of what is boxed in.
pub fn decide(
    map: &Map,
    beliefs: &[Belief],
    here: (f64, f64),
    goal: (f64, f64),
    cfg: &Config,
    only: Option<&str>,
    cache: &[Cached],
) -> Result<Choice, String> {
    let mut c = Choice {
        decision: plan(map, beliefs, here, goal, cfg, only, cache)?,
        said: String::new(),
        turned: None,
        room_made: false,
    };
    let w = World {
        map,
        beliefs,
        here,
        goal,
        cfg,
        only,
        heavy: crate::learn::Options::default().mass.1,
        rects: map.rects(),
        roadmap: OnceCell::new(),
    };
    // Before the way is called blocked: tables believed static from one
    // try are tried again (`probe`).
    if c.stuck() && only.is_none() {
        let (said, probed) = probe(&mut c.decision, &w, cfg)?;
        c.said = said;
        c.turned = turned_of(probed);
    }
    // Still nothing: a blocker with no manipulation may be hemmed in by a
    // table that separates nothing (so the NAMO-MDP never moves it): one
    // beside it, or one in the way the blocker itself would take out (a
    // table turning about its wheel into a desk). Moving that one away
    // first makes room; the replan after it searches the blocker again.
    if c.stuck() && only.is_none() {
        room_for(&mut c, &w, false);
    }
    // Still nothing: no manipulation from one grasp opens the way. One
    // that takes a table part of the way out, from which the next grasp
    // can go on, is the last resort (`Plan::staged`).
    if c.stuck() {
        strokes(&mut c, &w)?;
    }
    // Still nothing: two blockers may hem each other in (two pivots
    // filling a doorway, each turning into the other, or a table believed
    // static from one pull standing in a pivot's turn): one is moved out
    // of the way the other turns or moves through, and the replan after it
    // searches the other again. Last, so the strokes above, which open the
    // way by themselves, go first.
    if c.stuck() && only.is_none() {
        room_for(&mut c, &w, true);
    }
    // No plan at all: say which movable blockers cannot open the way
    // whatever the robot does (every way they move meets a wall or a table
    // believed static), so a `no_solution` names its proof.
    if c.stuck() {
        c.said.push_str(&boxed_in_proof(&c.decision, &w));
    }
    Ok(c)
}

/// The object of a probe that turned about its fitted joint.
fn turned_of(probed: Option<(String, usize)>) -> Option<String> {
    probed.filter(|(_, axis)| *axis == TURN).map(|(n, _)| n)
}

/// [`make_room`] on `c`'s decision, noted in `c`.
fn room_for(c: &mut Choice, w: &World<'_>, among_blockers: bool) {
    if let Some(said) = make_room(&mut c.decision, &w.scene(), w.beliefs, w.cfg, w.heavy, among_blockers) {
        c.said.push_str(&said);
        c.room_made = true;
    }
}

/// The planner again with staged plans (`Plan::staged`) allowed; with none,
/// probes planned in strokes (not with `only`).
fn strokes(c: &mut Choice, w: &World<'_>) -> Result<(), String> {
    let mut staged_cfg = *w.cfg;
    staged_cfg.search.staged = true;
    let d = &mut c.decision;
    // No cache: its entries say "no plan" for one grasp.
    let d2 = plan(w.map, w.beliefs, w.here, w.goal, &staged_cfg, w.only, &[])?;
    if let Some(chosen) = &d2.chosen {
        c.said.push_str(&stroke(chosen));
        let (searched, rollouts) = (d.searched + d2.searched, d.rollouts + d2.rollouts);
        d.chosen = d2.chosen;
        d.actions = d2.actions;
        d.cache = d2.cache;
        d.searched = searched;
        d.rollouts = rollouts;
        return Ok(());
    }
    d.searched += d2.searched;
    d.rollouts += d2.rollouts;
    // A table believed static from one try, tried in strokes.
    if w.only.is_none() {
        let (tried, probed) = probe(d, w, &staged_cfg)?;
        c.turned = turned_of(probed);
        if let Some(chosen) = c.decision.chosen.as_ref().filter(|_| !tried.is_empty()) {
            c.said = format!("{}{tried}{}", c.said, stroke(chosen));
        }
    }
    Ok(())
}

/// What a message says of the blockers of `d` (actions without a plan)
/// that are boxed in ([`boxed_in`]), each part starting with "; ".
fn boxed_in_proof(d: &Decision, w: &World<'_>) -> String {
    let scene = w.scene();
    let beliefs = w.beliefs;
    let fixed: Vec<bool> = beliefs.iter().map(|b| b.class() == Class::Static).collect();
    let mut said = String::new();
    for (k, b) in beliefs.iter().enumerate() {
        if fixed[k] || !d.actions.iter().any(|a| a.object == b.name && a.q.is_none()) {
            continue;
        }
        let pose = Pose::new(w.rects[k].x, w.rects[k].y, w.rects[k].theta);
        if let Some(met) = boxed_in(&scene, k, b, &pose, &fixed, &w.cfg.search) {
            let met: Vec<String> = met
                .iter()
                .map(|way| match way {
                    Way::Table(q) => format!("{} (static)", beliefs[*q].name),
                    _ => "a wall".to_string(),
                })
                .collect();
            said = format!(
                "{said}; boxed in: {} ({}) meets {} whichever way it moves",
                b.name,
                b.class().name(),
                met.join(" or ")
            );
        }
    }
    said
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
        let turning = match beliefs[k].probe(heavy) {
            Some((TURN, p)) => p,
            _ => beliefs[k].clone(),
        };
        for (q, away, margin, why) in rooms(scene, k, &turning, beliefs, cfg, among_blockers) {
            // Only tables still in the way, and not moved for the others
            // more than `MAX_STAGES` times in a row.
            let clear = away.iter().all(|r| rects[q].gap(r) >= margin);
            if blockers.contains(&q) != among_blockers || clear || beliefs[q].stages >= MAX_STAGES {
                continue;
            }
            let bq = &beliefs[q];
            // A static belief from one try is tried as a probe is.
            let (bq, probe) = if bq.class() == Class::Static {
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
            let pose = Pose::new(rects[q].x, rects[q].y, rects[q].theta);
            let (found, rollouts) = search(&scene, q, &bq, &pose, &cfg.robot, &cfg.reward, &cfg.search);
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

/// A table to move, the rectangles it must end clear of, by how far (m),
/// and why (for the message).
type Room = (usize, Vec<Rect>, f64, &'static str);

/// The rooms [`make_room`] may make for blocker `k` (believed `turning`
/// for its own way out): out of the poses it sweeps through, and either
/// (`among_blockers`) clear of where it stands or away from it and off the
/// stances to grasp it.
fn rooms(
    scene: &Scene<'_>,
    k: usize,
    turning: &Belief,
    beliefs: &[Belief],
    cfg: &Config,
    among_blockers: bool,
) -> Vec<Room> {
    let rects = scene.rects;
    let pose_k = Pose::new(rects[k].x, rects[k].y, rects[k].theta);
    let mut rooms: Vec<Room> = hemmed_by(scene, k, turning, &pose_k, &cfg.search)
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
        for (q, at) in stance_hemmed_by(scene, k, turning, &pose_k, &cfg.robot, &cfg.search) {
            rooms.push((q, vec![at], cfg.robot.radius + STANCE_ROOM, "off the stance to grasp"));
        }
    }
    rooms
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

/// Before the way is called blocked: a table believed static from one try
/// along one axis (it did not move at all) is tried once along the other,
/// planned as if it rolled that way (or along the same axis with a heavy
/// table's forces); the try's model update then says which it is. The
/// first belief and axis with a plan replaces `d`'s choice (marked a
/// probe); returns what to add to the message ("" when none had a plan),
/// and the object and axis probed ([`TURN`]: a turn about its
/// fitted joint).
fn probe(d: &mut Decision, w: &World<'_>, cfg: &Config) -> Result<(String, Option<(String, usize)>), String> {
    let (beliefs, heavy) = (w.beliefs, w.heavy);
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
            let d2 = plan(w.map, &tried, w.here, w.goal, cfg, Some(&b.name), &[])?;
            let (searched, rollouts) = (d.searched + d2.searched, d.rollouts + d2.rollouts);
            if d2.chosen.is_some() {
                let name = ["x", "y"];
                let said = if axis == TURN {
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::fixtures::office;
    use crate::model::Joint;
    use crate::planner::tests::{cfg, priors};

    #[test]
    fn a_table_static_from_one_held_pull_is_probed_axis_after_axis_until_one_has_a_plan() {
        let map = office();
        let mut beliefs = priors(&map);
        for b in &mut beliefs {
            b.joint = Joint {
                wx: 0.0,
                wy: 0.0,
                mu_x: 0.9,
                mu_y: 0.9,
                mu_theta: 0.45,
            };
            b.updates = 1;
        }
        let (here, goal) = ((-3.0, 0.0), (3.0, 0.0));
        // Both static, no evidence to try again: no plan, and the proof
        // names no box (static tables are not blockers to prove).
        let none = decide(&map, &beliefs, here, goal, &cfg(), None, &[]).unwrap();
        assert!(none.decision.chosen.is_none() && none.said.is_empty(), "{}", none.said);
        // The square table held along its x only: probed along its y
        // first, which finds no plan here, then along its x again with a
        // heavy table's forces.
        beliefs[0].held = [1, 0];
        let c = decide(&map, &beliefs, here, goal, &cfg(), None, &[]).unwrap();
        let p = c.decision.chosen.as_ref().expect("a probe");
        assert!(p.probe && p.object == "square", "{}", p.object);
        assert!(
            c.said
                .starts_with("; probing square along its x again, with a heavy table's forces"),
            "{}",
            c.said
        );
        assert!(!c.room_made && c.turned.is_none());
        assert!(c.decision.actions.iter().any(|a| a.object == "rectangular"));
        // Not a stage: the stages in a row are reset.
        beliefs[0].stages = 2;
        c.mark(&mut beliefs);
        assert_eq!(beliefs[0].stages, 0);
        // The probe's plan is not cached for the static belief; an older
        // entry of an object this call did not look at is kept.
        assert!(c.decision.cache.iter().all(|k| k.object != "square"));
        let mut old = none.decision.cache.clone();
        old.retain(|k| k.object == "square");
        let merged = c.merged_cache(&old);
        assert_eq!(merged.len(), c.decision.cache.len() + old.len());
    }
}
