//! The checked mission: what the executor runs, built from the raw file by
//! [`load_str`] / [`load_file`], which report every problem with its place.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::time::Duration;

use mission_sdk::ERROR_OUTCOME;
use mission_sdk::manifest::SkillManifest;
use petgraph::graph::{Graph, NodeIndex};
use petgraph::visit::Dfs;
use serde_json::Value;

use crate::model::diag::{Diagnostic, Pos, Report, did_you_mean, list};
use crate::model::raw::{RawConcurrent, RawMachine, RawMission, RawState, SValue, Spanned, SpannedMap, pos};
use crate::model::schema::{Checker, RefUse, as_reference, type_fits};

/// A state's machine: its state names, their indices, its outcomes.
type Siblings<'a> = (&'a Vec<String>, &'a HashMap<&'a str, usize>, &'a Vec<String>);

/// The state path's part of a skill's seed (`executor::seed_for`;
/// FNV-1a), computed once per state when the mission is loaded
/// ([`State::seed_key`]).
pub fn path_key(path: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in path.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    h
}

pub use crate::model::raw::Isolation;

/// The mission format version this runtime reads.
pub const FORMAT_VERSION: i64 = 1;

/// Outcome a state ends with when its `timeout` expires.
pub const TIMEOUT_OUTCOME: &str = "timeout";

/// What the loader knows of the world outside the file: skills' manifests,
/// by name, and the simulated worlds `simulator:` may name.
pub trait Catalog {
    /// The manifest of a skill.
    fn manifest(&self, name: &str) -> Option<&SkillManifest>;
    /// Every skill name.
    fn skill_names(&self) -> Vec<&str>;
    /// The worlds `simulator:` may name; `None` when not known (a build
    /// without the embedded simulator): the name is then not checked.
    fn worlds(&self) -> Option<&[String]> {
        None
    }
}

/// A checked mission.
#[derive(Debug, Clone)]
pub struct Mission {
    /// Mission name.
    pub name: String,
    /// Free text.
    pub description: Option<String>,
    /// World of the embedded simulator (`simulator:`), if any.
    pub simulator: Option<String>,
    /// Where its skills run (`isolation:`), when the file says.
    pub isolation: Option<Isolation>,
    /// The file it was read from.
    pub file: PathBuf,
    /// Initial blackboard values, in file order.
    pub blackboard: Vec<(String, Value)>,
    /// Outcomes of the mission that count as success.
    pub success: Vec<String>,
    /// The top-level machine.
    pub root: Machine,
    /// The machine tree of `root` ([`crate::model::tree`]) and its JSON, built on
    /// first use (every run's `mission_started` event carries it).
    structure: std::sync::OnceLock<(Value, std::sync::Arc<serde_json::value::RawValue>)>,
}

impl Mission {
    /// Where [`crate::model::tree`] keeps the machine tree, once built.
    pub(crate) fn tree_slot(&self) -> &std::sync::OnceLock<(Value, std::sync::Arc<serde_json::value::RawValue>)> {
        &self.structure
    }
}

/// A state machine.
#[derive(Debug, Clone)]
pub struct Machine {
    /// Full path of the machine (the mission name, or the owning state's path).
    pub path: String,
    /// Index of the initial state.
    pub initial: usize,
    /// The states.
    pub states: Vec<State>,
    /// Outcomes the machine can end with.
    pub outcomes: Vec<String>,
}

/// A state.
#[derive(Debug, Clone)]
pub struct State {
    /// Name within its machine.
    pub name: String,
    /// Full path, e.g. `namo/clear_obstacle/Clear`.
    pub path: std::sync::Arc<str>,
    /// The path's share of its skill's seed
    /// ([`path_key`]), computed at load.
    pub seed_key: u64,
    /// Free text.
    pub description: Option<String>,
    /// What it runs.
    pub body: Body,
    /// Outcome -> where to go.
    pub transitions: Vec<(String, Target)>,
    /// Halt and end with `timeout` after this long.
    pub timeout: Option<Duration>,
    /// Retry policy.
    pub retry: Retry,
    /// Every outcome the state can end with (for graphs and checks).
    pub outcomes: Vec<String>,
    /// False when the outcomes are not known (a skill that is not loaded,
    /// or loading without a catalog): they are then not checked.
    pub outcomes_known: bool,
}

impl State {
    /// Where `outcome` leads, if anywhere.
    pub fn target(&self, outcome: &str) -> Option<&Target> {
        self.transitions.iter().find(|(o, _)| o == outcome).map(|(_, t)| t)
    }
}

/// What a state runs.
#[derive(Debug, Clone)]
pub enum Body {
    /// A skill from a plugin.
    Skill(SkillCall),
    /// A nested machine.
    Machine(Machine),
    /// Branches run together.
    Concurrent(Concurrent),
}

/// A skill invocation.
#[derive(Debug, Clone)]
pub struct SkillCall {
    /// Skill name.
    pub skill: String,
    /// Parameters (may read the blackboard).
    pub params: Param,
    /// Skill result -> blackboard entry.
    pub results: Vec<(String, String)>,
    /// The parameters as JSON when they read no blackboard entry (encoded
    /// once, at load).
    pub constant_json: Option<Vec<u8>>,
}

