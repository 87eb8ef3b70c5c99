//! `docs/robot-interface.md` and the wire kept together: every message the
//! crate defines has an example on the page, every example is valid against
//! the message's generated JSON Schema with no field the type lacks, and
//! every field of the type appears in an example.

use std::collections::{BTreeMap, BTreeSet};

use serde_json::Value;

/// Examples on the page, by message name: each `// Name` (or `// A / B`)
/// comment line at the start of a line in a `jsonc` block names the JSON
/// values that follow it, up to the next such line.
fn examples(page: &str, names: &BTreeSet<&str>) -> BTreeMap<String, Vec<(usize, Value)>> {
    let mut out: BTreeMap<String, Vec<(usize, Value)>> = BTreeMap::new();
    let mut in_block = false;
    let mut section: Option<(Vec<String>, usize, String)> = None;
    let mut flush = |section: &mut Option<(Vec<String>, usize, String)>| {
        if let Some((msgs, line, text)) = section.take() {
            let values: Vec<Value> = serde_json::Deserializer::from_str(&text)
                .into_iter::<Value>()
                .collect::<Result<_, _>>()
                .unwrap_or_else(|e| panic!("robot-interface.md line {line}: example of {msgs:?} is not JSON: {e}"));
            assert_eq!(
                values.len(),
                msgs.len(),
                "robot-interface.md line {line}: {msgs:?} names {} messages and is followed by {} JSON values",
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
            let code = line.split("//").next().unwrap_or("");
            text.push_str(code);
            text.push('\n');
        }
    }
    out
}

/// The schema with `additionalProperties: false` on every object that lists
/// its properties: an example may not show a field the type does not have.
fn strict(mut v: Value) -> Value {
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

fn keys_and_nulls(v: &Value, keys: &mut BTreeSet<String>, nulls: &mut Vec<String>) {
    match v {
        Value::Object(m) => {
            for (k, x) in m {
                if x.is_null() {
                    nulls.push(k.clone());
                }
                keys.insert(k.clone());
                keys_and_nulls(x, keys, nulls);
            }
        }
        Value::Array(a) => a.iter().for_each(|x| keys_and_nulls(x, keys, nulls)),
        _ => {}
    }
}

#[test]
fn the_page_shows_every_message_and_every_field_as_the_types_define_them() {
    let page = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/robot-interface.md"))
        .expect("docs/robot-interface.md");
    let schemas = robot_interface::schemas();
    let names: BTreeSet<&str> = schemas.iter().map(|(n, _)| *n).collect();
    let found = examples(&page, &names);
    let mut problems = Vec::new();
    for (name, schema) in &schemas {
        let Some(list) = found.get(*name) else {
            problems.push(format!("{name}: no example on the page"));
            continue;
        };
        let validator = jsonschema::validator_for(&strict(schema.clone())).expect("a generated schema compiles");
        let mut shown = BTreeSet::new();
        for (line, example) in list {
            for e in validator.iter_errors(example) {
                problems.push(format!("{name} (line {line}): {e} at {}", e.instance_path()));
            }
            let mut nulls = Vec::new();
            keys_and_nulls(example, &mut shown, &mut nulls);
            for n in nulls {
                problems.push(format!(
                    "{name} (line {line}): `{n}` is null; the wire leaves such a field out"
                ));
            }
        }
        let mut fields = BTreeSet::new();
        property_names(schema, &mut fields);
        for f in fields.difference(&shown) {
            problems.push(format!(
                "{name}: field `{f}` is in the type but in no example on the page"
            ));
        }
    }
    assert!(
        problems.is_empty(),
        "robot-interface.md disagrees with the types:\n{}",
        problems.join("\n")
    );
}

#[test]
fn commands_are_refused_when_their_shape_is_not_the_documented_one() {
    use robot_interface::{Step, TendonCommand, Twist};
    assert!(serde_json::from_str::<Twist>(r#"{"v": 0.3, "w": 0.1}"#).is_ok());
    // A misspelt field is not silently zero.
    assert!(serde_json::from_str::<Twist>(r#"{"v": 0.3, "omega": 0.1}"#).is_err());
    assert!(serde_json::from_str::<TendonCommand>(r#"{"right": -1, "left": -1, "thumb": -1}"#).is_err());
    assert!(serde_json::from_str::<Step>(r#"{"periods": 2, "dt": 0.1}"#).is_err());
}
