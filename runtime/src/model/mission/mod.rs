//! The checked mission: what the executor runs, built from the raw file by
//! [`load_str`] / [`load_file`], which report every problem with its place.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Duration;

use mission_sdk::manifest::SkillManifest;
use serde_json::Value;

mod bt;
mod build;
pub use bt::{Class, FAILURE_OUTCOME, FAILURE_OUTCOMES, Judge, Node, SUCCESS_OUTCOME, Tree};
use build::Builder;

use crate::model::diag::{Diagnostic, Pos, Report};
use crate::model::raw::RawMission;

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

pub use crate::model::expr::Expr;
pub use crate::model::raw::Isolation;

/// The mission format version this runtime reads.
pub const FORMAT_VERSION: i64 = 1;

/// Outcome a state ends with when its `timeout` expires.
pub const TIMEOUT_OUTCOME: &str = "timeout";

/// Outcome a state ends with when its `while` condition no longer holds.
pub const WHILE_FALSE_OUTCOME: &str = "while_false";

/// Outcome of an assignment (`set`), a choice, and a loop that ran out.
pub const DONE_OUTCOME: &str = "done";

/// Outcome of a state skipped by `skip_if`.
pub const SKIPPED_OUTCOME: &str = "skipped";

/// Outcome of a state ended by `success_if`.
pub const SUCCEEDED_OUTCOME: &str = "succeeded";

/// Outcome of a state ended by `failure_if`.
pub const FAILED_OUTCOME: &str = "failed";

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
    /// How long a robot's link may be down before its skill gives up on
    /// it (`link_grace:`), when the file says.
    pub link_grace: Option<std::time::Duration>,
    /// The file it was read from.
    pub file: PathBuf,
    /// Initial blackboard values, in file order.
    pub blackboard: Vec<(String, Value)>,
    /// Outcomes of the mission that count as success.
    pub success: Vec<String>,
    /// The top-level machine.
    pub root: Machine,
    /// The machine tree of `root` (the `tree` module) and its JSON, built on
    /// first use (every run's `mission_started` event carries it).
    structure: std::sync::OnceLock<(Value, std::sync::Arc<serde_json::value::RawValue>)>,
}

impl Mission {
    /// Where the `tree` module keeps the machine tree, once built.
    pub(crate) fn tree_slot(&self) -> &std::sync::OnceLock<(Value, std::sync::Arc<serde_json::value::RawValue>)> {
        &self.structure
    }
}

/// A state's transitions: outcome -> where it goes.
pub type Transitions = Vec<(String, Target)>;

/// A state's conditional transitions: outcome -> `(condition, target)`s,
/// tried in order before the plain transition.
pub type Guarded = Vec<(String, Vec<(Expr, Target)>)>;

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
    /// Its own blackboard, when it declares inputs or outputs (or is an
    /// included file).
    pub scope: Option<Scope>,
}

/// A machine's own blackboard: its entries are kept under `prefix` (the
/// machine's path and `:`), so nothing it writes reaches the enclosing
/// blackboard but its outputs.
#[derive(Debug, Clone, Default)]
pub struct Scope {
    /// What every key of the machine is prefixed with.
    pub prefix: String,
    /// Initial values of its entries (its `blackboard:` and the inputs'
    /// defaults), full keys.
    pub defaults: Vec<(String, Value)>,
    /// Inputs given by the state: full key <- value read from the
    /// enclosing blackboard.
    pub inputs: Vec<(String, Param)>,
    /// Outputs: full key -> the enclosing blackboard's key.
    pub outputs: Vec<(String, String)>,
    /// The file it was included from (`include:` as written), if any.
    pub include: Option<String>,
}

/// A state.
///
/// Laid out in declaration order (`repr(C)`), the fields every step reads
/// first: a step of a plain skill chain touches the first few cache lines
/// of its state only, and what the mission language adds is one pointer
/// ([`State::flow`]), absent on a state that uses none of it.
#[derive(Debug, Clone)]
#[repr(C)]
pub struct State {
    /// Full path, e.g. `namo/clear_obstacle/Clear`.
    pub path: std::sync::Arc<str>,
    /// The path's share of its skill's seed
    /// ([`path_key`]), computed at load.
    pub seed_key: u64,
    /// Its conditions, guard, loop and exit assignments; `None` when it
    /// has none of them.
    pub flow: Option<Box<Flow>>,
    /// Halt and end with `timeout` after this long.
    pub timeout: Option<Duration>,
    /// Outcome -> where to go.
    pub transitions: Transitions,
    /// Retry policy.
    pub retry: Retry,
    /// What it runs.
    pub body: Body,
    /// Name within its machine.
    pub name: String,
    /// Free text.
    pub description: Option<String>,
    /// Every outcome the state can end with (for graphs and checks).
    pub outcomes: Vec<String>,
    /// False when the outcomes are not known (a skill that is not loaded,
    /// or loading without a catalog): they are then not checked.
    pub outcomes_known: bool,
}

