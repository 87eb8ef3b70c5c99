//! `Clear`: executes a planned manipulation with the whole-body controller,
//! watching the wrists against the plan's efference copy and the roadmap
//! for an opening (Section V-C).

use std::collections::VecDeque;

use mission_sdk::robot::{LINK_LOST, LinkError, RobotLink, link_outcome};
use mission_sdk::{Context, Outcome, Skill, SkillError};
use namo::control::{Config, Pose, WholeBody};
use namo::learn::Recording;
use namo::manip::Plan;
use namo::mdp::{RewardParams, manipulation_reward};
use namo::model::Wrench;
use namo::regions::{Roadmap, Settings};
use robot_interface::WorldMap;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{base_pose, connect, current_map, default_robot, half_of, object_pose, parse_param, r3, world_map};

/// How long the grippers hold still after an unexpected force (s).
const PAUSE: f64 = 0.4;

/// Clears an obstacle out of the way to a region.
#[derive(Debug)]
pub struct Clear;

fn default_threshold() -> f64 {
    1.5
}
fn default_floor() -> f64 {
    12.0
}
fn default_check() -> f64 {
    0.25
}
fn default_true() -> bool {
    true
}
fn default_stall() -> f64 {
    2.0
}
fn default_filter() -> f64 {
    0.1
}

/// Parameters of [`Clear`].
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ClearParams {
    /// The robot's name.
    #[serde(default = "default_robot")]
    pub robot: String,
    /// The free-space region to open (`NamoPlan`'s `region`).
    pub region: usize,
    /// The planned action (`NamoPlan`'s `action`).
    pub action: serde_json::Value,
    /// The grasp made (`Grasp`'s `points`, object frame).
    pub grasp: Vec<(f64, f64)>,
    /// A wrist force above this multiple of the largest expected one is
    /// unexpected (the paper: 150%).
    #[serde(default = "default_threshold")]
    pub threshold: f64,
    /// Expected maxima below this (N) are raised to it: sensor noise is not
    /// a surprise.
    #[serde(default = "default_floor")]
    pub force_floor: f64,
    /// Opening checks every this long (s, robot time).
    #[serde(default = "default_check")]
    pub check_every: f64,
    /// One more opening check at the plan's predicted opening: the
    /// planner's checks and these run at different phases, and a way a
    /// table opens as it sweeps past may be seen by one and not the other
    /// (without it, office 027 of the sweep ends `no_solution`).
    #[serde(default = "default_true")]
    pub check_at_opening: bool,
    /// `stalled` when the object moved less than 1 cm in this long (s)
    /// while the plan moved it more than 5 cm.
    #[serde(default = "default_stall")]
    pub stall_after: f64,
    /// Wrist forces are averaged over this window before comparing (s).
    #[serde(default = "default_filter")]
    pub filter: f64,
}

/// What happened.
#[derive(Debug, Default, Serialize, JsonSchema)]
pub struct ClearResult {
    /// The manipulation as recorded: object poses and the wrenches at the
    /// grasp points (world frame), `UpdateModel`'s data.
    pub recording: serde_json::Value,
    /// Observed reward: eq. (3) on the measured totals, plus the region's
    /// value when it opened.
    pub observed_reward: f64,
    /// Measured time (s), total force (N s), total torque (N m s).
    pub totals: (f64, f64, f64),
    /// Largest filtered wrist force (N).
    pub max_force: f64,
    /// The plan's largest expected force (N).
    pub expected_max_force: f64,
    /// The object manipulated.
    pub object: String,
    /// Push, pull, slide or rotate.
    pub kind: String,
    /// Robot time at the end (s).
    pub t: f64,
}

/// What [`Clear`] reports while it pulls or turns an object.
#[derive(Debug, serde::Serialize, schemars::JsonSchema)]
pub struct ClearFeedback {
    /// Base pose (x m, y m, heading rad).
    pub base: [f64; 3],
    /// The wrist force above which the motion is unexpected (the threshold
    /// times the planned force), N.
    pub limit: f64,
    /// Largest wrist force so far (mean over a short window), N.
    pub max_force: f64,
    /// Object pose (x m, y m, heading rad).
    pub object: [f64; 3],
    /// Seconds into the manipulation.
    pub t: f64,
}

