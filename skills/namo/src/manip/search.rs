//! The search over grasp, twist and duration: every proposal of the policy
//! rolled out with the whole-body controller in the belief world, checked
//! for an opening, the best given a Monte Carlo evaluation over the
//! belief; and the staged plan (a stroke) when nothing opens the way from
//! one grasp.

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use serde::{Deserialize, Serialize};

use super::{
    Belief, Grasp, Kind, MAX_STAGES, Proposal, Robot, Way, candidate_grasps, kind_of, policy, rect_at, same_stance,
    stepped_in, way_out, wrap,
};
use crate::control::Pose;
use crate::mdp::{RewardParams, manipulation_reward};
use crate::model::{Body, Class, Joint};
use crate::plan::{Manipulation, Rollout, rollout};
use crate::regions::{Free, Rect, Roadmap};

/// Search settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Search {
    /// Object speeds tried (m/s, of the farthest point for rotations).
    pub speeds: [f64; 2],
    /// Longest manipulation considered (s).
    pub max_duration: f64,
    /// Rollout period (s).
    pub dt: f64,
    /// Opening checks along a rollout, every this long (s).
    pub check_every: f64,
    /// Model samples per candidate (the mean belief is the first).
    pub samples: usize,
    /// Candidates (best under the mean belief) given the Monte Carlo
    /// evaluation.
    pub finalists: usize,
    /// The twist ramps up from rest over this long (s): a smooth start, so
    /// the expected forces are those of moving the object, not of a jerk.
    pub ramp: f64,
    /// Extra time added to a plan past its predicted opening (s), so the
    /// robot can finish a motion that lags the prediction.
    pub slack: f64,
    /// Seed of the model sampler.
    pub seed: u64,
    /// Offer a staged plan (see [`Plan::staged`]) when no manipulation
    /// opens the way: off by default, the paper's search, so a caller
    /// tries everything that opens the way in one grasp first.
    pub staged: bool,
    /// A staged plan must cover this share of the way to the pose where
    /// the object, moved on along its twist, leaves the way open.
    pub min_progress: f64,
    /// ... and run at least this long (s).
    pub min_stage: f64,
}

impl Default for Search {
    fn default() -> Self {
        Self {
            speeds: [0.3, 0.4],
            max_duration: 9.0,
            dt: 0.04,
            check_every: 0.25,
            samples: 4,
            finalists: 3,
            ramp: 0.4,
            slack: 1.5,
            seed: 7,
            staged: false,
            min_progress: 0.1,
            min_stage: 1.0,
        }
    }
}

/// The world as one search sees it.
#[derive(Debug, Clone)]
pub struct Scene<'a> {
    /// Roadmap of the walls.
    pub roadmap: &'a Roadmap,
    /// Every movable obstacle now.
    pub rects: &'a [Rect],
    /// Fixed obstacles.
    pub walls: &'a [Rect],
    /// Where the robot is.
    pub robot_at: (f64, f64),
    /// A point of the region to open.
    pub target: (f64, f64),
    /// Value of that region.
    pub value: f64,
    /// Instead of opening the way to `target`: move the object until it
    /// stands this far (m) from every one of these rectangles (another
    /// table it hems in, or the poses that table sweeps through on its way
    /// out, [`hemmed_by`](super::hemmed_by)), making room for that table's own manipulation.
    pub make_room: Option<(Vec<Rect>, f64)>,
}