/// What the mission language adds to a state beyond its body, transitions,
/// timeout and retries.
#[derive(Debug, Clone, Default)]
pub struct Flow {
    /// Outcome -> conditional targets, tried in order before the outcome's
    /// plain transition (which is where it goes when none holds).
    pub guarded: Guarded,
    /// `while`: the state runs while this holds.
    pub guard: Option<Expr>,
    /// Conditions checked at entry, in order, with the outcome each ends
    /// the state with (`failure_if`, `success_if`, `skip_if`).
    pub pre: Vec<(Expr, &'static str)>,
    /// Assignments when the state ends: outcome (`any`, `halted`) ->
    /// `(entry, expression)`s.
    pub on_exit: Vec<(String, Vec<(String, Expr)>)>,
    /// Run again and again (`loop:`).
    pub looped: Option<Loop>,
}

impl Flow {
    /// True when it says nothing (the state needs no [`Flow`]).
    pub fn is_empty(&self) -> bool {
        self.guarded.is_empty()
            && self.guard.is_none()
            && self.pre.is_empty()
            && self.on_exit.is_empty()
            && self.looped.is_none()
    }
}

impl State {
    /// Where `outcome` leads, if anywhere, without its conditions.
    pub fn target(&self, outcome: &str) -> Option<&Target> {
        self.transitions.iter().find(|(o, _)| o == outcome).map(|(_, t)| t)
    }

    /// Its conditional transitions.
    pub fn guarded(&self) -> &[(String, Vec<(Expr, Target)>)] {
        self.flow.as_ref().map_or(&[], |f| &f.guarded)
    }

    /// Its `while` guard.
    pub fn guard(&self) -> Option<&Expr> {
        self.flow.as_ref().and_then(|f| f.guard.as_ref())
    }

    /// Its entry conditions.
    pub fn pre(&self) -> &[(Expr, &'static str)] {
        self.flow.as_ref().map_or(&[], |f| &f.pre)
    }

    /// Its exit assignments.
    pub fn on_exit(&self) -> &[(String, Vec<(String, Expr)>)] {
        self.flow.as_ref().map_or(&[], |f| &f.on_exit)
    }

    /// Its loop.
    pub fn looped(&self) -> Option<&Loop> {
        self.flow.as_ref().and_then(|f| f.looped.as_ref())
    }

    /// Where `outcome` leads on `board`: the first conditional target whose
    /// condition holds, else the plain transition. A condition that cannot
    /// be evaluated is an `Err` naming it.
    pub fn target_on(
        &self,
        outcome: &str,
        board: &BTreeMap<String, Value>,
        now: f64,
    ) -> Result<Option<&Target>, String> {
        if let Some((_, alts)) = self.guarded().iter().find(|(o, _)| o == outcome) {
            for (cond, t) in alts {
                match cond.eval_bool(board, now) {
                    Ok(true) => return Ok(Some(t)),
                    Ok(false) => {}
                    Err(e) => return Err(format!("the condition `{}` of `{outcome}`: {e}", cond.source())),
                }
            }
        }
        Ok(self.target(outcome))
    }
}

/// A state run again and again (`loop:`): over a list, a number of times,
/// until a condition holds, or all three at once (the first to run out
/// ends it).
#[derive(Debug, Clone)]
pub struct Loop {
    /// `for_each`: the list, evaluated once when the state starts.
    pub items: Option<Expr>,
    /// `as`: the blackboard entry each item is written to.
    pub item: Option<String>,
    /// `index`: the entry the iteration's index (from 0) is written to.
    pub index: Option<String>,
    /// `times`: how many iterations at most, evaluated once at start.
    pub times: Option<Expr>,
    /// `until`: checked after each iteration; the loop ends when it holds.
    pub until: Option<Expr>,
    /// Outcomes of an iteration after which the loop goes on; any other
    /// ends the loop with it.
    pub continue_on: Vec<String>,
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
    /// Blackboard entries set from expressions, in order (ends `done`).
    Set(Vec<(String, Expr)>),
    /// Nothing runs: the state ends `done` and its conditional transitions
    /// choose where to go (`choice:`).
    Choice,
    /// A behaviour-tree node (`condition`, `sequence`, `parallel`,
    /// `inverter`, ...).
    Tree(Tree),
}

/// A skill invocation (laid out in declaration order, `repr(C)`: what
/// every call reads first, the parameters to resolve last).
#[derive(Debug, Clone)]
#[repr(C)]
pub struct SkillCall {
    /// Skill name.
    pub skill: String,
    /// The parameters as JSON when they read no blackboard entry (encoded
    /// once, at load).
    pub constant_json: Option<Vec<u8>>,
    /// Skill result -> blackboard entry.
    pub results: Box<[(String, String)]>,
    /// Skill feedback field -> blackboard entry, written as feedback arrives.
    pub feedback: Box<[(String, String)]>,
    /// Results kept that the skill's schema does not list (it may return
    /// others): one that is not returned ends the state with `error`
    /// rather than leaving its entry unwritten.
    pub unlisted: Box<[String]>,
    /// Parameters (may read the blackboard).
    pub params: Param,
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
    /// `${expression}`: evaluated when the state starts.
    Expr(Expr),
}

impl Param {
    /// True when no reference occurs inside.
    pub fn is_constant(&self) -> bool {
        match self {
            Param::Lit(_) => true,
            Param::Ref(_) | Param::Expr(_) => false,
            Param::List(v) => v.iter().all(Param::is_constant),
            Param::Obj(v) => v.iter().all(|(_, p)| p.is_constant()),
        }
    }

