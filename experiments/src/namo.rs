//! Reading a NAMO run back from its journal: the statistics of Fig. 7 and
//! the key frames of Fig. 6.

use std::collections::HashMap;

use namo::regions::{CLEARANCE, Map, Regions, Settings};
use robot_interface::Pose;
use serde_json::Value;
use sim::physics::WorldSpec;
use sim::render::{NamoFrame, PlanSketch, Track};

/// One executed NAMO action.
#[derive(Debug, Clone, PartialEq)]
pub struct ActionRow {
    /// The object.
    pub object: String,
    /// Push, pull, slide or rotate.
    pub kind: String,
    /// The planner's expected Q-value.
    pub expected: f64,
    /// The reward observed (eq. 3 on the measured totals, plus the region's
    /// value when it opened).
    pub observed: f64,
    /// How `Clear` ended.
    pub outcome: String,
}

/// A NAMO run as Fig. 7 counts it.
#[derive(Debug, Clone, Default)]
pub struct NamoRun {
    /// The mission's outcome.
    pub outcome: String,
    /// True when it ended with success.
    pub success: bool,
    /// `NamoPlan` runs.
    pub planner_runs: u32,
    /// Runs that searched manipulations: Fig. 7's "calls to NAMO planner".
    pub planner_calls: u32,
    /// `UpdateModel` runs, with the object and the class learned.
    pub updates: Vec<(String, String)>,
    /// The actions executed.
    pub actions: Vec<ActionRow>,
    /// Wall time spent planning (s).
    pub planning_time: f64,
    /// Wall time of the run (s).
    pub wall_time: f64,
    /// Robot time at the goal (s).
    pub robot_time: f64,
}

impl NamoRun {
    /// Actions as `object kind` strings.
    pub fn action_names(&self) -> Vec<String> {
        self.actions
            .iter()
            .map(|a| format!("{} {}", a.object, a.kind))
            .collect()
    }
}

fn num(v: Option<&Value>) -> f64 {
    v.and_then(Value::as_f64).unwrap_or(f64::NAN)
}

fn text(v: Option<&Value>) -> String {
    v.and_then(Value::as_str).unwrap_or_default().to_string()
}

/// Reads a journal (JSON Lines) into events.
pub fn read_journal(path: &std::path::Path) -> Result<Vec<Value>, String> {
    let s = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    s.lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty())
        .map(|(i, l)| serde_json::from_str(l).map_err(|e| format!("{}:{}: {e}", path.display(), i + 1)))
        .collect()
}

/// The last belief about `object` in a journal's `namo` store (the
/// prior's included).
pub fn last_belief<'a>(events: &'a [Value], object: &str) -> Option<&'a Value> {
    last_belief_where(events, object, |_| true)
}

fn last_belief_where<'a>(events: &'a [Value], object: &str, keep: impl Fn(&Value) -> bool) -> Option<&'a Value> {
    events
        .iter()
        .filter(|e| e["event"] == "blackboard_set" && e["key"] == "namo")
        .filter_map(|e| e["value"]["beliefs"].as_array())
        .flat_map(|bs| bs.iter().filter(|b| b["name"] == object))
        .rfind(|b| keep(b))
}

/// The learned joint `(wx, wy)` of `object` in a journal: its last belief
/// that has had a model update.
pub fn learned_joint(events: &[Value], object: &str) -> Option<(f64, f64)> {
    let b = last_belief_where(events, object, |b| b["updates"].as_u64().unwrap_or(0) > 0)?;
    Some((b["joint"]["wx"].as_f64()?, b["joint"]["wy"].as_f64()?))
}

