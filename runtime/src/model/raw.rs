//! The mission file as written: serde types read from the YAML tree
//! ([`crate::model::yaml`]), with the source location of every node a diagnostic
//! may point at.

use std::fmt;
use std::marker::PhantomData;

use serde::Deserialize;
use serde::de::{self, Deserializer, IgnoredAny, MapAccess, SeqAccess, Visitor};

use crate::model::diag::Pos;
pub use crate::model::yaml::Spanned;

mod bt;
pub use bt::{RawChild, RawComposite, RawDecorator, RawNode, RawWrap};

/// Where a mission's skills run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Isolation {
    /// In a skill host process per concurrent run: a skill that crashes,
    /// exits or ignores a halt fails its state, never the runtime.
    #[default]
    Process,
    /// In the runtime process, on the state's thread: the fastest path,
    /// but a crashing skill takes the runtime with it.
    Inline,
}

/// Location of a spanned node.
pub fn pos<T>(s: &Spanned<T>) -> Pos {
    s.pos
}

/// A mapping that keeps its keys' locations and its order.
#[derive(Debug, Clone)]
pub struct SpannedMap<V>(pub Vec<(Spanned<String>, V)>);

impl<V> Default for SpannedMap<V> {
    fn default() -> Self {
        Self(Vec::new())
    }
}

impl<V> SpannedMap<V> {
    /// Looks a key up.
    pub fn get(&self, key: &str) -> Option<&V> {
        self.0.iter().find(|(k, _)| k.value == key).map(|(_, v)| v)
    }

    /// The keys in file order.
    pub fn keys(&self) -> impl Iterator<Item = &str> {
        self.0.iter().map(|(k, _)| k.value.as_str())
    }
}

impl<'de, V: Deserialize<'de>> Deserialize<'de> for SpannedMap<V> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V2<V>(PhantomData<V>);
        impl<'de, V: Deserialize<'de>> Visitor<'de> for V2<V> {
            type Value = SpannedMap<V>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a mapping")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<Self::Value, A::Error> {
                let mut out = Vec::new();
                while let Some(k) = map.next_key::<Spanned<String>>()? {
                    let v = map.next_value::<V>()?;
                    out.push((k, v));
                }
                Ok(SpannedMap(out))
            }
            fn visit_unit<E: de::Error>(self) -> Result<Self::Value, E> {
                Ok(SpannedMap(Vec::new()))
            }
        }
        d.deserialize_map(V2(PhantomData))
    }
}

/// A YAML value that keeps the location of every node, so a mistyped
/// parameter deep inside a structure is reported where it is.
#[derive(Debug, Clone)]
pub enum SValue {
    /// `null`, `~` or nothing.
    Null,
    /// `true` / `false`.
    Bool(bool),
    /// An integer that fits i64 (or u64 above i64::MAX, kept as f64-safe i128).
    Int(i128),
    /// A floating-point number.
    Float(f64),
    /// A string.
    Str(String),
    /// A sequence.
    Seq(Vec<Spanned<SValue>>),
    /// A mapping with string keys.
    Map(SpannedMap<Spanned<SValue>>),
}

impl SValue {
    /// The JSON value of this node.
    pub fn to_json(&self) -> serde_json::Value {
        use serde_json::Value;
        match self {
            SValue::Null => Value::Null,
            SValue::Bool(b) => Value::Bool(*b),
            SValue::Int(i) => i64::try_from(*i)
                .map(Value::from)
                .or_else(|_| u64::try_from(*i).map(Value::from))
                .unwrap_or(Value::Null),
            SValue::Float(f) => serde_json::Number::from_f64(*f).map_or(Value::Null, Value::Number),
            SValue::Str(s) => Value::String(s.clone()),
            SValue::Seq(v) => Value::Array(v.iter().map(|x| x.value.to_json()).collect()),
            SValue::Map(m) => Value::Object(m.0.iter().map(|(k, v)| (k.value.clone(), v.value.to_json())).collect()),
        }
    }

    /// A short name of the node's kind, for messages.
    pub fn kind(&self) -> &'static str {
        match self {
            SValue::Null => "null",
            SValue::Bool(_) => "a boolean",
            SValue::Int(_) => "an integer",
            SValue::Float(_) => "a number",
            SValue::Str(_) => "a string",
            SValue::Seq(_) => "a list",
            SValue::Map(_) => "a mapping",
        }
    }
}