    /// Resolves references on `board`; the error says which entry, field
    /// or item has no value, or why an expression failed.
    pub fn resolve(&self, board: &BTreeMap<String, Value>, now: f64) -> Result<Value, String> {
        Ok(match self {
            Param::Lit(v) => v.clone(),
            Param::Ref(r) => {
                let mut parts = ref_path(r);
                let head = parts.next().unwrap_or(r);
                let mut v = board
                    .get(head)
                    .ok_or_else(|| format!("blackboard entry `{head}` has no value"))?;
                for p in parts {
                    let next = match v {
                        Value::Array(items) => p.parse::<usize>().ok().and_then(|i| items.get(i)),
                        other => other.get(p),
                    };
                    v = next.ok_or_else(|| format!("`${r}` has no value: `{p}` is not in {}", short_json(v)))?;
                }
                v.clone()
            }
            Param::List(items) => Value::Array(items.iter().map(|p| p.resolve(board, now)).collect::<Result<_, _>>()?),
            Param::Obj(fields) => Value::Object(
                fields
                    .iter()
                    .map(|(k, p)| Ok((k.clone(), p.resolve(board, now)?)))
                    .collect::<Result<_, String>>()?,
            ),
            Param::Expr(e) => e
                .eval(board, now)
                .map_err(|err| format!("`${{{}}}`: {err}", e.source()))?,
        })
    }
}

/// The segments of a reference's path: `wps.0.x` and `wps[0].x` are both
/// `wps`, `0`, `x`.
pub fn ref_path(r: &str) -> impl Iterator<Item = &str> {
    r.split(['.', '[', ']']).filter(|s| !s.is_empty())
}

/// A value in a message, cut short.
fn short_json(v: &Value) -> String {
    let s = v.to_string();
    if s.len() > 60 {
        format!("{}...", s.chars().take(57).collect::<String>())
    } else {
        s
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
    /// `all` mode: successful branches that end it with `succeeded`.
    pub succeed_when: Option<usize>,
    /// `all` mode: failed branches that end it with `failed`.
    pub fail_when: Option<usize>,
    /// How the branches' outcomes count for the thresholds.
    pub judge: Judge,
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
    pub on: Box<[String]>,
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
    // Not read at all when it is larger than a document may be.
    if let Ok(m) = std::fs::metadata(path)
        && m.len() > crate::model::yaml::MAX_BYTES as u64
    {
        return Err(single(
            path,
            String::new(),
            format!(
                "the file is {} bytes, more than the {} MiB a mission file may be; split it into files (`include:`)",
                m.len(),
                crate::model::yaml::MAX_BYTES >> 20
            ),
        ));
    }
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
    let mut b = Builder::new(catalog);
    let mission = b.mission(file, raw);
    b.check_refs();
    b.check_exprs();
    let diags = b.into_diagnostics();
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

/// Names of states, outcomes, machines and blackboard keys: a letter or `_`
/// first, then letters, digits, `_` or `-`.
pub fn valid_name(s: &str) -> bool {
    let mut c = s.chars();
    c.next().is_some_and(|f| f.is_ascii_alphabetic() || f == '_')
        && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-')
}