/// The Fig. 7 statistics of a run of `missions/namo.yaml`.
pub fn analyse(events: &[Value]) -> NamoRun {
    let mut bb: HashMap<String, Value> = HashMap::new();
    let mut run = NamoRun::default();
    for e in events {
        match e["event"].as_str() {
            Some("blackboard_set") => {
                bb.insert(text(e.get("key")), e["value"].clone());
            }
            Some("state_exited") => match e["skill"].as_str() {
                Some("NamoPlan") => {
                    run.planner_runs += 1;
                    if num(bb.get("plan_searched")) > 0.0 {
                        run.planner_calls += 1;
                    }
                    run.planning_time += num(bb.get("planning_time"));
                }
                Some("Clear") => run.actions.push(ActionRow {
                    object: text(bb.get("object")),
                    kind: text(bb.get("kind")),
                    expected: num(bb.get("expected")),
                    observed: num(bb.get("observed_reward")),
                    outcome: text(e.get("outcome")),
                }),
                Some("UpdateModel") => run.updates.push((text(bb.get("object")), text(e.get("outcome")))),
                _ => {}
            },
            Some("mission_finished") => {
                run.outcome = text(e.get("outcome"));
                run.success = e["success"].as_bool().unwrap_or(false);
                run.wall_time = num(e.get("elapsed"));
                run.robot_time = num(bb.get("robot_time"));
            }
            _ => {}
        }
    }
    run
}

/// What the paper reports for one experiment (Fig. 7).
#[derive(Debug, Clone)]
pub struct Paper {
    /// Overall runtime.
    pub runtime: &'static str,
    /// Overall planning time.
    pub planning: &'static str,
    /// Calls to the NAMO planner.
    pub calls: u32,
    /// Calls to UpdateModel.
    pub updates: u32,
    /// The actions.
    pub actions: &'static str,
    /// Expected action rewards.
    pub expected: &'static str,
    /// Observed action rewards.
    pub observed: &'static str,
}

/// Fig. 7 of the paper, by experiment.
pub const PAPER: [Paper; 3] = [
    Paper {
        runtime: "7m 46s",
        planning: "0m 52s",
        calls: 2,
        updates: 2,
        actions: "square push, rectangular pull, rectangular rotate",
        expected: "183.60, 175.12, 170.37",
        observed: "-17.10, -18.64, 180.74",
    },
    Paper {
        runtime: "3m 12s",
        planning: "0m 36s",
        calls: 1,
        updates: 0,
        actions: "square pull",
        expected: "173.22",
        observed: "177.15",
    },
    Paper {
        runtime: "4m 48s",
        planning: "0m 37s",
        calls: 1,
        updates: 1,
        actions: "square push, rectangular pull",
        expected: "173.22, 172.88",
        observed: "-17.48, 176.56",
    },
];

fn minutes(s: f64) -> String {
    let s = s.max(0.0);
    format!("{}m {:04.1}s", (s / 60.0).floor(), s % 60.0)
}

fn list(v: impl Iterator<Item = f64>) -> String {
    v.map(|x| format!("{x:.2}")).collect::<Vec<_>>().join(", ")
}