/// A parameter value: literal, blackboard reference, or a structure of them.
#[derive(Debug, Clone, PartialEq)]
pub enum Param {
    /// A fixed value.
    Lit(Value),
    /// `$name` or `$name.field.sub`: read from the blackboard when the state starts.
    Ref(String),
    /// A list containing references.
    List(Vec<Param>),
    /// A mapping containing references.
    Obj(Vec<(String, Param)>),
}

impl Param {
    /// True when no reference occurs inside.
    pub fn is_constant(&self) -> bool {
        match self {
            Param::Lit(_) => true,
            Param::Ref(_) => false,
            Param::List(v) => v.iter().all(Param::is_constant),
            Param::Obj(v) => v.iter().all(|(_, p)| p.is_constant()),
        }
    }

    /// Resolves references with `lookup`; `Err(name)` names a missing entry.
    pub fn resolve(&self, lookup: &dyn Fn(&str) -> Option<Value>) -> Result<Value, String> {
        Ok(match self {
            Param::Lit(v) => v.clone(),
            Param::Ref(r) => {
                let mut parts = r.split('.');
                let head = parts.next().unwrap_or(r);
                let mut v = lookup(head).ok_or_else(|| head.to_owned())?;
                for p in parts {
                    v = v.get(p).cloned().ok_or_else(|| r.clone())?;
                }
                v
            }
            Param::List(items) => Value::Array(items.iter().map(|p| p.resolve(lookup)).collect::<Result<_, _>>()?),
            Param::Obj(fields) => Value::Object(
                fields
                    .iter()
                    .map(|(k, p)| Ok((k.clone(), p.resolve(lookup)?)))
                    .collect::<Result<_, String>>()?,
            ),
        })
    }
}

/// How a concurrent state decides its outcome.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// The first branch to end decides; the others are halted.
    First,
    /// Every branch runs to its end; `outcome_map` decides.
    All,
}

/// Branches run together.
#[derive(Debug, Clone)]
pub struct Concurrent {
    /// Decision rule.
    pub mode: Mode,
    /// The branches (states without transitions).
    pub branches: Vec<State>,
    /// `all` mode: outcome -> (branch index, required outcome) conditions.
    pub outcome_map: Vec<(String, Vec<(usize, String)>)>,
    /// `all` mode: outcome when no entry of `outcome_map` holds.
    pub otherwise: Option<String>,
}

/// Where a transition leads.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Target {
    /// A sibling state, by index.
    State(usize),
    /// An outcome of the enclosing machine.
    Exit(String),
}

/// Retry policy.
#[derive(Debug, Clone, Default)]
pub struct Retry {
    /// Extra attempts after the first.
    pub attempts: u32,
    /// Outcomes that cause a retry.
    pub on: Vec<String>,
}

/// A loaded mission and the warnings found while checking it.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The mission.
    pub mission: Mission,
    /// Warnings (no errors).
    pub warnings: Report,
}

/// Reads and checks a mission file.
pub fn load_file(path: &Path, catalog: Option<&dyn Catalog>) -> Result<Loaded, Report> {
    match std::fs::read(path) {
        Ok(bytes) => match String::from_utf8(bytes) {
            Ok(text) => load_str(path, &text, catalog),
            Err(e) => Err(single(path, String::new(), format!("the file is not UTF-8 text ({e})"))),
        },
        Err(e) => Err(single(
            path,
            String::new(),
            format!("cannot read the mission file: {e}"),
        )),
    }
}

fn single(path: &Path, source: String, message: String) -> Report {
    Report {
        file: path.to_owned(),
        source,
        diagnostics: vec![Diagnostic::error(Pos::START, "", message)],
    }
}

/// Checks a mission given as text. `file` names it in diagnostics. Without a
/// catalog, skills are not checked (structure only, as for `mission graph`).
pub fn load_str(file: &Path, text: &str, catalog: Option<&dyn Catalog>) -> Result<Loaded, Report> {
    let raw: RawMission = match crate::model::yaml::parse(text).and_then(|t| crate::model::yaml::from_node(&t)) {
        Ok(r) => r,
        Err(e) => {
            let p = e.pos.unwrap_or(Pos::START);
            let msg = e.message;
            let path = yaml_path_at(text, p.line);
            let mut d = Diagnostic::error(p, path, msg.clone());
            if msg.contains("missing field") {
                d = d.with_help("add the missing key (see docs/mission-format.md)");
            } else if msg.contains("unknown field") {
                d = d.with_help("remove or rename this key; unknown keys are errors so typos do not go unnoticed");
            }
            return Err(Report {
                file: file.to_owned(),
                source: text.to_owned(),
                diagnostics: vec![d],
            });
        }
    };
    let mut b = Builder {
        catalog,
        diags: Vec::new(),
        provided: BTreeMap::new(),
        refs: Vec::new(),
    };
    let mission = b.mission(file, raw);
    b.check_refs();
    let mut diags = b.diags;
    diags.sort_by_key(|d| (d.pos.line, d.pos.col));
    let report = Report {
        file: file.to_owned(),
        source: text.to_owned(),
        diagnostics: diags,
    };
    if report.has_errors() {
        Err(report)
    } else {
        Ok(Loaded {
            mission,
            warnings: report,
        })
    }
}