/// A planned manipulation: what `GetGraspPoint`, `Grasp` and `Clear`
/// execute, with its predicted outcome.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Plan {
    /// The object.
    pub object: String,
    /// Index of the obstacle in the planner's list.
    pub obstacle: usize,
    /// Push, pull, slide or rotate.
    pub kind: Kind,
    /// The belief's class it was planned for.
    pub class: Class,
    /// The grasp.
    pub grasp: Grasp,
    /// Object pose at the start (world).
    pub start: Pose,
    /// Desired object twist (object frame), held for `duration`.
    pub twist: [f64; 3],
    /// How long to manipulate (s), the slack included.
    pub duration: f64,
    /// Predicted time of the opening (s).
    pub opens_at: f64,
    /// Ramp-up time of the twist (s).
    pub ramp: f64,
    /// Period of the predicted trajectories (s).
    pub dt: f64,
    /// Predicted time, force and torque totals up to the opening (eq. 3).
    pub totals: (f64, f64, f64),
    /// Predicted object poses, one per period (mean belief).
    pub object_path: Vec<Pose>,
    /// Predicted base poses.
    pub base_path: Vec<Pose>,
    /// Expected wrist forces per period, object frame (the efference copy).
    pub wrist: Vec<[(f64, f64); 2]>,
    /// Largest expected force on one wrist (N).
    pub max_force: f64,
    /// Expected manipulation reward (eq. 3 without `V_s`), Monte Carlo mean.
    pub reward: f64,
    /// Expected Q-value: the reward plus the reached region's value, times
    /// the fraction of samples that opened it.
    pub q: f64,
    /// Fraction of model samples whose rollout opened the way.
    pub success: f64,
    /// Value of the region it opens.
    pub value: f64,
    /// A point of that region: `Clear` stops when it can be reached.
    pub target: (f64, f64),
    /// That region's id in the planner call that chose the plan.
    #[serde(default)]
    pub region: usize,
    /// A probe: planned on a hypothetical belief (a table believed static
    /// from one held axis, tried along the other), so its recording must
    /// update the belief even when it opens the way.
    #[serde(default)]
    pub probe: bool,
    /// A staged plan: no manipulation from one grasp opens the way, so this
    /// one takes the object as far out of it as it can go (until the table
    /// or the base would hit something, or the arms leave their
    /// workspace); `Clear` runs it for its whole duration and the replan
    /// after it grasps again from where the object then stands (a door
    /// opened in two or three strokes). Its `success` is the share it
    /// covers of the object's way to an opening.
    #[serde(default)]
    pub staged: bool,
}

/// Twist `t` at time `at` of a manipulation that ramps up over `ramp`.
pub fn ramped(t: [f64; 3], at: f64, ramp: f64) -> [f64; 3] {
    let k = if ramp > 0.0 { (at / ramp).clamp(0.0, 1.0) } else { 1.0 };
    t.map(|x| x * k)
}

impl Plan {
    /// The desired object twist at time `t` of the manipulation.
    pub fn twist_at(&self, t: f64) -> [f64; 3] {
        if t > self.duration {
            [0.0; 3]
        } else {
            ramped(self.twist, t, self.ramp)
        }
    }
}

/// The outcome of one rollout against the scene.
struct Scored {
    /// Periods until the opening (None: never opened).
    opens: Option<usize>,
    /// Periods until the rollout became invalid (collision, workspace).
    valid_until: usize,
    rollout: Rollout,
}

/// Checks rollout `r` of a table of `half` against the scene every
/// `check_every`: valid while the table clears the walls and `others` and
/// the base clears them too; open once the base reaches the target with
/// the table where it is (`fixed`: the roadmap with `others` in place),
/// and still at the next check. Validity is checked on past the opening
/// for `slack` periods, as far as a plan's slack could take the robot.
fn score(
    scene: &Scene<'_>,
    fixed: &Free,
    others: &[Rect],
    half: (f64, f64),
    r: Rollout,
    s: &Search,
    slack: usize,
) -> Scored {
    let every = ((s.check_every / s.dt).round() as usize).max(1);
    let periods = r.wrist.len();
    let mut valid_until = periods;
    let mut opens = None;
    let mut tentative = None;
    let mut k = every;
    while k <= periods {
        let o = rect_at(half, &r.object[k]);
        let b = r.base[k];
        let hits = scene.walls.iter().chain(others).any(|w| o.overlaps(w))
            || scene
                .walls
                .iter()
                .chain(others)
                .any(|w| w.distance((b.x, b.y)) < scene.roadmap.radius);
        if hits || r.workspace_until.is_some_and(|u| u < k) {
            valid_until = k.saturating_sub(every);
            break;
        }
        match opens {
            None => {
                let done = match &scene.make_room {
                    Some((away, d)) => away.iter().all(|r| o.gap(r) >= *d),
                    None => {
                        let free = scene.roadmap.free_with(fixed, &o);
                        scene.roadmap.connected(&free, (b.x, b.y), scene.target)
                    }
                };
                // An opening counts once it holds at the next check too: a
                // way that opens for one instant (a corner sweeping past a
                // gap barely wider than the robot) closes again under a
                // centimetre of error, and `Clear` would stop the robot in
                // a pocket.
                match (done, tentative) {
                    (true, Some(at)) => opens = Some(at),
                    (true, None) if scene.make_room.is_some() => opens = Some(k),
                    (true, None) => tentative = Some(k),
                    (false, _) => tentative = None,
                }
            }
            Some(at) if k >= at + slack => break,
            Some(_) => {}
        }
        k += every;
    }
    Scored {
        opens,
        valid_until,
        rollout: r,
    }
}

