//! Pages and wire checked against the JSON Schemas generated from the
//! message types (`robot_interface::schemas`, `mission_runtime::net::remote::schemas`).

use std::collections::{BTreeMap, BTreeSet};

use serde_json::Value;

/// The schema with `additionalProperties: false` on every object that lists
/// its properties: a message may not carry a field its type does not have.
pub fn strict(mut v: Value) -> Value {
    fn walk(v: &mut Value) {
        match v {
            Value::Object(m) => {
                if m.contains_key("properties") && !m.contains_key("additionalProperties") {
                    m.insert("additionalProperties".into(), Value::Bool(false));
                }
                m.values_mut().for_each(walk);
            }
            Value::Array(a) => a.iter_mut().for_each(walk),
            _ => {}
        }
    }
    walk(&mut v);
    v
}

/// Where `v` holds `null` (JSON pointers): a field that may be absent is
/// left out on this project's wire, never sent as null.
pub fn nulls(v: &Value) -> Vec<String> {
    fn walk(v: &Value, path: &str, out: &mut Vec<String>) {
        match v {
            Value::Null => out.push(path.to_string()),
            Value::Object(m) => m.iter().for_each(|(k, x)| walk(x, &format!("{path}/{k}"), out)),
            Value::Array(a) => a
                .iter()
                .enumerate()
                .for_each(|(i, x)| walk(x, &format!("{path}/{i}"), out)),
            _ => {}
        }
    }
    let mut out = Vec::new();
    walk(v, "", &mut out);
    out
}

/// What is wrong with `value` as a `schema` message (strict, no nulls).
pub fn problems(schema: &Value, value: &Value) -> Vec<String> {
    let validator = jsonschema::validator_for(&strict(schema.clone())).expect("a generated schema compiles");
    let mut out: Vec<String> = validator
        .iter_errors(value)
        .map(|e| format!("{e} at {}", e.instance_path()))
        .collect();
    out.extend(nulls(value).into_iter().map(|n| format!("null at {n}")));
    out
}

/// Panics unless `payload` is a valid `name` message of `schemas`.
pub fn check(schemas: &[(&'static str, Value)], name: &str, what: &str, payload: &[u8]) -> Value {
    let v: Value = serde_json::from_slice(payload).unwrap_or_else(|e| panic!("{what}: not JSON: {e}"));
    let schema = &schemas.iter().find(|(n, _)| *n == name).expect("a known message").1;
    let p = problems(schema, &v);
    assert!(p.is_empty(), "{what} is not a valid {name}: {p:?}\n{v}");
    v
}

/// The examples of a page, by message name: each `// Name` (or `// A / B`)
/// comment line in a `jsonc` block names the JSON values that follow it,
/// up to the next such line.
pub fn examples(page: &str, names: &BTreeSet<&str>) -> BTreeMap<String, Vec<(usize, Value)>> {
    let mut out: BTreeMap<String, Vec<(usize, Value)>> = BTreeMap::new();
    let mut in_block = false;
    let mut section: Option<(Vec<String>, usize, String)> = None;
    let mut flush = |section: &mut Option<(Vec<String>, usize, String)>| {
        if let Some((msgs, line, text)) = section.take() {
            let values: Vec<Value> = serde_json::Deserializer::from_str(&text)
                .into_iter::<Value>()
                .collect::<Result<_, _>>()
                .unwrap_or_else(|e| panic!("line {line}: the example of {msgs:?} is not JSON: {e}"));
            assert_eq!(
                values.len(),
                msgs.len(),
                "line {line}: {msgs:?} names {} messages and is followed by {} JSON values",
                msgs.len(),
                values.len()
            );
            for (m, v) in msgs.into_iter().zip(values) {
                out.entry(m).or_default().push((line, v));
            }
        }
    };
    for (i, line) in page.lines().enumerate() {
        if line.starts_with("```") {
            if in_block {
                flush(&mut section);
                in_block = false;
            } else {
                in_block = line.trim() == "```jsonc";
            }
            continue;
        }
        if !in_block {
            continue;
        }
        if let Some(comment) = line.strip_prefix("// ") {
            let head = comment.split([' ', ':', '(']).next().unwrap_or("");
            if names.contains(head) {
                flush(&mut section);
                let list = comment.split(['(', ':']).next().unwrap_or("");
                let msgs = list.split('/').map(|n| n.trim().to_string()).collect();
                section = Some((msgs, i + 1, String::new()));
            }
            continue;
        }
        if let Some((_, _, text)) = &mut section {
            // Cut a trailing comment (no example string holds `//`).
            text.push_str(line.split("//").next().unwrap_or(""));
            text.push('\n');
        }
    }
    out
}

fn property_names(v: &Value, out: &mut BTreeSet<String>) {
    match v {
        Value::Object(m) => {
            if let Some(Value::Object(p)) = m.get("properties") {
                out.extend(p.keys().cloned());
            }
            m.values().for_each(|x| property_names(x, out));
        }
        Value::Array(a) => a.iter().for_each(|x| property_names(x, out)),
        _ => {}
    }
}

fn keys(v: &Value, out: &mut BTreeSet<String>) {
    match v {
        Value::Object(m) => m.iter().for_each(|(k, x)| {
            out.insert(k.clone());
            keys(x, out);
        }),
        Value::Array(a) => a.iter().for_each(|x| keys(x, out)),
        _ => {}
    }
}

/// What is wrong with `page` (a file under `docs/`) against `schemas`: a
/// message with no example, an example invalid against its (strict)
/// schema or holding a null, a field of a type shown in no example.
pub fn check_page(page: &str, schemas: &[(&'static str, Value)]) -> Vec<String> {
    let text = std::fs::read_to_string(crate::root().join(page)).unwrap_or_else(|e| panic!("{page}: {e}"));
    let names: BTreeSet<&str> = schemas.iter().map(|(n, _)| *n).collect();
    let found = examples(&text, &names);
    let mut out = Vec::new();
    for (name, schema) in schemas {
        let Some(list) = found.get(*name) else {
            out.push(format!("{name}: no example on the page"));
            continue;
        };
        let mut shown = BTreeSet::new();
        for (line, example) in list {
            out.extend(
                problems(schema, example)
                    .into_iter()
                    .map(|p| format!("{name} (line {line}): {p}")),
            );
            keys(example, &mut shown);
        }
        let mut fields = BTreeSet::new();
        property_names(schema, &mut fields);
        for f in fields.difference(&shown) {
            out.push(format!(
                "{name}: field `{f}` is in the type but in no example on the page"
            ));
        }
    }
    out
}
