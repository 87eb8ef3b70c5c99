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
/// shape), `concurrent` (the branches, each a state without transitions,
/// plus the `mode` and its thresholds) or, for a behaviour-tree node,
/// `node` (its key: `sequence`, `parallel`, ...), `label` (the kind and
/// its parameters) and `children` (states without transitions).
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
    let name_of = |t: &Target| match (t, parent) {
        (Target::State(i), Some(m)) => m.states[*i].name.clone(),
        (Target::State(i), None) => i.to_string(),
        (Target::Exit(x), _) => format!("exit:{x}"),
    };
    let transitions: serde_json::Map<String, Value> = s
        .transitions
        .iter()
        .map(|(o, t)| (o.clone(), Value::String(name_of(t))))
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
        v.insert("retry_on".into(), strings(&s.retry.on));
    }
    flow_node(s, &mut v, &name_of);
    match &s.body {
        Body::Skill(c) => {
            v.insert("skill".into(), Value::String(c.skill.clone()));
        }
        Body::Machine(mm) => {
            v.insert("machine".into(), structure(mm));
            if let Some(sc) = &mm.scope {
                v.insert("include".into(), sc.include.clone().map_or(Value::Null, Value::String));
                let outs: Vec<Value> = sc.outputs.iter().map(|(_, to)| Value::String(to.clone())).collect();
                v.insert("outputs".into(), Value::Array(outs));
            }
        }
        Body::Set(assign) => {
            let a: serde_json::Map<String, Value> = assign
                .iter()
                .map(|(k, e)| (k.clone(), Value::String(e.source().to_owned())))
                .collect();
            v.insert("set".into(), Value::Object(a));
        }
        Body::Choice => {
            v.insert("choice".into(), Value::Bool(true));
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
            if let Some(k) = c.succeed_when {
                v.insert("succeed_when".into(), json!(k));
            }
            if let Some(k) = c.fail_when {
                v.insert("fail_when".into(), json!(k));
            }
        }
        Body::Tree(t) => {
            v.insert("node".into(), Value::String(t.kind.key().into()));
            v.insert("label".into(), Value::String(t.label()));
            v.insert(
                "children".into(),
                Value::Array(t.children.iter().map(|b| state_node(b, None)).collect()),
            );
        }
    }
    Value::Object(v)
}

/// The control flow of a state, for the monitors: its conditional
/// transitions (`[{outcome, if, to}]`, tried in order before the plain
/// one), `while`, entry conditions and loop.
fn flow_node(s: &State, v: &mut serde_json::Map<String, Value>, name_of: &dyn Fn(&Target) -> String) {
    if !s.guarded().is_empty() {
        let conds: Vec<Value> = s
            .guarded()
            .iter()
            .flat_map(|(o, alts)| {
                alts.iter()
                    .map(move |(c, t)| json!({"outcome": o, "if": c.source(), "to": name_of(t)}))
            })
            .collect();
        v.insert("conditions".into(), Value::Array(conds));
    }
    if let Some(g) = s.guard() {
        v.insert("while".into(), Value::String(g.source().to_owned()));
    }
    for (c, outcome) in s.pre() {
        let key = match *outcome {
            crate::model::mission::SKIPPED_OUTCOME => "skip_if",
            crate::model::mission::SUCCEEDED_OUTCOME => "success_if",
            _ => "failure_if",
        };
        v.insert(key.into(), Value::String(c.source().to_owned()));
    }
    if let Some(l) = s.looped() {
        let mut o = serde_json::Map::new();
        if let Some(e) = &l.items {
            o.insert("for_each".into(), Value::String(e.source().to_owned()));
        }
        if let Some(n) = &l.item {
            let written = n.rsplit(':').next().unwrap_or(n);
            o.insert("as".into(), Value::String(written.to_owned()));
        }
        if let Some(n) = &l.index {
            let written = n.rsplit(':').next().unwrap_or(n);
            o.insert("index".into(), Value::String(written.to_owned()));
        }
        if let Some(e) = &l.times {
            o.insert("times".into(), Value::String(e.source().to_owned()));
        }
        if let Some(e) = &l.until {
            o.insert("until".into(), Value::String(e.source().to_owned()));
        }
        o.insert("continue_on".into(), strings(&l.continue_on));
        v.insert("loop".into(), Value::Object(o));
    }
}