impl<'de> Deserialize<'de> for SValue {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct Vis;
        impl<'de> Visitor<'de> for Vis {
            type Value = SValue;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a YAML value")
            }
            fn visit_unit<E: de::Error>(self) -> Result<SValue, E> {
                Ok(SValue::Null)
            }
            fn visit_none<E: de::Error>(self) -> Result<SValue, E> {
                Ok(SValue::Null)
            }
            fn visit_some<D: Deserializer<'de>>(self, d: D) -> Result<SValue, D::Error> {
                SValue::deserialize(d)
            }
            fn visit_bool<E: de::Error>(self, v: bool) -> Result<SValue, E> {
                Ok(SValue::Bool(v))
            }
            fn visit_i64<E: de::Error>(self, v: i64) -> Result<SValue, E> {
                Ok(SValue::Int(v.into()))
            }
            fn visit_u64<E: de::Error>(self, v: u64) -> Result<SValue, E> {
                Ok(SValue::Int(v.into()))
            }
            fn visit_i128<E: de::Error>(self, v: i128) -> Result<SValue, E> {
                Ok(SValue::Int(v))
            }
            fn visit_u128<E: de::Error>(self, v: u128) -> Result<SValue, E> {
                i128::try_from(v)
                    .map(SValue::Int)
                    .map_err(|_| E::custom("integer too large"))
            }
            fn visit_f64<E: de::Error>(self, v: f64) -> Result<SValue, E> {
                Ok(SValue::Float(v))
            }
            fn visit_str<E: de::Error>(self, v: &str) -> Result<SValue, E> {
                Ok(SValue::Str(v.to_owned()))
            }
            fn visit_string<E: de::Error>(self, v: String) -> Result<SValue, E> {
                Ok(SValue::Str(v))
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<SValue, A::Error> {
                let mut out = Vec::new();
                while let Some(x) = seq.next_element::<Spanned<SValue>>()? {
                    out.push(x);
                }
                Ok(SValue::Seq(out))
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<SValue, A::Error> {
                let mut out = Vec::new();
                while let Some(k) = map.next_key::<Spanned<String>>()? {
                    out.push((k, map.next_value::<Spanned<SValue>>()?));
                }
                Ok(SValue::Map(SpannedMap(out)))
            }
        }
        d.deserialize_any(Vis)
    }
}

/// The whole file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMission {
    /// Format version; this runtime reads 1.
    pub version: Spanned<i64>,
    /// Mission name (used in run ids and paths).
    pub name: Spanned<String>,
    /// Free text.
    #[serde(default)]
    pub description: Option<String>,
    /// The world the embedded simulator serves when `mission run` is given
    /// no `--connect` (see `sim worlds`).
    #[serde(default)]
    pub simulator: Option<Spanned<String>>,
    /// Where the skills run: `process` (host processes, the default) or
    /// `inline` (in the runtime process). `mission run --isolation` wins.
    #[serde(default)]
    pub isolation: Option<Spanned<Isolation>>,
    /// Seconds a robot's link may be down (its liveliness token gone: a
    /// router restarting) before its skill ends `link_lost`.
    /// `mission run --link-grace` wins.
    #[serde(default)]
    pub link_grace: Option<Spanned<f64>>,
    /// Free-form; a place to put YAML anchors for reuse. Never read.
    #[serde(default)]
    pub templates: Option<IgnoredAny>,
    /// Initial blackboard values.
    #[serde(default)]
    pub blackboard: SpannedMap<Spanned<SValue>>,
    /// Inputs, when the file is included by another (`include:`): each
    /// with its default (`~`: it must be given). Run on its own, the
    /// defaults are initial blackboard values.
    #[serde(default)]
    pub inputs: Option<Spanned<SpannedMap<Spanned<SValue>>>>,
    /// Outputs, when the file is included: the entries written back to
    /// the including blackboard when it ends.
    #[serde(default)]
    pub outputs: Option<Spanned<Vec<Spanned<String>>>>,
    /// Which of the mission's outcomes count as success (exit 0).
    pub success: Spanned<Vec<Spanned<String>>>,
    /// Outcomes of the mission.
    pub outcomes: Spanned<Vec<Spanned<String>>>,
    /// First state.
    pub initial: Spanned<String>,
    /// The states.
    pub states: Spanned<SpannedMap<Spanned<Box<RawState>>>>,
}

/// A nested machine: its own initial state, states and outcomes.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawMachine {
    /// Declared inputs, each with its default (`~`: none, it must be
    /// given): a machine with `inputs` or `outputs` has its own blackboard.
    #[serde(default)]
    pub inputs: Option<Spanned<SpannedMap<Spanned<SValue>>>>,
    /// Declared outputs: the entries written back to the enclosing
    /// blackboard when the machine ends.
    #[serde(default)]
    pub outputs: Option<Spanned<Vec<Spanned<String>>>>,
    /// Initial values of the machine's own entries (with `inputs` or
    /// `outputs` only).
    #[serde(default)]
    pub blackboard: SpannedMap<Spanned<SValue>>,
    /// Outcomes of this machine (targets its states' transitions may name).
    pub outcomes: Spanned<Vec<Spanned<String>>>,
    /// First state.
    pub initial: Spanned<String>,
    /// The states.
    pub states: Spanned<SpannedMap<Spanned<Box<RawState>>>>,
}

