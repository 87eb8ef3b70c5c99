//! The machine tree as monitors draw it: every run's `mission_started`
//! carries it, and the telemetry's snapshot serves it. Built once per
//! loaded mission and kept in it.

use std::sync::Arc;

use serde_json::value::RawValue;
use serde_json::{Value, json};

use crate::model::mission::{Body, Machine, Mission, Mode, State, Target};

/// The tree of `mission` ([`structure`] of its root), built on first use.
pub fn of(mission: &Mission) -> &Value {
    &described(mission).0
}

/// [`of`] as JSON text, encoded once per loaded mission and shared by
/// every run's `mission_started` event.
pub fn encoded(mission: &Mission) -> Arc<RawValue> {
    described(mission).1.clone()
}

fn described(mission: &Mission) -> &(Value, Arc<RawValue>) {
    mission.tree_slot().get_or_init(|| {
        let v = structure(&mission.root);
        let text = serde_json::value::to_raw_value(&v)
            .unwrap_or_else(|_| RawValue::from_string("null".to_owned()).expect("null is JSON"));
        (v, text.into())
    })
}

/// The machine tree as JSON: what a monitor draws. Each state has its
/// name, path, transitions (outcome -> sibling name or `exit:OUTCOME`), its
/// timeout and retry when set, and one of `skill`, `machine` (nested, same
/// shape) or `concurrent` (the branches, each a state without transitions,
/// plus the `mode`).
pub fn structure(m: &Machine) -> Value {
    let mut o = serde_json::Map::new();
    o.insert("path".into(), Value::String(m.path.clone()));
    o.insert("initial".into(), Value::String(m.states[m.initial].name.clone()));
    o.insert("outcomes".into(), strings(&m.outcomes));
    o.insert(
        "states".into(),
        Value::Array(m.states.iter().map(|s| state_node(s, Some(m))).collect()),
    );
    Value::Object(o)
}

fn strings(v: &[String]) -> Value {
    Value::Array(v.iter().cloned().map(Value::String).collect())
}

// Built value by value (`json!` would serialise each nested value again).
fn state_node(s: &State, parent: Option<&Machine>) -> Value {
    let transitions: serde_json::Map<String, Value> = s
        .transitions
        .iter()
        .map(|(o, t)| {
            let to = match (t, parent) {
                (Target::State(i), Some(m)) => m.states[*i].name.clone(),
                (Target::State(i), None) => i.to_string(),
                (Target::Exit(x), _) => format!("exit:{x}"),
            };
            (o.clone(), Value::String(to))
        })
        .collect();
    let mut v = serde_json::Map::new();
    v.insert("name".into(), Value::String(s.name.clone()));
    v.insert("path".into(), Value::String(s.path.to_string()));
    v.insert("transitions".into(), Value::Object(transitions));
    v.insert("outcomes".into(), strings(&s.outcomes));
    if let Some(t) = s.timeout {
        v.insert("timeout".into(), json!(t.as_secs_f64()));
    }
    if s.retry.attempts > 0 {
        v.insert("retry".into(), json!(s.retry.attempts));
    }
    match &s.body {
        Body::Skill(c) => {
            v.insert("skill".into(), Value::String(c.skill.clone()));
        }
        Body::Machine(mm) => {
            v.insert("machine".into(), structure(mm));
        }
        Body::Concurrent(c) => {
            v.insert(
                "concurrent".into(),
                Value::Array(c.branches.iter().map(|b| state_node(b, None)).collect()),
            );
            let mode = match c.mode {
                Mode::First => "first",
                Mode::All => "all",
            };
            v.insert("mode".into(), Value::String(mode.into()));
        }
    }
    Value::Object(v)
}