/// The totals of eq. (3) over the first `n` periods of a rollout.
fn totals_until(r: &Rollout, grasp: &[(f64, f64); 2], n: usize, dt: f64) -> (f64, f64, f64) {
    r.wrist.iter().take(n).fold((0.0, 0.0, 0.0), |acc, w| {
        let f = w[0].0.hypot(w[0].1) + w[1].0.hypot(w[1].1);
        let tau: f64 = w.iter().zip(grasp).map(|(w, p)| p.0 * w.1 - p.1 * w.0).sum();
        (acc.0 + dt, acc.1 + f * dt, acc.2 + tau.abs() * dt)
    })
}

/// Searches manipulations of obstacle `obstacle` (believed `b`, now at
/// `pose`) that open the way to `scene.target`, and returns the best
/// (`None` when nothing the policy proposes opens it) and the rollouts
/// spent.
pub fn search(
    scene: &Scene<'_>,
    obstacle: usize,
    b: &Belief,
    pose: &Pose,
    robot: &Robot,
    p: &RewardParams,
    s: &Search,
) -> (Option<Plan>, usize) {
    let (_, twists) = policy(b, &s.speeds);
    if twists.is_empty() {
        return (None, 0);
    }
    let here = scene.roadmap.free(scene.rects);
    let others: Vec<Rect> = scene
        .rects
        .iter()
        .enumerate()
        .filter(|(k, _)| *k != obstacle)
        .map(|(_, r)| *r)
        .collect();
    let fixed = scene.roadmap.free(&others);
    // Reachable grasps, one per stance.
    let mut grasps: Vec<Grasp> = Vec::new();
    for g in candidate_grasps(b, pose, robot, s) {
        let Some(g) = stepped_in(scene, b.half, pose, robot, g) else {
            continue;
        };
        let at = (g.base.x, g.base.y);
        if !same_stance(&grasps, &g) && scene.roadmap.route(&here, scene.robot_at, at).is_some() {
            grasps.push(g);
        }
    }
    let body = Body {
        half: b.half,
        mass: b.mass,
    };
    let periods = (s.max_duration / s.dt).round() as usize;
    let make = |g: &Grasp, twist: [f64; 3], mass: f64, joint: Joint, n: usize| Manipulation {
        body: Body { mass, ..body },
        joint,
        object: *pose,
        base: g.base,
        grasp: g.points,
        plan: (0..n).map(|i| ramped(twist, (i + 1) as f64 * s.dt, s.ramp)).collect(),
        dt: s.dt,
        max_force: robot.max_force,
        config: robot.config,
    };
    let mut rollouts = 0;
    // Stage 1: every proposal under the mean belief.
    let slack = (s.slack / s.dt).round() as usize;
    // (reward, proposal, periods to the opening, periods it stays valid).
    let mut ranked: Vec<(f64, Proposal, usize, usize)> = Vec::new();
    // Those that open nothing but stay valid long enough to be a stage.
    let min_stage = (s.min_stage / s.dt).round() as usize;
    let mut partial: Vec<(Grasp, [f64; 3], Scored)> = Vec::new();
    for g in &grasps {
        for &t in &twists {
            let r = rollout(&make(g, t, b.mass, b.joint, periods));
            rollouts += 1;
            let sc = score(scene, &fixed, &others, b.half, r, s, slack);
            let Some(n) = sc.opens else {
                if sc.valid_until >= min_stage {
                    partial.push((*g, t, sc));
                }
                continue;
            };
            let reward = manipulation_reward(p, totals_until(&sc.rollout, &g.points, n, s.dt));
            let mid = (
                0.5 * (g.points[0].0 + g.points[1].0),
                0.5 * (g.points[0].1 + g.points[1].1),
            );
            ranked.push((
                reward,
                Proposal {
                    grasp: *g,
                    twist: t,
                    kind: kind_of(t, g.normal, mid),
                },
                n,
                sc.valid_until,
            ));
        }
    }
    if ranked.is_empty() {
        if s.staged && scene.make_room.is_none() && b.stages < MAX_STAGES {
            return (staged(scene, obstacle, b, pose, partial, p, s), rollouts);
        }
        return (None, rollouts);
    }
    ranked.sort_by(|a, b| b.0.total_cmp(&a.0));
    ranked.truncate(s.finalists.max(1));
    // Stage 2: Monte Carlo over the belief for the finalists.
    let mut rng = ChaCha8Rng::seed_from_u64(s.seed ^ (obstacle as u64).wrapping_mul(0x9e37_79b9));
    let models = b.samples(s.samples.max(1), &mut rng);
    let mut best: Option<Plan> = None;
    for (_, prop, n_mean, valid) in ranked {
        // The slack stops where the predicted motion would hit something.
        let n_plan = (n_mean + slack).min(periods).min(valid.max(n_mean));
        let (mut reward_sum, mut opened, mut mean_rollout) = (0.0, 0usize, None);
        for (i, &(mass, joint)) in models.iter().enumerate() {
            let r = rollout(&make(&prop.grasp, prop.twist, mass, joint, n_plan));
            rollouts += 1;
            let sc = score(scene, &fixed, &others, b.half, r, s, 0);
            let n = sc.opens.unwrap_or(sc.valid_until.min(n_plan));
            reward_sum += manipulation_reward(p, totals_until(&sc.rollout, &prop.grasp.points, n, s.dt));
            if sc.opens.is_some() {
                opened += 1;
            }
            if i == 0 {
                mean_rollout = Some(sc.rollout);
            }
        }
        let m = models.len() as f64;
        let reward = reward_sum / m;
        let success = opened as f64 / m;
        let q = reward + p.gamma * scene.value * success;
        if best.as_ref().is_some_and(|b| b.q >= q) {
            continue;
        }
        let r = mean_rollout.unwrap_or_default();
        best = Some(Plan {
            object: b.name.clone(),
            obstacle,
            kind: prop.kind,
            class: b.class(),
            grasp: prop.grasp,
            start: *pose,
            twist: prop.twist,
            duration: n_plan as f64 * s.dt,
            opens_at: n_mean as f64 * s.dt,
            ramp: s.ramp,
            dt: s.dt,
            totals: totals_until(&r, &prop.grasp.points, n_mean, s.dt),
            max_force: r.max_wrist,
            object_path: r.object,
            base_path: r.base,
            wrist: r.wrist,
            reward,
            q,
            success,
            value: scene.value,
            target: scene.target,
            region: 0,
            probe: false,
            staged: false,
        });
    }
    (best, rollouts)
}