/// Best-effort YAML path of a line, from indentation (for parse errors,
/// where there is no tree yet).
fn yaml_path_at(text: &str, line: u32) -> String {
    let lines: Vec<&str> = text.lines().collect();
    let Some(start) = (line as usize).checked_sub(1).filter(|i| *i < lines.len()) else {
        return String::new();
    };
    let indent = |l: &str| l.len() - l.trim_start().len();
    let key = |l: &str| {
        let t = l.trim_start().trim_start_matches("- ");
        t.split_once(':')
            .map(|(k, _)| k.trim().to_owned())
            .filter(|k| !k.is_empty() && !k.contains(' '))
    };
    let mut parts = Vec::new();
    let mut cur = indent(lines[start]);
    if let Some(k) = key(lines[start]) {
        parts.push(k);
    }
    for l in lines[..start].iter().rev() {
        if l.trim().is_empty() || l.trim_start().starts_with('#') {
            continue;
        }
        let i = indent(l);
        if i < cur {
            if let Some(k) = key(l) {
                parts.push(k);
            }
            cur = i;
            if i == 0 {
                break;
            }
        }
    }
    parts.reverse();
    parts.join(".")
}

/// Where a blackboard entry's value comes from.
#[derive(Debug, Clone)]
enum Provider {
    /// An initial value.
    Initial(Value),
    /// A skill result with this schema (`None`: unconstrained).
    Result(Option<Value>),
}

struct Builder<'c> {
    catalog: Option<&'c dyn Catalog>,
    diags: Vec<Diagnostic>,
    provided: BTreeMap<String, Vec<Provider>>,
    refs: Vec<RefUse>,
}

fn names(v: &Spanned<Vec<Spanned<String>>>) -> Vec<String> {
    v.value.iter().map(|s| s.value.clone()).collect()
}

