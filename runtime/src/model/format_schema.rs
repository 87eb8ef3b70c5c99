//! `mission schema`: a JSON Schema (draft-07, what yaml-language-server
//! reads) of the mission format, with each loaded skill's parameters, so an
//! editor completes skill names and parameters and flags mistakes.

use serde_json::{Map, Value, json};

use crate::model::mission::Catalog;

/// Pattern of a blackboard reference, accepted wherever a parameter is.
const REF_PATTERN: &str = r"^\$([A-Za-z_][A-Za-z0-9_-]*((\.[A-Za-z0-9_-]+)|(\[[0-9]+\]))*|\{.*\})$";

/// Builds the schema for the skills in `catalog`.
pub fn mission_schema(catalog: &dyn Catalog) -> Value {
    let mut defs = Map::new();
    let mut conditions = Vec::new();
    let mut names = Vec::new();
    for name in catalog.skill_names() {
        let Some(m) = catalog.manifest(name) else { continue };
        names.push(Value::String(name.to_owned()));
        conditions.push(skill_condition(name, m, &mut defs));
    }
    let skill = if names.is_empty() {
        json!({"type": "string", "description": "skill name (no plugin was loaded when this schema was made)"})
    } else {
        json!({"enum": names, "description": "skill to run (from a loaded plugin)"})
    };
    structure_definitions(&mut defs, skill, conditions);
    let top = top_properties(catalog);
    if let Some(p) = defs.get_mut("machine").and_then(|m| m.get_mut("properties")) {
        cover::<crate::model::raw::RawMachine>(p);
    }
    if let Some(p) = defs.get_mut("concurrent").and_then(|m| m.get_mut("properties")) {
        cover::<crate::model::raw::RawConcurrent>(p);
    }
    json!({
        "$schema": "http://json-schema.org/draft-07/schema#",
        "$id": "mission-format-v1",
        "title": "Mission (format version 1)",
        "type": "object",
        "additionalProperties": false,
        "required": ["version", "name", "outcomes", "success", "initial", "states"],
        "properties": top,
        "definitions": defs
    })
}

/// A list of unique names.
fn names_list() -> Value {
    json!({"type": "array", "items": {"type": "string"}, "uniqueItems": true})
}

/// The condition a state running skill `name` meets: its parameters,
/// results and outcomes (the skill's schemas' definitions go to `defs`).
fn skill_condition(name: &str, m: &mission_sdk::manifest::SkillManifest, defs: &mut Map<String, Value>) -> Value {
    {
        let prefix = format!("{name}.");
        let mut params = hoist(&m.params, &prefix, defs);
        allow_refs(&mut params);
        if let Some(o) = params.as_object_mut() {
            o.remove("$schema");
            o.remove("title");
            o.insert(
                "description".into(),
                Value::String(format!("Parameters of {name}: {}", m.description)),
            );
        }
        let results = hoist(&m.results, &prefix, defs);
        let result_names: Vec<Value> = results
            .get("properties")
            .and_then(Value::as_object)
            .map(|p| p.keys().map(|k| Value::String(k.clone())).collect())
            .unwrap_or_default();
        let open_results = crate::model::schema::Checker::new(&m.results).returns_unlisted(&m.results);
        let results_schema = if open_results {
            json!({"type": "object", "additionalProperties": {"type": "string"}})
        } else {
            json!({
                "type": "object",
                "propertyNames": {"enum": result_names},
                "additionalProperties": {"type": "string", "description": "blackboard entry to write the result to"}
            })
        };
        let mut outcomes: Vec<Value> = m.outcomes.iter().map(|o| Value::String(o.clone())).collect();
        for o in [
            "error",
            "timeout",
            "while_false",
            "skipped",
            "succeeded",
            "failed",
            "done",
        ] {
            outcomes.push(Value::String(o.into()));
        }
        json!({
            "if": {"properties": {"skill": {"const": name}}, "required": ["skill"]},
            "then": {"properties": {
                "params": params,
                "results": results_schema,
                "transitions": {"type": "object", "propertyNames": {"enum": outcomes}}
            }}
        })
    }
}