/// How far along twist `t` (in seconds of it) the object went from `from`
/// to `to`: the turned angle over the twist's rate, or the displacement
/// along its velocity over its speed.
fn progress_along(from: &Pose, to: &Pose, t: [f64; 3]) -> f64 {
    if t[2].abs() > 1e-9 {
        wrap(to.theta - from.theta) / t[2]
    } else {
        let (c, s) = (from.theta.cos(), from.theta.sin());
        let v = (c * t[0] - s * t[1], s * t[0] + c * t[1]);
        ((to.x - from.x) * v.0 + (to.y - from.y) * v.1) / (v.0 * v.0 + v.1 * v.1)
    }
}

/// The best stage among the rollouts that open nothing (`partial`): for
/// each twist, how long the object alone would have to follow it to leave
/// the way open ([`way_out`]); a rollout along a twist that opens it
/// is worth the share of that way it covers before it stops being valid
/// (the table or the base would hit something, or the arms leave their
/// workspace). The largest share wins, if it is at least
/// [`Search::min_progress`]. Planned on the mean belief; the replan after
/// it corrects what the model got wrong.
#[allow(clippy::too_many_arguments)]
fn staged(
    scene: &Scene<'_>,
    obstacle: usize,
    b: &Belief,
    pose: &Pose,
    partial: Vec<(Grasp, [f64; 3], Scored)>,
    p: &RewardParams,
    s: &Search,
) -> Option<Plan> {
    let mut opening: Vec<([f64; 3], Option<f64>)> = Vec::new();
    let mut best: Option<(f64, f64, Grasp, [f64; 3], Scored)> = None;
    for (g, t, sc) in partial {
        let tau = match opening.iter().find(|(u, _)| *u == t) {
            Some((_, tau)) => *tau,
            None => {
                let tau = match way_out(scene, obstacle, b.half, pose, t, &[], &[], s).0 {
                    Way::Opens(tau) => Some(tau),
                    _ => None,
                };
                opening.push((t, tau));
                tau
            }
        };
        let Some(tau) = tau else { continue };
        let n = sc.valid_until;
        let share = (progress_along(pose, &sc.rollout.object[n], t) / tau).min(1.0);
        let reward = manipulation_reward(p, totals_until(&sc.rollout, &g.points, n, s.dt));
        if share < s.min_progress || best.as_ref().is_some_and(|(bs, br, ..)| (*bs, *br) >= (share, reward)) {
            continue;
        }
        best = Some((share, reward, g, t, sc));
    }
    let (share, reward, g, t, sc) = best?;
    let n = sc.valid_until;
    let mid = (
        0.5 * (g.points[0].0 + g.points[1].0),
        0.5 * (g.points[0].1 + g.points[1].1),
    );
    let mut r = sc.rollout;
    r.object.truncate(n + 1);
    r.base.truncate(n + 1);
    r.wrist.truncate(n);
    let max_force = r.wrist.iter().flatten().map(|w| w.0.hypot(w.1)).fold(0.0, f64::max);
    Some(Plan {
        object: b.name.clone(),
        obstacle,
        kind: kind_of(t, g.normal, mid),
        class: b.class(),
        grasp: g,
        start: *pose,
        twist: t,
        duration: n as f64 * s.dt,
        opens_at: n as f64 * s.dt,
        ramp: s.ramp,
        dt: s.dt,
        totals: totals_until(&r, &g.points, n, s.dt),
        max_force,
        object_path: r.object,
        base_path: r.base,
        wrist: r.wrist,
        reward,
        // A stage is worth the share of the way it covers, a step further
        // off than an opening (one more action before the region).
        q: reward + p.gamma * p.gamma * scene.value * share,
        success: share,
        value: scene.value,
        target: scene.target,
        region: 0,
        probe: false,
        staged: true,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manip::fixtures::on_office;

    #[test]
    fn a_way_open_for_one_instant_is_not_an_opening() {
        // Exp. 1's office with one table across the doorway.
        let mut map = crate::fixtures::office();
        map.obstacles = vec![(
            "door_table".into(),
            Rect {
                x: -0.45,
                y: 0.0,
                theta: 0.0,
                hx: 0.35,
                hy: 0.75,
            },
        )];
        let s = Search::default();
        let every = (s.check_every / s.dt).round() as usize;
        let blocking = Pose::new(-0.45, 0.0, 0.0);
        let aside = Pose::new(-1.5, -1.6, 0.0);
        // A fabricated prediction: the table in the door, out of it at the
        // second check only (or from then on), in it again at the third.
        let predicted = |out: &dyn Fn(usize) -> bool| Rollout {
            object: (0..=4 * every)
                .map(|k| if out(k / every) { aside } else { blocking })
                .collect(),
            base: vec![Pose::new(-3.0, 1.5, 0.0); 4 * every + 1],
            wrist: vec![[(0.0, 0.0); 2]; 4 * every],
            ..Rollout::default()
        };
        on_office(&map, |scene| {
            let fixed = scene.roadmap.free(&[]);
            let instant = score(scene, &fixed, &[], (0.35, 0.75), predicted(&|c| c == 2), &s, 0);
            assert_eq!(instant.opens, None);
            let lasting = score(scene, &fixed, &[], (0.35, 0.75), predicted(&|c| c >= 2), &s, 0);
            assert_eq!(lasting.opens, Some(2 * every));
        });
    }
}