/// Fig. 7 as a text table: each experiment, this simulator against the
/// paper's robot.
pub fn fig7_table(runs: &[(String, NamoRun)]) -> String {
    let mut out = String::new();
    for (i, (name, r)) in runs.iter().enumerate() {
        // The paper's column for the three experiments as shipped.
        let paper = ["namo-exp1", "namo-exp2", "namo-exp3"]
            .iter()
            .position(|n| n == name)
            .and_then(|k| PAPER.get(k));
        let row = |out: &mut String, what: &str, ours: String, theirs: &str| {
            out.push_str(&format!("  {what:<28} {ours:<46} {theirs}\n"));
        };
        out.push_str(&format!(
            "{:<30} {:<46} {}\n",
            format!("{}. {name}", i + 1),
            "this simulator",
            if paper.is_some() { "paper" } else { "" }
        ));
        row(
            &mut out,
            "goal reached",
            if r.success {
                "yes".into()
            } else {
                format!("no ({})", r.outcome)
            },
            if paper.is_some() { "yes" } else { "" },
        );
        row(
            &mut out,
            "overall runtime",
            format!(
                "{} robot time, {:.1} s wall (lockstep)",
                minutes(r.robot_time),
                r.wall_time
            ),
            paper.map_or("", |p| p.runtime),
        );
        row(
            &mut out,
            "overall planning time",
            format!("{:.2} s", r.planning_time),
            paper.map_or("", |p| p.planning),
        );
        row(
            &mut out,
            "calls to NAMO planner",
            format!(
                "{} ({} runs, cached decisions included)",
                r.planner_calls, r.planner_runs
            ),
            &paper.map_or(String::new(), |p| p.calls.to_string()),
        );
        row(
            &mut out,
            "calls to UpdateModel",
            format!(
                "{} {}",
                r.updates.len(),
                if r.updates.is_empty() {
                    String::new()
                } else {
                    format!(
                        "({})",
                        r.updates
                            .iter()
                            .map(|(o, c)| format!("{o}: {c}"))
                            .collect::<Vec<_>>()
                            .join(", ")
                    )
                }
            ),
            &paper.map_or(String::new(), |p| p.updates.to_string()),
        );
        row(
            &mut out,
            "actions",
            r.action_names().join(", "),
            paper.map_or("", |p| p.actions),
        );
        row(
            &mut out,
            "expected action rewards",
            list(r.actions.iter().map(|a| a.expected)),
            paper.map_or("", |p| p.expected),
        );
        row(
            &mut out,
            "observed action rewards",
            list(r.actions.iter().map(|a| a.observed)),
            paper.map_or("", |p| p.observed),
        );
        out.push('\n');
    }
    out
}

fn pose3(v: &Value) -> Option<Pose> {
    let a = v.as_array()?;
    Some(Pose {
        x: a.first()?.as_f64()?,
        y: a.get(1)?.as_f64()?,
        theta: a.get(2)?.as_f64()?,
    })
}

fn regions_of(spec: &WorldSpec, tables: &[(String, Pose, (f64, f64))]) -> Vec<Vec<(f64, f64)>> {
    // The map the skills plan on, with the tables where they are now.
    let objects = robot_interface::Objects {
        t: 0.0,
        objects: tables
            .iter()
            .map(|(name, pose, _)| robot_interface::ObjectState {
                name: name.clone(),
                pose: *pose,
                vx: 0.0,
                vy: 0.0,
                w: 0.0,
            })
            .collect(),
    };
    let map = Map::from_interface(&spec.map(), &objects, spec.base.radius + CLEARANCE);
    let r = Regions::build(&map, &Settings::default());
    r.regions
        .iter()
        .map(|reg| reg.nodes.iter().map(|&i| r.roadmap.nodes[i]).collect())
        .collect()
}

/// What the run looks like so far, for key frames.
struct Now<'a> {
    spec: &'a WorldSpec,
    tables: Vec<(String, Pose, (f64, f64))>,
    joints: Vec<(String, (f64, f64), String)>,
    robot: Pose,
    robot_track: Vec<(f64, f64)>,
    object_tracks: Vec<Track>,
    frames: Vec<NamoFrame>,
}

impl Now<'_> {
    /// Adds a frame of the present, lettered as in Fig. 6.
    fn snap(&mut self, caption: String, plan: Option<PlanSketch>) {
        let letter = char::from(b'a' + (self.frames.len() % 26) as u8);
        let mut tracks = vec![Track {
            label: "robot (executed)".into(),
            points: self.robot_track.clone(),
            colour: "#08519c".into(),
        }];
        tracks.extend(self.object_tracks.iter().cloned());
        self.frames.push(NamoFrame {
            title: format!("({letter}) {caption}"),
            tables: self.tables.clone(),
            joints: self.joints.clone(),
            robot: self.robot,
            regions: regions_of(self.spec, &self.tables),
            plan,
            tracks,
            goal: self.spec.goal,
        });
    }
}