/// The definitions of states, machines, concurrent states and a state.
fn structure_definitions(defs: &mut Map<String, Value>, skill: Value, conditions: Vec<Value>) {
    let names_list = names_list();
    defs.insert(
        "states".into(),
        json!({"type": "object", "minProperties": 1, "additionalProperties": {"$ref": "#/definitions/state"}}),
    );
    defs.insert(
        "machine".into(),
        json!({
            "type": "object", "additionalProperties": false,
            "required": ["outcomes", "initial", "states"],
            "properties": {
                "inputs": {"type": "object", "description": "declared inputs and their defaults (`~`: must be given); the machine then has its own blackboard"},
                "outputs": names_list,
                "blackboard": {"type": "object", "description": "initial values of the machine's own entries"},
                "outcomes": names_list,
                "initial": {"type": "string"},
                "states": {"$ref": "#/definitions/states"}
            }
        }),
    );
    let expr = json!({"type": ["string", "number", "boolean"], "description": "a CEL expression over the blackboard"});
    let assignments = json!({"type": "object", "additionalProperties": expr, "description": "entry -> expression"});
    let guarded = json!({"type": "array", "minItems": 1, "items": {
        "type": "object", "additionalProperties": false, "required": ["goto"],
        "properties": {"if": expr, "goto": {"type": "string"}}
    }});
    defs.insert(
        "concurrent".into(),
        json!({
            "type": "object", "additionalProperties": false,
            "required": ["mode", "branches"],
            "properties": {
                "mode": {"enum": ["first", "all"], "description": "first: the first branch to end decides; all: wait for all, outcome_map decides"},
                "branches": {"$ref": "#/definitions/states"},
                "outcome_map": {"type": "object", "additionalProperties": {"type": "object", "additionalProperties": {"type": "string"}}},
                "otherwise": {"type": "string"},
                "succeed_when": {"type": "integer", "minimum": 1, "description": "mode all: this many branches succeeding end the state with `succeeded`, halting the rest"},
                "fail_when": {"type": "integer", "minimum": 1, "description": "mode all: this many branches failing end the state with `failed`, halting the rest"},
                "success": names_list
            }
        }),
    );
    let mut state_props = json!({
                "description": {"type": "string"},
                "skill": skill,
                "params": {"type": "object", "description": "skill parameters; `$name` reads blackboard entry `name`"},
                "results": {"type": "object", "additionalProperties": {"type": "string"}},
                "machine": {"$ref": "#/definitions/machine"},
                "concurrent": {"$ref": "#/definitions/concurrent"},
                "transitions": {"type": "object", "additionalProperties": {"oneOf": [{"type": "string"}, guarded]}, "description": "outcome -> next state or machine outcome, or [{if, goto}, ..., {goto}]"},
                "set": assignments,
                "choice": guarded,
                "include": {"type": "string", "description": "a mission file run as a machine with its own blackboard (relative to this file)"},
                "inputs": {"type": "object", "description": "the machine's or included file's inputs: input -> $entry, ${expression} or a literal"},
                "outputs": {"type": "object", "additionalProperties": {"type": "string"}, "description": "output -> entry of this blackboard"},
                "feedback": {"type": "object", "additionalProperties": {"type": "string"}, "description": "skill feedback field -> blackboard entry, written as it arrives"},
                "while": {"type": "string", "description": "runs while this holds; ends `while_false` when it stops holding"},
                "skip_if": {"type": "string", "description": "ends `skipped` without running when this holds at entry"},
                "success_if": {"type": "string", "description": "ends `succeeded` without running when this holds at entry"},
                "failure_if": {"type": "string", "description": "ends `failed` without running when this holds at entry"},
                "on_exit": {"type": "object", "additionalProperties": assignments, "description": "outcome (or `any`, `halted`) -> assignments"},
                "loop": {"type": "object", "additionalProperties": false, "properties": {
                    "for_each": expr, "as": {"type": "string"}, "index": {"type": "string"},
                    "times": expr, "until": expr, "continue_on": names_list
                }},
                "timeout": {"type": "number", "exclusiveMinimum": 0, "description": "seconds; then the state is halted and ends with `timeout`"},
                "retry": {"oneOf": [
                    {"type": "integer", "minimum": 0},
                    {"type": "object", "additionalProperties": false, "required": ["attempts"],
                     "properties": {"attempts": {"type": "integer", "minimum": 0}, "on": names_list}}
                ]}
    });
    let kinds = tree_definitions(defs, &mut state_props);
    cover::<crate::model::raw::RawState>(&mut state_props);
    let one_of: Vec<Value> = ["skill", "machine", "concurrent", "set", "choice", "include"]
        .into_iter()
        .chain(kinds)
        .map(|k| json!({"required": [k]}))
        .collect();
    defs.insert(
        "state".into(),
        json!({
            "type": "object",
            "additionalProperties": false,
            "properties": state_props,
            "oneOf": one_of,
            "allOf": conditions
        }),
    );
}