impl Builder<'_> {
    fn err(&mut self, pos: Pos, path: &str, msg: impl Into<String>) -> &mut Diagnostic {
        self.diags.push(Diagnostic::error(pos, path, msg));
        self.diags.last_mut().expect("just pushed")
    }

    fn mission(&mut self, file: &Path, raw: RawMission) -> Mission {
        if raw.version.value != FORMAT_VERSION {
            self.err(
                pos(&raw.version),
                "version",
                format!("unsupported mission format version {}", raw.version.value),
            )
            .help = Some(format!("this runtime reads version {FORMAT_VERSION}"));
        }
        let name = raw.name.value.clone();
        if !valid_name(&name) {
            self.err(pos(&raw.name), "name", format!("invalid mission name `{name}`"))
                .help = Some("use letters, digits, `_` and `-`, starting with a letter".to_owned());
        }
        if let Some(w) = &raw.simulator
            && let Some(names) = self.catalog.and_then(|c| c.worlds())
            && !names.contains(&w.value)
        {
            let names: Vec<&str> = names.iter().map(String::as_str).collect();
            let d = self.err(pos(w), "simulator", format!("unknown simulator world `{}`", w.value));
            d.help = Some(match crate::model::diag::did_you_mean(&w.value, names.iter().copied()) {
                Some(s) => format!("did you mean `{s}`? known worlds: {}", names.join(", ")),
                None => format!("known worlds: {}", names.join(", ")),
            });
        }
        let mut blackboard = Vec::new();
        for (k, v) in &raw.blackboard.0 {
            if !valid_name(&k.value) {
                self.err(
                    pos(k),
                    &format!("blackboard.{}", k.value),
                    format!("invalid blackboard key `{}`", k.value),
                )
                .help = Some("use letters, digits and `_`, starting with a letter or `_`".to_owned());
            }
            let value = v.value.to_json();
            self.provided
                .entry(k.value.clone())
                .or_default()
                .push(Provider::Initial(value.clone()));
            blackboard.push((k.value.clone(), value));
        }
        let outcomes = names(&raw.outcomes);
        let success = names(&raw.success);
        for s in &raw.success.value {
            if !outcomes.contains(&s.value) {
                self.err(
                    pos(s),
                    "success",
                    format!("`{}` is not an outcome of the mission", s.value),
                )
                .help = Some(format!("the mission's outcomes are {}", list(&outcomes)));
            }
        }
        if success.is_empty() {
            self.err(pos(&raw.success), "success", "no outcome counts as success")
                .help =
                Some("list the outcomes that mean the mission succeeded, e.g. `success: [succeeded]`".to_owned());
        }
        let root = self.machine(&name, "", &raw.outcomes, &raw.initial, &raw.states);
        Mission {
            name,
            description: raw.description,
            simulator: raw.simulator.as_ref().map(|s| s.value.clone()),
            isolation: raw.isolation.as_ref().map(|s| s.value),
            file: file.to_owned(),
            blackboard,
            success,
            root,
            structure: std::sync::OnceLock::new(),
        }
    }

    /// Builds a machine. `ypath` is the YAML path of the mapping holding
    /// `outcomes`/`initial`/`states` ("" at top level).
    fn machine(
        &mut self,
        path: &str,
        ypath: &str,
        outcomes: &Spanned<Vec<Spanned<String>>>,
        initial: &Spanned<String>,
        states: &Spanned<SpannedMap<Spanned<RawState>>>,
    ) -> Machine {
        let yp = |k: &str| {
            if ypath.is_empty() {
                k.to_owned()
            } else {
                format!("{ypath}.{k}")
            }
        };
        let outs = names(outcomes);
        if outs.is_empty() {
            self.err(pos(outcomes), &yp("outcomes"), "a machine needs at least one outcome");
        }
        let mut seen = BTreeSet::new();
        for o in &outcomes.value {
            if !seen.insert(o.value.clone()) {
                self.err(
                    pos(o),
                    &yp("outcomes"),
                    format!("outcome `{}` is listed twice", o.value),
                );
            }
            if !valid_name(&o.value) {
                self.err(pos(o), &yp("outcomes"), format!("invalid outcome name `{}`", o.value));
            }
        }
        let state_names: Vec<String> = states.value.keys().map(str::to_owned).collect();
        // Names to indices, the first of a name winning: transitions are
        // resolved through it, so loading stays linear in the states.
        let mut index: HashMap<&str, usize> = HashMap::with_capacity(state_names.len());
        for (i, n) in state_names.iter().enumerate() {
            index.entry(n.as_str()).or_insert(i);
        }
        for o in &outcomes.value {
            if index.contains_key(o.value.as_str()) {
                self.err(
                    pos(o),
                    &yp("outcomes"),
                    format!("`{}` is both a state and an outcome of this machine", o.value),
                )
                .help = Some("rename one of them so transitions are unambiguous".to_owned());
            }
        }
        if states.value.0.is_empty() {
            self.err(pos(states), &yp("states"), "a machine needs at least one state");
        }
        let initial_idx = match index.get(initial.value.as_str()) {
            Some(&i) => i,
            None => {
                let d = self.err(
                    pos(initial),
                    &yp("initial"),
                    format!("initial state `{}` does not exist", initial.value),
                );
                d.help = Some(
                    match did_you_mean(&initial.value, state_names.iter().map(String::as_str)) {
                        Some(m) => format!("did you mean `{m}`?"),
                        None => format!("states of this machine: {}", list(&state_names)),
                    },
                );
                0
            }
        };
        let mut built = Vec::new();
        let states_yp = yp("states");
        for (k, st) in &states.value.0 {
            let sp = format!("{states_yp}.{}", k.value);
            let state = self.state(path, &sp, k, st, Some((&state_names, &index, &outs)));
            built.push(state);
        }
        // Reachability over transitions, from the initial state (node `i`
        // of the graph is state `i`: no hashing).
        if !built.is_empty() {
            let mut g = Graph::<(), ()>::with_capacity(built.len(), built.len());
            for _ in &built {
                g.add_node(());
            }
            for (i, s) in built.iter().enumerate() {
                for (_, t) in &s.transitions {
                    if let Target::State(j) = t {
                        g.add_edge(NodeIndex::new(i), NodeIndex::new(*j), ());
                    }
                }
            }
            let mut dfs = Dfs::new(&g, NodeIndex::new(initial_idx));
            while dfs.next(&g).is_some() {}
            for (i, (k, _)) in states.value.0.iter().enumerate() {
                if !dfs.discovered.contains(i) {
                    self.err(
                        pos(k),
                        &format!("{states_yp}.{}", k.value),
                        format!(
                            "state `{}` can never be reached from the initial state `{}`",
                            k.value, initial.value
                        ),
                    )
                    .help = Some("add a transition to it, or remove it".to_owned());
                }
            }
        }
        // An outcome no transition leads to is dead weight for the parent,
        // which must still handle it: say so.
        for o in &outcomes.value {
            let reached = built.iter().any(|s| {
                s.transitions
                    .iter()
                    .any(|(_, t)| matches!(t, Target::Exit(e) if *e == o.value))
            });
            if !reached && !built.is_empty() {
                self.diags.push(
                    Diagnostic::warning(
                        pos(o),
                        yp("outcomes"),
                        format!("no transition ends this machine with `{}`", o.value),
                    )
                    .with_help("remove the outcome, or add a transition that leads to it"),
                );
            }
        }
        Machine {
            path: path.to_owned(),
            initial: initial_idx,
            states: built,
            outcomes: outs,
        }
    }

    /// Builds a state. `siblings` is its machine's states and outcomes for
    /// a state in a machine, `None` for a branch of a concurrent state.
    fn state(
        &mut self,
        parent: &str,
        ypath: &str,
        key: &Spanned<String>,
        st: &Spanned<RawState>,
        siblings: Option<Siblings<'_>>,
    ) -> State {
        let name = key.value.clone();
        let path = format!("{parent}/{name}");
        if !valid_name(&name) {
            self.err(pos(key), ypath, format!("invalid state name `{name}`")).help =
                Some("use letters, digits, `_` and `-`, starting with a letter".to_owned());
        }
        let raw = &st.value;
        let kinds = [raw.skill.is_some(), raw.machine.is_some(), raw.concurrent.is_some()];
        let n_kinds = kinds.iter().filter(|k| **k).count();
        if n_kinds != 1 {
            let msg = if n_kinds == 0 {
                format!("state `{name}` runs nothing")
            } else {
                format!("state `{name}` has more than one of `skill`, `machine`, `concurrent`")
            };
            self.err(pos(key), ypath, msg).help =
                Some("give each state exactly one of `skill`, `machine` or `concurrent`".to_owned());
        }
        if raw.skill.is_none() {
            if let Some(p) = &raw.params {
                self.err(
                    pos(p),
                    &format!("{ypath}.params"),
                    "`params` only applies to a state that runs a skill",
                );
            }
            if let Some(r) = &raw.results {
                self.err(
                    pos(r),
                    &format!("{ypath}.results"),
                    "`results` only applies to a state that runs a skill",
                );
            }
        }
        let mut outcomes: Vec<String>;
        // False when a skill is unknown (or not checked): its outcomes are
        // then unknown too, and transitions are not checked against them.
        let mut known = true;
        let body = if let Some(skill) = &raw.skill {
            let (call, outs) = self.skill_call(ypath, skill, raw);
            known = outs.is_some();
            outcomes = outs.unwrap_or_default();
            Body::Skill(call)
        } else if let Some(m) = &raw.machine {
            let mm = self.nested(&path, &format!("{ypath}.machine"), m);
            outcomes = mm.outcomes.clone();
            Body::Machine(mm)
        } else if let Some(c) = &raw.concurrent {
            let (cc, outs) = self.concurrent(&path, &format!("{ypath}.concurrent"), c);
            known = cc.branches.iter().all(|b| b.outcomes_known);
            outcomes = outs;
            Body::Concurrent(cc)
        } else {
            outcomes = Vec::new();
            Body::Machine(Machine {
                path: path.clone(),
                initial: 0,
                states: Vec::new(),
                outcomes: Vec::new(),
            })
        };
        let timeout = raw.timeout.as_ref().and_then(|t| {
            if t.value.is_finite() && t.value > 0.0 && t.value < 1e9 {
                Some(Duration::from_secs_f64(t.value))
            } else {
                self.err(
                    pos(t),
                    &format!("{ypath}.timeout"),
                    format!("timeout must be a positive number of seconds, got {}", t.value),
                );
                None
            }
        });
        if !outcomes.iter().any(|o| o == ERROR_OUTCOME) {
            outcomes.push(ERROR_OUTCOME.to_owned());
        }
        if timeout.is_some() && !outcomes.iter().any(|o| o == TIMEOUT_OUTCOME) {
            outcomes.push(TIMEOUT_OUTCOME.to_owned());
        }
        let retry = match &raw.retry {
            None => Retry::default(),
            Some(r) => self.retry(&format!("{ypath}.retry"), &name, r, &outcomes, known),
        };
        let mut transitions = Vec::new();
        match (siblings, &raw.transitions) {
            (None, Some(t)) => {
                self.err(
                    pos(t),
                    &format!("{ypath}.transitions"),
                    "a concurrent branch has no transitions",
                )
                .help = Some("the concurrent state's own transitions decide what happens next".to_owned());
            }
            (None, None) => {}
            (Some((states, index, machine_outcomes)), t) => {
                let empty = SpannedMap::default();
                let tmap = t.as_ref().map_or(&empty, |t| &t.value);
                for (o, target) in &tmap.0 {
                    let tp = || format!("{ypath}.transitions.{}", o.value);
                    if known && !outcomes.contains(&o.value) {
                        self.err(
                            pos(o),
                            &tp(),
                            format!("state `{name}` never ends with outcome `{}`", o.value),
                        )
                        .help = Some(match did_you_mean(&o.value, outcomes.iter().map(String::as_str)) {
                            Some(m) => format!("did you mean `{m}`? it can end with {}", list(&outcomes)),
                            None => format!("it can end with {}", list(&outcomes)),
                        });
                        continue;
                    }
                    if let Some(&i) = index.get(target.value.as_str()) {
                        transitions.push((o.value.clone(), Target::State(i)));
                    } else if machine_outcomes.contains(&target.value) {
                        transitions.push((o.value.clone(), Target::Exit(target.value.clone())));
                    } else {
                        let cands = states.iter().chain(machine_outcomes.iter()).map(String::as_str);
                        self.err(
                            pos(target),
                            &tp(),
                            format!(
                                "transition to `{}`, which is neither a state nor an outcome of this machine",
                                target.value
                            ),
                        )
                        .help = Some(match did_you_mean(&target.value, cands) {
                            Some(m) => format!("did you mean `{m}`?"),
                            None => format!("states: {}; outcomes: {}", list(states), list(machine_outcomes)),
                        });
                    }
                }
                let tpos = t.as_ref().map_or(pos(key), pos);
                let missing: Vec<&String> = outcomes
                    .iter()
                    .filter(|o| *o != ERROR_OUTCOME && *o != TIMEOUT_OUTCOME && tmap.get(o).is_none())
                    .collect();
                if known && !missing.is_empty() {
                    let what = match &body {
                        Body::Skill(c) => format!("skill `{}`", c.skill),
                        Body::Machine(_) => "its machine".to_owned(),
                        Body::Concurrent(_) => "its branches".to_owned(),
                    };
                    self.err(
                        tpos,
                        &format!("{ypath}.transitions"),
                        format!(
                            "state `{name}` has no transition for {} ({what} can end with it)",
                            list(&missing)
                        ),
                    )
                    .help = Some(format!("add `{}: <state or outcome>` under `transitions`", missing[0]));
                }
            }
        }
        State {
            name,
            seed_key: path_key(&path),
            path: path.into(),
            description: raw.description.clone(),
            body,
            transitions,
            timeout,
            retry,
            outcomes,
            outcomes_known: known,
        }
    }

    /// `retry: N` or `retry: {attempts: N, on: [outcome, ...]}`.
    fn retry(&mut self, ypath: &str, state: &str, r: &Spanned<SValue>, outcomes: &[String], known: bool) -> Retry {
        let attempts = |this: &mut Self, node: &Spanned<SValue>| match node.value {
            SValue::Int(n) if (0..=1000).contains(&n) => n as u32,
            _ => {
                this.err(
                    pos(node),
                    ypath,
                    format!(
                        "retry attempts must be a whole number from 0 to 1000, found {}",
                        node.value.kind()
                    ),
                );
                0
            }
        };
        let mut retry = Retry {
            attempts: 0,
            on: vec![ERROR_OUTCOME.to_owned(), TIMEOUT_OUTCOME.to_owned()],
        };
        let SValue::Map(m) = &r.value else {
            if matches!(r.value, SValue::Int(_)) {
                retry.attempts = attempts(self, r);
            } else {
                self.err(
                    pos(r),
                    ypath,
                    "retry must be a number of attempts or {attempts: N, on: [outcome, ...]}",
                );
            }
            return retry;
        };
        match m.get("attempts") {
            Some(a) => retry.attempts = attempts(self, a),
            None => {
                self.err(pos(r), ypath, "missing key `attempts` in retry");
            }
        }
        for (k, v) in &m.0 {
            match k.value.as_str() {
                "attempts" => {}
                "on" => {
                    let SValue::Seq(items) = &v.value else {
                        self.err(pos(v), &format!("{ypath}.on"), "retry `on` must be a list of outcomes");
                        continue;
                    };
                    retry.on.clear();
                    for it in items {
                        match &it.value {
                            SValue::Str(o) if !known || outcomes.contains(o) => retry.on.push(o.clone()),
                            SValue::Str(o) => {
                                self.err(
                                    pos(it),
                                    &format!("{ypath}.on"),
                                    format!("state `{state}` never ends with `{o}`"),
                                )
                                .help = Some(format!("it can end with {}", list(outcomes)));
                            }
                            other => {
                                self.err(
                                    pos(it),
                                    &format!("{ypath}.on"),
                                    format!("expected an outcome name, found {}", other.kind()),
                                );
                            }
                        }
                    }
                }
                other => {
                    self.err(
                        pos(k),
                        &format!("{ypath}.{other}"),
                        format!("unknown key `{other}` in retry"),
                    )
                    .help = Some("retry takes `attempts` and `on`".to_owned());
                }
            }
        }
        retry
    }

    fn nested(&mut self, path: &str, ypath: &str, m: &Spanned<RawMachine>) -> Machine {
        let r = &m.value;
        self.machine(path, ypath, &r.outcomes, &r.initial, &r.states)
    }

    fn concurrent(&mut self, path: &str, ypath: &str, c: &Spanned<RawConcurrent>) -> (Concurrent, Vec<String>) {
        let r = &c.value;
        let mode = match r.mode.value.as_str() {
            "first" => Mode::First,
            "all" => Mode::All,
            other => {
                self.err(
                    pos(&r.mode),
                    &format!("{ypath}.mode"),
                    format!("unknown concurrency mode `{other}`"),
                )
                .help = Some(
                    "use `first` (first branch to end decides) or `all` (wait for all, `outcome_map` decides)"
                        .to_owned(),
                );
                Mode::All
            }
        };
        if r.branches.value.0.is_empty() {
            self.err(
                pos(&r.branches),
                &format!("{ypath}.branches"),
                "a concurrent state needs at least one branch",
            );
        }
        let mut branches = Vec::new();
        for (k, b) in &r.branches.value.0 {
            branches.push(self.state(path, &format!("{ypath}.branches.{}", k.value), k, b, None));
        }
        let mut outcome_map = Vec::new();
        let mut outcomes = Vec::new();
        match mode {
            Mode::First => {
                for b in &branches {
                    for o in &b.outcomes {
                        if !outcomes.contains(o) {
                            outcomes.push(o.clone());
                        }
                    }
                }
                if let Some(m) = &r.outcome_map {
                    self.err(
                        pos(m),
                        &format!("{ypath}.outcome_map"),
                        "`outcome_map` only applies to `mode: all`",
                    );
                }
                if let Some(o) = &r.otherwise {
                    self.err(
                        pos(o),
                        &format!("{ypath}.otherwise"),
                        "`otherwise` only applies to `mode: all`",
                    );
                }
            }
            Mode::All => {
                if let Some(m) = &r.outcome_map {
                    for (out, conds) in &m.value.0 {
                        let mp = format!("{ypath}.outcome_map.{}", out.value);
                        if !valid_name(&out.value) {
                            self.err(pos(out), &mp, format!("invalid outcome name `{}`", out.value));
                        }
                        let mut cs = Vec::new();
                        for (bname, bout) in &conds.value.0 {
                            match branches.iter().position(|b| b.name == bname.value) {
                                Some(i) => {
                                    if branches[i].outcomes_known && !branches[i].outcomes.contains(&bout.value) {
                                        self.err(
                                            pos(bout),
                                            &format!("{mp}.{}", bname.value),
                                            format!("branch `{}` never ends with `{}`", bname.value, bout.value),
                                        )
                                        .help = Some(format!("it can end with {}", list(&branches[i].outcomes)));
                                    }
                                    cs.push((i, bout.value.clone()));
                                }
                                None => {
                                    self.err(
                                        pos(bname),
                                        &format!("{mp}.{}", bname.value),
                                        format!("no branch named `{}`", bname.value),
                                    )
                                    .help =
                                        Some(format!("branches: {}", list(branches.iter().map(|b| b.name.as_str()))));
                                }
                            }
                        }
                        if !outcomes.contains(&out.value) {
                            outcomes.push(out.value.clone());
                        }
                        outcome_map.push((out.value.clone(), cs));
                    }
                }
                match &r.otherwise {
                    Some(o) => {
                        if !outcomes.contains(&o.value) {
                            outcomes.push(o.value.clone());
                        }
                    }
                    None => {
                        self.err(
                            pos(c),
                            ypath,
                            "`mode: all` needs `otherwise`: the outcome when no `outcome_map` entry holds",
                        )
                        .help = Some("e.g. `otherwise: failed`".to_owned());
                    }
                }
            }
        }
        let cc = Concurrent {
            mode,
            branches,
            outcome_map,
            otherwise: r.otherwise.as_ref().map(|o| o.value.clone()),
        };
        (cc, outcomes)
    }

    fn skill_call(&mut self, ypath: &str, skill: &Spanned<String>, raw: &RawState) -> (SkillCall, Option<Vec<String>>) {
        let params = raw.params.as_ref();
        let param = params.map_or(Param::Obj(Vec::new()), |p| {
            Param::Obj(
                p.value
                    .0
                    .iter()
                    .map(|(k, v)| (k.value.clone(), to_param(&v.value)))
                    .collect(),
            )
        });
        let results: Vec<(String, String)> = raw
            .results
            .as_ref()
            .map(|r| {
                r.value
                    .0
                    .iter()
                    .map(|(k, v)| (k.value.clone(), v.value.clone()))
                    .collect()
            })
            .unwrap_or_default();
        let constant_json = param
            .is_constant()
            .then(|| param.resolve(&|_| None).ok())
            .flatten()
            .and_then(|v| serde_json::to_vec(&v).ok());
        let call = SkillCall {
            skill: skill.value.clone(),
            params: param,
            results,
            constant_json,
        };
        // Without a catalog (structure only), or for an unknown skill,
        // nothing about parameters, results or outcomes can be checked.
        let catalog = self.catalog;
        let manifest = catalog.and_then(|catalog| {
            // Borrowed from the catalog, not copied (the schemas are large).
            let found = catalog.manifest(&skill.value);
            if found.is_none() {
                let names = catalog.skill_names();
                self.err(
                    pos(skill),
                    &format!("{ypath}.skill"),
                    format!("unknown skill `{}`", skill.value),
                )
                .help = Some(match did_you_mean(&skill.value, names.iter().copied()) {
                    Some(n) => format!("did you mean `{n}`?"),
                    None if names.is_empty() => {
                        "no plugin is loaded; build the plugins or pass --plugins DIR".to_owned()
                    }
                    None => format!("loaded skills: {}; `mission skills` lists them", list(&names)),
                });
            }
            found
        });
        let Some(m) = manifest else {
            for (_, v) in &call.results {
                self.provided.entry(v.clone()).or_default().push(Provider::Result(None));
            }
            return (call, None);
        };
        // Parameters against the skill's schema.
        let checker = Checker::new(&m.params);
        let mut issues = Vec::new();
        let mut refs = Vec::new();
        // The `params` mapping (an empty one at the skill name when absent).
        let node = Spanned {
            value: SValue::Map(params.map(|p| p.value.clone()).unwrap_or_default()),
            pos: params.map_or(skill.pos, |p| p.pos),
        };
        checker.check(&m.params, &node, &format!("{ypath}.params"), &mut issues, &mut refs);
        for i in issues {
            let msg = if i.message.starts_with("unknown key") {
                i.message
                    .replacen("unknown key", &format!("skill `{}` has no parameter", m.name), 1)
            } else if i.message.starts_with("missing key") && i.path == format!("{ypath}.params") {
                i.message
                    .replacen("missing key", &format!("missing parameter for skill `{}`:", m.name), 1)
            } else {
                i.message
            };
            let mut d = Diagnostic::error(i.pos, i.path, msg);
            d.help = i.help;
            self.diags.push(d);
        }
        // Blackboard references get their schema from the skill; resolve
        // `$ref` against this skill's document now.
        for mut r in refs {
            r.schema = r.schema.map(|s| inline_refs(&m.params, &s));
            self.refs.push(r);
        }
        // Results mapping.
        let rchecker = Checker::new(&m.results);
        let rprops = rchecker.properties(&m.results);
        let ropen = rchecker.returns_unlisted(&m.results);
        if let Some(rs) = &raw.results {
            for (k, v) in &rs.value.0 {
                let schema = rprops
                    .iter()
                    .find(|(n, _)| *n == k.value)
                    .map(|(_, s)| inline_refs(&m.results, s));
                if schema.is_none() && !ropen {
                    let names: Vec<&str> = rprops.iter().map(|(n, _)| n.as_str()).collect();
                    self.err(
                        pos(k),
                        &format!("{ypath}.results.{}", k.value),
                        format!("skill `{}` returns no result `{}`", m.name, k.value),
                    )
                    .help = Some(match did_you_mean(&k.value, names.iter().copied()) {
                        Some(n) => format!("did you mean `{n}`?"),
                        None => format!("its results are {}", list(names)),
                    });
                }
                if !valid_name(&v.value) {
                    self.err(
                        pos(v),
                        &format!("{ypath}.results.{}", k.value),
                        format!("invalid blackboard key `{}`", v.value),
                    );
                }
                self.provided
                    .entry(v.value.clone())
                    .or_default()
                    .push(Provider::Result(schema));
            }
        }
        (call, Some(m.outcomes.clone()))
    }

    fn check_refs(&mut self) {
        let refs = std::mem::take(&mut self.refs);
        for r in refs {
            let Some(providers) = self.provided.get(&r.key) else {
                let keys: Vec<&str> = self.provided.keys().map(String::as_str).collect();
                let help = match did_you_mean(&r.key, keys.iter().copied()) {
                    Some(k) => format!("did you mean `${k}`?"),
                    None => format!(
                        "give it an initial value under `blackboard:` or write it from a skill's `results:`; to pass the literal text, write `$${}`",
                        r.full
                    ),
                };
                self.err(
                    r.pos,
                    &r.path,
                    format!(
                        "blackboard entry `{}` is read here, but no initial value or state provides it",
                        r.key
                    ),
                )
                .help = Some(help);
                continue;
            };
            let (Some(want), false) = (&r.schema, r.full.contains('.')) else {
                continue;
            };
            let checker = Checker::new(want);
            let want_types = checker.types(want);
            for p in providers.clone() {
                let problem = match &p {
                    Provider::Initial(v) => checker
                        .check_json(want, v)
                        .err()
                        .map(|e| format!("{e} (initial value {v})")),
                    Provider::Result(Some(s)) => {
                        let have = Checker::new(s).types(s);
                        match (&have, &want_types) {
                            (Some(have), Some(want_t)) if !have.iter().any(|h| type_fits(h, want_t)) => Some(format!(
                                "expected {}, but a skill result written to it is {}",
                                checker.describe(want),
                                have.join(" or ")
                            )),
                            _ => None,
                        }
                    }
                    Provider::Result(None) => None,
                };
                if let Some(problem) = problem {
                    self.err(r.pos, &r.path, format!("`${}` has the wrong type: {problem}", r.full));
                    break;
                }
            }
        }
    }
}