impl Skill for Clear {
    const NAME: &'static str = "Clear";
    const DESCRIPTION: &'static str =
        "Runs a planned manipulation, comparing wrist forces with the expected ones and checking for an opening";
    const OUTCOMES: &'static [&'static str] =
        &["opened", "probed", "unexpected_force", "stalled", "timeout", LINK_LOST];
    type Params = ClearParams;
    type Results = ClearResult;
    const FEEDBACK: mission_sdk::FeedbackSchema = mission_sdk::FeedbackSchema::of::<ClearFeedback>();

    fn run(p: ClearParams, ctx: &mut Context) -> Result<Outcome<ClearResult>, SkillError> {
        let plan = checked(&p)?;
        let mut link = match connect(ctx, &p.robot) {
            Ok(l) => l,
            Err(e) => return link_outcome(e, None),
        };
        let r = (|| -> Result<Outcome<ClearResult>, LinkError> {
            let (wm, half, rm, start) = prepare(ctx, &link, &p.robot, &plan)?;
            let mut m = Manipulating::new(&p, &plan, &link, start);
            let outcome = m.drive(ctx, &mut link, &p, &plan, &wm, &rm)?;
            link.stop()?;
            link.grippers([0.0; 3], [0.0; 3])?;
            link.tick()?;
            Ok(m.finish(outcome, &plan, half, &link))
        })();
        r.or_else(|e| link_outcome(e, Some(&link)))
    }
}

/// The planned action of `p`, once `p` is checked against it.
fn checked(p: &ClearParams) -> Result<Plan, SkillError> {
    let plan: Plan = parse_param("action", &p.action)?;
    if p.region != plan.region {
        return Err(SkillError::msg(format!(
            "the action opens region {}, not region {}: pass the planner's `region` with its `action`",
            plan.region, p.region
        )));
    }
    if p.grasp.len() != 2 {
        return Err(SkillError::msg("`grasp` holds the two grasp points"));
    }
    if !(p.threshold > 1.0 && p.check_every > 0.0 && p.stall_after > 0.0) {
        return Err(SkillError::msg(
            "threshold must exceed 1, check_every and stall_after be positive",
        ));
    }
    Ok(plan)
}

/// What the manipulation starts from, once the robot is seen to hold the
/// planned object: the robot's map, the object's half extents, the
/// roadmap of the walls and the object's pose.
fn prepare(
    ctx: &Context,
    link: &RobotLink<'_>,
    robot: &str,
    plan: &Plan,
) -> Result<(WorldMap, (f64, f64), Roadmap, Pose), LinkError> {
    if link.state().grasped.as_deref() != Some(plan.object.as_str()) {
        return Err(LinkError::Failed(format!(
            "Clear needs `{}` grasped; the robot holds {:?}",
            plan.object,
            link.state().grasped
        )));
    }
    let wm = world_map(ctx, robot)?;
    let half = half_of(&wm, &plan.object).map_err(LinkError::Failed)?;
    let map0 = current_map(link, &wm);
    let rm = Roadmap::build(&map0, &Settings::default());
    let Some(start) = object_pose(link, &plan.object) else {
        return Err(LinkError::Failed(format!("the robot does not see `{}`", plan.object)));
    };
    Ok((wm, half, rm, start))
}

/// A manipulation as `Clear` runs it: the controller, the checks' periods
/// and what it records.
struct Manipulating {
    wb: WholeBody,
    points: [(f64, f64); 2],
    dt: f64,
    /// The wrist force above which the motion is unexpected (N).
    limit: f64,
    /// Periods of the force filter's window.
    window: usize,
    /// Opening checks every this many periods.
    every: usize,
    /// The planner saw the way open at this period (an opening may last
    /// only as long as the table sweeps past a gap).
    opens_k: usize,
    /// Periods without motion that make a stall.
    stall_n: usize,
    /// Periods of the pause after an unexpected force.
    pause_n: usize,
    recent: [VecDeque<(f64, f64)>; 2],
    poses: Vec<(f64, f64, f64)>,
    wrenches: Vec<Vec<Wrench>>,
    totals: (f64, f64, f64),
    max_force: f64,
    /// The object's poses as the controller commanded them.
    commanded: Vec<Pose>,
}