/// The behaviour-tree nodes: a child (a state, or `NAME: state`), a
/// composite (its children, or `{children, success, ...}`), a decorator
/// (its child, or `{child, ...}`), and their keys in a state's
/// properties; returns the node keys.
fn tree_definitions(defs: &mut Map<String, Value>, state_props: &mut Value) -> Vec<&'static str> {
    let names_list = names_list();
    defs.insert(
        "child".into(),
        json!({"anyOf": [
            {"$ref": "#/definitions/state"},
            {"type": "object", "minProperties": 1, "maxProperties": 1, "additionalProperties": {"$ref": "#/definitions/state"},
             "description": "a named child: NAME: {state}"}
        ]}),
    );
    let mut node = json!({
        "children": {"type": "array", "minItems": 1, "items": {"$ref": "#/definitions/child"}},
        "success": names_list,
        "success_count": {"type": "integer", "description": "parallel: successes that end it with success (-1: all)"},
        "failure_count": {"type": "integer", "description": "parallel: failures that end it with failure (-1: all)"}
    });
    cover::<crate::model::raw::RawNode>(&mut node);
    defs.insert(
        "composite".into(),
        json!({"anyOf": [
            {"type": "array", "minItems": 1, "items": {"$ref": "#/definitions/child"}},
            {"type": "object", "additionalProperties": false, "required": ["children"], "properties": node}
        ]}),
    );
    let mut deco = json!({
        "child": {"$ref": "#/definitions/child"},
        "success": names_list,
        "times": {"type": "integer", "description": "repeat: successes to end with (-1: forever)"},
        "attempts": {"type": "integer", "description": "retry_until_successful: tries at most (-1: forever)"},
        "seconds": {"type": "number", "minimum": 0, "description": "delay: seconds before the child starts"},
        "then_skip": {"type": "boolean", "description": "run_once: later entries end `skipped` (true) or as the first (false)"}
    });
    cover::<crate::model::raw::RawDecorator>(&mut deco);
    defs.insert(
        "decorator".into(),
        json!({"anyOf": [
            {"$ref": "#/definitions/child"},
            {"type": "object", "additionalProperties": false, "required": ["child"], "properties": deco}
        ]}),
    );
    let composites = [
        "sequence",
        "fallback",
        "reactive_sequence",
        "reactive_fallback",
        "parallel",
    ];
    let decorators = [
        "inverter",
        "force_success",
        "force_failure",
        "repeat",
        "retry_until_successful",
        "delay",
        "run_once",
        "keep_running_until_failure",
    ];
    if let Some(p) = state_props.as_object_mut() {
        p.insert(
            "condition".into(),
            json!({"type": "string", "description": "a condition (CEL): ends `success` when it holds, else `failure`"}),
        );
        for k in composites {
            p.insert(k.into(), json!({"$ref": "#/definitions/composite"}));
        }
        for k in decorators {
            p.insert(k.into(), json!({"$ref": "#/definitions/decorator"}));
        }
    }
    ["condition"].into_iter().chain(composites).chain(decorators).collect()
}

/// The mission file's top-level keys.
fn top_properties(catalog: &dyn Catalog) -> Value {
    let names_list = names_list();
    let about = "world the embedded simulator serves when `mission run` is given no network";
    let simulator = match catalog.worlds() {
        Some(worlds) => json!({"enum": worlds, "description": about}),
        None => json!({"type": "string", "description": about}),
    };
    let mut top = json!({
        "version": {"const": 1},
        "name": {"type": "string", "pattern": "^[A-Za-z_][A-Za-z0-9_-]*$"},
        "description": {"type": "string"},
        "simulator": simulator,
        "isolation": {"enum": ["process", "inline"], "description": "where skills run: process (host processes, the default) or inline (in the runtime)"},
        "templates": {"description": "free-form: put YAML anchors here for reuse"},
        "blackboard": {"type": "object", "description": "initial blackboard values"},
        "inputs": {"type": "object", "description": "when included: inputs and their defaults (`~`: must be given)"},
        "outputs": names_list,
        "outcomes": names_list,
        "success": names_list,
        "initial": {"type": "string"},
        "states": {"$ref": "#/definitions/states"}
    });
    cover::<crate::model::raw::RawMission>(&mut top);
    top
}