/// Replaces `$ref`s inside `schema` with their targets in `root`, so the
/// schema stands alone (bounded depth, for recursive definitions).
fn inline_refs(root: &Value, schema: &Value) -> Value {
    fn go(root: &Value, v: &Value, depth: u32) -> Value {
        if depth > 16 {
            return Value::Bool(true);
        }
        match v {
            Value::Object(m) => {
                if let Some(r) = m.get("$ref").and_then(Value::as_str) {
                    let c = Checker::new(root);
                    let resolved = c.resolve(v);
                    if resolved.get("$ref").and_then(Value::as_str) == Some(r) {
                        return Value::Bool(true);
                    }
                    return go(root, resolved, depth + 1);
                }
                Value::Object(m.iter().map(|(k, x)| (k.clone(), go(root, x, depth + 1))).collect())
            }
            Value::Array(a) => Value::Array(a.iter().map(|x| go(root, x, depth + 1)).collect()),
            other => other.clone(),
        }
    }
    go(root, schema, 0)
}

fn to_param(v: &SValue) -> Param {
    match v {
        SValue::Str(s) => match as_reference(s) {
            Some(r) => Param::Ref(r.to_owned()),
            None => match s.strip_prefix("$$") {
                Some(rest) => Param::Lit(Value::String(format!("${rest}"))),
                None => Param::Lit(Value::String(s.clone())),
            },
        },
        SValue::Seq(items) => {
            let ps: Vec<Param> = items.iter().map(|x| to_param(&x.value)).collect();
            if ps.iter().all(Param::is_constant) && !items.iter().any(|x| has_escape(&x.value)) {
                Param::Lit(v.to_json())
            } else {
                Param::List(ps)
            }
        }
        SValue::Map(m) => {
            let ps: Vec<(String, Param)> = m.0.iter().map(|(k, x)| (k.value.clone(), to_param(&x.value))).collect();
            if ps.iter().all(|(_, p)| p.is_constant()) && !m.0.iter().any(|(_, x)| has_escape(&x.value)) {
                Param::Lit(v.to_json())
            } else {
                Param::Obj(ps)
            }
        }
        other => Param::Lit(other.to_json()),
    }
}

fn has_escape(v: &SValue) -> bool {
    match v {
        SValue::Str(s) => s.starts_with("$$"),
        SValue::Seq(items) => items.iter().any(|x| has_escape(&x.value)),
        SValue::Map(m) => m.0.iter().any(|(_, x)| has_escape(&x.value)),
        _ => false,
    }
}

/// Names of states, outcomes, machines and blackboard keys: a letter or `_`
/// first, then letters, digits, `_` or `-`.
pub fn valid_name(s: &str) -> bool {
    let mut c = s.chars();
    c.next().is_some_and(|f| f.is_ascii_alphabetic() || f == '_')
        && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-')
}