/// The planned manipulation of action `a` (NamoPlan's result), to sketch.
fn sketch(a: &Value, tables: &[(String, Pose, (f64, f64))]) -> Option<PlanSketch> {
    let path = a["object_path"].as_array()?;
    Some(PlanSketch {
        half: tables
            .iter()
            .find(|t| t.0 == text(a.get("object")))
            .map_or((0.1, 0.1), |t| t.2),
        object: path
            .iter()
            .filter_map(|p| {
                Some(Pose {
                    x: p["x"].as_f64()?,
                    y: p["y"].as_f64()?,
                    theta: p["theta"].as_f64()?,
                })
            })
            .collect(),
        base: a["base_path"]
            .as_array()
            .map(|b| {
                b.iter()
                    .filter_map(|p| Some((p["x"].as_f64()?, p["y"].as_f64()?)))
                    .collect()
            })
            .unwrap_or_default(),
    })
}

/// The key frames of a run (Fig. 6): the start, each plan, the end of each
/// manipulation, each model update, and the end.
pub fn frames(spec: &WorldSpec, events: &[Value]) -> Vec<NamoFrame> {
    let mut now = Now {
        spec,
        tables: spec.boxes.iter().map(|b| (b.name.clone(), b.pose, b.half)).collect(),
        joints: Vec::new(),
        robot: spec.start,
        robot_track: vec![(spec.start.x, spec.start.y)],
        object_tracks: Vec::new(),
        frames: Vec::new(),
    };
    let mut bb: HashMap<String, Value> = HashMap::new();
    now.snap("start".into(), None);
    for e in events {
        match e["event"].as_str() {
            Some("blackboard_set") => {
                bb.insert(text(e.get("key")), e["value"].clone());
            }
            Some("skill_feedback") => {
                if let Some(p) = pose3(&e["data"]["base"]) {
                    now.robot = p;
                    now.robot_track.push((p.x, p.y));
                }
            }
            Some("state_exited") => match e["skill"].as_str() {
                Some("NamoPlan") if e["outcome"] == "planned" => {
                    let plan = sketch(&bb["action"], &now.tables);
                    now.snap(
                        format!(
                            "NAMO-MDP: {} {}, expected Q {:.2}",
                            text(bb.get("kind")),
                            text(bb.get("object")),
                            num(bb.get("expected"))
                        ),
                        plan,
                    );
                }
                Some("Clear") => {
                    let object = text(bb.get("object"));
                    if let Some(poses) = bb.get("data").and_then(|d| d["poses"].as_array()) {
                        if let Some(last) = poses.last().and_then(pose3)
                            && let Some(t) = now.tables.iter_mut().find(|t| t.0 == object)
                        {
                            t.1 = last;
                        }
                        now.object_tracks.push(Track {
                            label: "tables (executed)".into(),
                            points: poses
                                .iter()
                                .filter_map(|p| Some((p[0].as_f64()?, p[1].as_f64()?)))
                                .collect(),
                            colour: "#ff7f0e".into(),
                        });
                    }
                    now.snap(
                        format!(
                            "{} {}: {} (observed reward {:.2})",
                            text(bb.get("kind")),
                            object,
                            text(e.get("outcome")).replace('_', " "),
                            num(bb.get("observed_reward"))
                        ),
                        None,
                    );
                }
                Some("UpdateModel") => {
                    let object = text(bb.get("object"));
                    let class = text(e.get("outcome")).replace('_', " ");
                    if let Some(b) = bb
                        .get("namo")
                        .and_then(|s| s["beliefs"].as_array())
                        .and_then(|bs| bs.iter().find(|b| b["name"] == object.as_str()))
                    {
                        now.joints.retain(|j| j.0 != object);
                        now.joints.push((
                            object.clone(),
                            (num(b["joint"].get("wx")), num(b["joint"].get("wy"))),
                            class.clone(),
                        ));
                    }
                    now.snap(format!("learns: {object} is {class}"), None);
                }
                _ => {}
            },
            Some("mission_finished") => now.snap(text(e.get("outcome")).replace('_', " "), None),
            _ => {}
        }
    }
    now.frames
}