impl Manipulating {
    fn new(p: &ClearParams, plan: &Plan, link: &RobotLink<'_>, start: Pose) -> Self {
        let points = [p.grasp[0], p.grasp[1]];
        let info = link.info();
        let dt = info.period;
        let cfg = Config {
            max_v: info.base.max_v,
            max_w: info.base.max_w,
            ..Config::default()
        };
        let wb = WholeBody::new(base_pose(link), start, points.map(|(x, y)| Pose::new(x, y, 0.0)), cfg);
        let expected = plan.max_force.max(p.force_floor);
        Self {
            wb,
            points,
            dt,
            limit: p.threshold * expected,
            window: ((p.filter / dt).round() as usize).max(1),
            every: ((p.check_every / dt).round() as usize).max(1),
            opens_k: (plan.opens_at / dt).round() as usize,
            stall_n: ((p.stall_after / dt).round() as usize).max(1),
            pause_n: ((PAUSE / dt).round() as usize).max(1),
            recent: [VecDeque::new(), VecDeque::new()],
            poses: vec![(start.x, start.y, start.theta)],
            wrenches: Vec::new(),
            totals: (0.0, 0.0, 0.0),
            max_force: 0.0,
            commanded: vec![start],
        }
    }

    /// Runs the plan's twists period by period until the way opens, the
    /// plan's time is up, the object stalls, or an unexpected force has
    /// paused the grippers for [`PAUSE`]; returns which.
    fn drive(
        &mut self,
        ctx: &Context,
        link: &mut RobotLink<'_>,
        p: &ClearParams,
        plan: &Plan,
        wm: &WorldMap,
        rm: &Roadmap,
    ) -> Result<&'static str, LinkError> {
        let dt = self.dt;
        let mut k = 0usize;
        // After an unexpected force the subtask pauses: the grippers
        // hold still for `PAUSE` while the recording goes on, so the
        // learner sees how the object answers the force.
        let mut paused_at: Option<usize> = None;
        loop {
            link.hold_while_paused()?;
            let t = k as f64 * dt;
            if let Some(at) = paused_at {
                if k >= at + self.pause_n {
                    return Ok("unexpected_force");
                }
            } else if t > plan.duration {
                return Ok("timeout");
            }
            let ov = if paused_at.is_some() {
                [0.0; 3]
            } else {
                plan.twist_at(t + dt)
            };
            let cmd = self.wb.step(ov, dt);
            link.twist(cmd.v, cmd.w)?;
            link.grippers(cmd.left, cmd.right)?;
            link.tick()?;
            k += 1;
            self.wb.base = base_pose(link);
            self.commanded.push(self.wb.object);
            let Some(o) = object_pose(link, &plan.object) else {
                return Err(LinkError::Failed(format!("lost sight of `{}`", plan.object)));
            };
            self.record(link, o);
            if paused_at.is_some() {
                continue;
            }
            if self.max_force > self.limit {
                paused_at = Some(k);
                continue;
            }
            if (k.is_multiple_of(self.every) || (p.check_at_opening && k == self.opens_k))
                && self.opened(ctx, link, wm, rm, plan, o, t)
            {
                return Ok("opened");
            }
            if self.stalled(k) {
                return Ok("stalled");
            }
        }
    }

    /// Records the period just run: the object's pose `o`, the wrenches at
    /// the grasp points (world frame turned into the object's), the
    /// totals, and the largest filtered wrist force.
    fn record(&mut self, link: &RobotLink<'_>, o: Pose) {
        self.poses.push((o.x, o.y, o.theta));
        let st = link.state();
        let (c, s) = (o.theta.cos(), o.theta.sin());
        let mut w = Vec::new();
        let (mut f_sum, mut tau) = (0.0, 0.0);
        for (i, r) in st.wrist.iter().take(2).enumerate() {
            let (px, py) = self.points[i];
            w.push(Wrench {
                px,
                py,
                fx: c * r.fx - s * r.fy,
                fy: s * r.fx + c * r.fy,
            });
            f_sum += r.fx.hypot(r.fy);
            tau += px * r.fy - py * r.fx;
            let recent = &mut self.recent[i];
            recent.push_back((r.fx, r.fy));
            if recent.len() > self.window {
                recent.pop_front();
            }
            let n = recent.len() as f64;
            let (mx, my) = recent.iter().fold((0.0, 0.0), |a, f| (a.0 + f.0 / n, a.1 + f.1 / n));
            self.max_force = self.max_force.max(mx.hypot(my));
        }
        let dt = self.dt;
        self.totals.0 += dt;
        self.totals.1 += f_sum * dt;
        self.totals.2 += tau.abs() * dt;
        self.wrenches.push(w);
    }

    /// Whether the base reaches the plan's target with the tables where
    /// they are now; when not, the feedback of time `t` (object at `o`).
    #[allow(clippy::too_many_arguments)]
    fn opened(
        &self,
        ctx: &Context,
        link: &RobotLink<'_>,
        wm: &WorldMap,
        rm: &Roadmap,
        plan: &Plan,
        o: Pose,
        t: f64,
    ) -> bool {
        let map = current_map(link, wm);
        let free = rm.free(&map.rects());
        let b = base_pose(link);
        if rm.connected(&free, (b.x, b.y), plan.target) {
            return true;
        }
        ctx.feedback(&ClearFeedback {
            base: [r3(b.x), r3(b.y), r3(b.theta)],
            limit: r3(self.limit),
            max_force: r3(self.max_force),
            object: [r3(o.x), r3(o.y), r3(o.theta)],
            t: r3(t),
        });
        false
    }

    /// Whether, `k` periods in, the object moved less than 1 cm over the
    /// stall window while the plan moved it more than 5 cm.
    fn stalled(&self, k: usize) -> bool {
        if k <= self.stall_n {
            return false;
        }
        let (a, b) = (self.poses[k - self.stall_n], self.poses[k]);
        let moved = (b.0 - a.0).hypot(b.1 - a.1) + 0.5 * (b.2 - a.2).abs();
        let (ca, cb) = (self.commanded[k - self.stall_n], self.commanded[k]);
        let asked = (cb.x - ca.x).hypot(cb.y - ca.y) + 0.5 * (cb.theta - ca.theta).abs();
        moved < 0.01 && asked > 0.05
    }

    /// The skill's outcome for how the manipulation ended: the observed
    /// reward, the recording for `UpdateModel` and the message.
    fn finish(
        self,
        outcome: &'static str,
        plan: &Plan,
        half: (f64, f64),
        link: &RobotLink<'_>,
    ) -> Outcome<ClearResult> {
        let params = RewardParams::default();
        let opened = outcome == "opened";
        // A probe that opened the way: the same ending, told apart so the
        // mission can learn from its recording (see `Plan::probe`).
        let outcome = if opened && plan.probe { "probed" } else { outcome };
        let totals = self.totals;
        let observed = manipulation_reward(&params, totals) + if opened { params.gamma * plan.value } else { 0.0 };
        let recording = Recording {
            half,
            dt: self.dt,
            poses: self.poses,
            wrenches: self.wrenches,
        };
        let msg = format!(
            "{} {} for {:.2} s: largest force {:.1} N (expected {:.1}, limit {:.1}); observed reward {:.2} (expected {:.2})",
            plan.kind.name(),
            plan.object,
            totals.0,
            self.max_force,
            plan.max_force,
            self.limit,
            observed,
            plan.q
        );
        Outcome::new(outcome)
            .with_results(ClearResult {
                recording: serde_json::to_value(&recording).unwrap_or_default(),
                observed_reward: (observed * 100.0).round() / 100.0,
                totals: (r3(totals.0), r3(totals.1), r3(totals.2)),
                max_force: r3(self.max_force),
                expected_max_force: r3(plan.max_force),
                object: plan.object.clone(),
                kind: plan.kind.name().to_string(),
                t: r3(link.state().t),
            })
            .with_message(msg)
    }
}