/// `{entry: expression, ...}`.
pub type Assignments = SpannedMap<Spanned<SValue>>;

/// `outcome -> {branch: branch outcome}` of a concurrent state.
pub type OutcomeMap = SpannedMap<Spanned<SpannedMap<Spanned<String>>>>;

/// A concurrent state: branches run together.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawConcurrent {
    /// `first` (the first branch to end decides, the others are halted) or
    /// `all` (wait for every branch, then `outcome_map` decides).
    pub mode: Spanned<String>,
    /// The branches, each a skill or a machine (no transitions).
    pub branches: Spanned<SpannedMap<Spanned<Box<RawState>>>>,
    /// `all` mode: outcome -> the branch outcomes that produce it; the first
    /// entry whose every condition holds wins.
    #[serde(default)]
    pub outcome_map: Option<Spanned<OutcomeMap>>,
    /// `all` mode: the outcome when no `outcome_map` entry holds.
    #[serde(default)]
    pub otherwise: Option<Spanned<String>>,
    /// `all` mode: this many branches ending with a success outcome end the
    /// state at once with `succeeded`, halting the rest.
    #[serde(default)]
    pub succeed_when: Option<Spanned<i64>>,
    /// `all` mode: this many branches ending with a failure outcome end the
    /// state at once with `failed`, halting the rest.
    #[serde(default)]
    pub fail_when: Option<Spanned<i64>>,
    /// The branch outcomes `succeed_when` and `fail_when` count as success
    /// (default: all but `skipped` and the failure outcomes).
    #[serde(default)]
    pub success: Option<Spanned<Vec<Spanned<String>>>>,
}