/// Makes sure every key the loader accepts for `T` is a property: a key
/// the loader gained without a schema entry is accepted with any value,
/// so the schema never rejects a file the loader takes.
fn cover<T: serde::de::DeserializeOwned>(props: &mut Value) {
    if let Some(o) = props.as_object_mut() {
        for f in crate::model::raw::fields_of::<T>() {
            o.entry(*f).or_insert_with(|| json!({}));
        }
    }
}

/// Moves a skill schema's `$defs` into the shared `definitions` under
/// `prefix` and rewrites its `$ref`s to match.
fn hoist(schema: &Value, prefix: &str, defs: &mut Map<String, Value>) -> Value {
    let mut s = schema.clone();
    for key in ["$defs", "definitions"] {
        if let Some(Value::Object(local)) = s.as_object_mut().and_then(|o| o.remove(key)) {
            for (k, v) in local {
                defs.insert(format!("{prefix}{k}"), rewrite(&v, prefix));
            }
        }
    }
    rewrite(&s, prefix)
}

fn rewrite(v: &Value, prefix: &str) -> Value {
    match v {
        Value::Object(m) => Value::Object(
            m.iter()
                .map(|(k, x)| {
                    if k == "$ref"
                        && let Some(r) = x.as_str()
                    {
                        let name = r.trim_start_matches("#/$defs/").trim_start_matches("#/definitions/");
                        return (k.clone(), Value::String(format!("#/definitions/{prefix}{name}")));
                    }
                    (k.clone(), rewrite(x, prefix))
                })
                .collect(),
        ),
        Value::Array(a) => Value::Array(a.iter().map(|x| rewrite(x, prefix)).collect()),
        other => other.clone(),
    }
}

/// Lets every top-level parameter also be a blackboard reference.
fn allow_refs(params: &mut Value) {
    if let Some(Value::Object(props)) = params.get_mut("properties") {
        for (_, p) in props.iter_mut() {
            let original = std::mem::take(p);
            *p = json!({"anyOf": [original, {"type": "string", "pattern": REF_PATTERN}]});
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_the_loader_reads_is_in_the_schema() {
        struct NoSkills;
        impl Catalog for NoSkills {
            fn manifest(&self, _: &str) -> Option<&mission_sdk::manifest::SkillManifest> {
                None
            }
            fn skill_names(&self) -> Vec<&str> {
                Vec::new()
            }
        }
        let s = mission_schema(&NoSkills);
        let top = crate::model::raw::fields_of::<crate::model::raw::RawMission>();
        assert!(top.contains(&"simulator") && top.contains(&"states"), "{top:?}");
        for f in top {
            assert!(s["properties"].get(*f).is_some(), "mission key {f}");
        }
        for f in crate::model::raw::fields_of::<crate::model::raw::RawState>() {
            assert!(
                s["definitions"]["state"]["properties"].get(*f).is_some(),
                "state key {f}"
            );
        }
        for f in crate::model::raw::fields_of::<crate::model::raw::RawMachine>() {
            assert!(
                s["definitions"]["machine"]["properties"].get(*f).is_some(),
                "machine key {f}"
            );
        }
        for f in crate::model::raw::fields_of::<crate::model::raw::RawConcurrent>() {
            assert!(
                s["definitions"]["concurrent"]["properties"].get(*f).is_some(),
                "concurrent key {f}"
            );
        }
        for f in crate::model::raw::fields_of::<crate::model::raw::RawNode>() {
            assert!(
                s["definitions"]["composite"]["anyOf"][1]["properties"]
                    .get(*f)
                    .is_some(),
                "tree node key {f}"
            );
        }
        for f in crate::model::raw::fields_of::<crate::model::raw::RawDecorator>() {
            assert!(
                s["definitions"]["decorator"]["anyOf"][1]["properties"]
                    .get(*f)
                    .is_some(),
                "decorator key {f}"
            );
        }
    }
}