/// One state (or one branch of a concurrent state).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawState {
    /// Free text shown in graphs and `mission skills`.
    #[serde(default)]
    pub description: Option<String>,
    /// The skill this state runs.
    #[serde(default)]
    pub skill: Option<Spanned<String>>,
    /// The skill's parameters; `$name` reads blackboard entry `name`.
    #[serde(default)]
    pub params: Option<Spanned<SpannedMap<Spanned<SValue>>>>,
    /// Skill result -> blackboard entry to write it to.
    #[serde(default)]
    pub results: Option<Spanned<SpannedMap<Spanned<String>>>>,
    /// Skill feedback field -> blackboard entry, written as each feedback
    /// value arrives (so guards can watch live values).
    #[serde(default)]
    pub feedback: Option<Spanned<SpannedMap<Spanned<String>>>>,
    /// A nested machine this state runs.
    #[serde(default)]
    pub machine: Option<Box<Spanned<RawMachine>>>,
    /// Another mission file this state runs as a machine with its own
    /// blackboard (path relative to this file).
    #[serde(default)]
    pub include: Option<Spanned<String>>,
    /// Values for the machine's (or included file's) inputs: input ->
    /// value (`$entry`, `${expression}` or a literal) read from this
    /// blackboard when the state starts.
    #[serde(default)]
    pub inputs: Option<Spanned<SpannedMap<Spanned<SValue>>>>,
    /// Where its outputs go: output -> entry of this blackboard (an
    /// output not listed is written to the entry of its own name).
    #[serde(default)]
    pub outputs: Option<Spanned<SpannedMap<Spanned<String>>>>,
    /// Branches this state runs together.
    #[serde(default)]
    pub concurrent: Option<Box<Spanned<RawConcurrent>>>,
    /// Sets blackboard entries from expressions, in order: `{count: "count + 1"}`
    /// (a state of its own that ends with `done`).
    #[serde(default)]
    pub set: Option<Spanned<SpannedMap<Spanned<SValue>>>>,
    /// Chooses the next state by the first condition that holds:
    /// `[{if: "battery < 0.2", goto: dock}, {goto: patrol}]` (the last
    /// entry without `if`).
    #[serde(default)]
    pub choice: Option<Spanned<Vec<Spanned<SValue>>>>,
    /// Outcome -> next state (or an outcome of the enclosing machine), or a
    /// list of `{if: CONDITION, goto: TARGET}` ending with `{goto: TARGET}`.
    #[serde(default)]
    pub transitions: Option<Spanned<SpannedMap<Spanned<SValue>>>>,
    /// A reactive guard: the state runs while this condition holds; when an
    /// entry it reads changes and it no longer holds, the state is halted
    /// and ends with `while_false` (not started when it is false at entry).
    #[serde(default, rename = "while")]
    pub while_: Option<Spanned<String>>,
    /// A condition checked at entry: when it holds the state does not run
    /// and ends with `skipped`.
    #[serde(default)]
    pub skip_if: Option<Spanned<String>>,
    /// A condition checked at entry: when it holds the state does not run
    /// and ends with `succeeded`.
    #[serde(default)]
    pub success_if: Option<Spanned<String>>,
    /// A condition checked at entry: when it holds the state does not run
    /// and ends with `failed`.
    #[serde(default)]
    pub failure_if: Option<Spanned<String>>,
    /// Assignments when the state ends: outcome (or `any`, or `halted`) ->
    /// `{entry: expression}`.
    #[serde(default)]
    pub on_exit: Option<Spanned<SpannedMap<Spanned<Assignments>>>>,
    /// Runs the state again and again: `{for_each: LIST, as: NAME, index:
    /// NAME}`, `{times: N}`, `{until: CONDITION}` (combinable), with
    /// `continue_on: [outcome, ...]`.
    #[serde(default, rename = "loop")]
    pub loop_: Option<Spanned<SValue>>,
    /// Seconds before the state is halted and ends with `timeout`.
    #[serde(default)]
    pub timeout: Option<Spanned<f64>>,
    /// How often to try again: `3` or `{attempts: 3, on: [error, timeout]}`
    /// (checked by the loader, which knows every node's place).
    #[serde(default)]
    pub retry: Option<Spanned<SValue>>,
    // Behaviour-tree nodes (docs/mission-format.md, "Behaviour-tree nodes").
    /// A condition: ends `success` when the expression holds, else `failure`.
    #[serde(default)]
    pub condition: Option<Spanned<String>>,
    /// Children in order until one fails.
    #[serde(default)]
    pub sequence: Option<Box<Spanned<RawComposite>>>,
    /// Children in order until one succeeds.
    #[serde(default)]
    pub fallback: Option<Box<Spanned<RawComposite>>>,
    /// A sequence whose passed conditions halt the running child when one
    /// stops holding.
    #[serde(default)]
    pub reactive_sequence: Option<Box<Spanned<RawComposite>>>,
    /// A fallback whose failed conditions halt the running child when one
    /// starts holding.
    #[serde(default)]
    pub reactive_fallback: Option<Box<Spanned<RawComposite>>>,
    /// Children together, ended by success and failure thresholds.
    #[serde(default)]
    pub parallel: Option<Box<Spanned<RawComposite>>>,
    /// Its child's success is a failure and the other way round.
    #[serde(default)]
    pub inverter: Option<Box<Spanned<RawWrap>>>,
    /// Succeeds whenever its child ends.
    #[serde(default)]
    pub force_success: Option<Box<Spanned<RawWrap>>>,
    /// Fails whenever its child ends.
    #[serde(default)]
    pub force_failure: Option<Box<Spanned<RawWrap>>>,
    /// Runs its child again while it succeeds, `times` times.
    #[serde(default)]
    pub repeat: Option<Box<Spanned<RawWrap>>>,
    /// Runs its child again while it fails, `attempts` tries at most.
    #[serde(default)]
    pub retry_until_successful: Option<Box<Spanned<RawWrap>>>,
    /// Waits `seconds`, then runs its child.
    #[serde(default)]
    pub delay: Option<Box<Spanned<RawWrap>>>,
    /// Runs its child on its first entry only.
    #[serde(default)]
    pub run_once: Option<Box<Spanned<RawWrap>>>,
    /// Runs its child again while it succeeds, until it fails.
    #[serde(default)]
    pub keep_running_until_failure: Option<Box<Spanned<RawWrap>>>,
}

/// The field names serde's derive gives a struct: the keys the loader
/// accepts, read from the same definitions it deserializes with (so the
/// editor schema cannot fall behind the loader).
pub fn fields_of<T: serde::de::DeserializeOwned>() -> &'static [&'static str] {
    struct Probe(std::cell::Cell<&'static [&'static str]>);
    impl<'de> serde::Deserializer<'de> for &Probe {
        type Error = serde::de::value::Error;
        fn deserialize_any<V: serde::de::Visitor<'de>>(self, _: V) -> Result<V::Value, Self::Error> {
            Err(serde::de::Error::custom("not a struct"))
        }
        fn deserialize_struct<V: serde::de::Visitor<'de>>(
            self,
            _: &'static str,
            fields: &'static [&'static str],
            _: V,
        ) -> Result<V::Value, Self::Error> {
            self.0.set(fields);
            Err(serde::de::Error::custom("probed"))
        }
        serde::forward_to_deserialize_any! {
            bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char str string
            bytes byte_buf option unit unit_struct newtype_struct seq tuple
            tuple_struct map enum identifier ignored_any
        }
    }
    let probe = Probe(std::cell::Cell::new(&[]));
    let _ = T::deserialize(&probe);
    probe.0.get()
}
