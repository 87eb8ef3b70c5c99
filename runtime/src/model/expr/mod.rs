//! Expressions over the blackboard, in Google's Common Expression Language
//! (CEL, read by the `cel` crate): comparisons, arithmetic, boolean logic,
//! string and list operations, field and index access (`wps[i].x`,
//! `size(pending) > 0`, `"dock" in visited`). CEL is safe (no side
//! effects, no loops of its own: every expression ends) and widely known
//! (Kubernetes, Envoy, Firebase); the crate parses once, at load, and
//! evaluates a parsed program.
//!
//! A blackboard entry is a variable of the same name. JSON numbers become
//! CEL `int` when they are whole numbers written without a point and
//! `double` otherwise; CEL compares the two freely but does not mix them in
//! arithmetic (`speed * 2.0`, or `double(n) * speed`). Expressions are
//! checked at load ([`Expr::check`]) by evaluating them on sample values of
//! every entry they read (an initial value, or a value shaped by the
//! providing skill's result schema): an unknown field, an operator between
//! the wrong types or a condition that is not a boolean is a located error
//! before anything runs.

use std::collections::BTreeMap;
use std::fmt;
use std::sync::Arc;

mod quick;

use cel::common::ast::IdedExpr;
use cel::objects::{Key, Map};
use cel::{Context, ExecutionError};
use serde_json::Value;

/// A parsed expression: its source, its program and the blackboard entries
/// it reads.
#[derive(Clone)]
pub struct Expr {
    source: Arc<str>,
    /// The parsed expression, its field selections on entries flattened
    /// ([`flatten`]).
    ast: Arc<IdedExpr>,
    names: Arc<[String]>,
    /// The blackboard key each name reads: the name itself, or, inside a
    /// machine with its own blackboard, the name under its prefix.
    keys: Arc<[String]>,
    /// The last conversions of what it read (shared by its clones).
    cache: Arc<Converted>,
    /// The condition in the form evaluated without the interpreter, when it
    /// has one ([`quick`]).
    quick: Option<Arc<quick::Quick>>,
}

impl fmt::Debug for Expr {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "Expr({:?})", &*self.source)
    }
}

impl PartialEq for Expr {
    fn eq(&self, other: &Self) -> bool {
        self.source == other.source
    }
}

/// Why an expression could not be evaluated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum EvalError {
    /// An entry it reads has no value (yet).
    #[error("blackboard entry `{0}` has no value")]
    Missing(String),
    /// CEL refused: a type mismatch, a missing field, an index out of
    /// range, a division by zero.
    #[error("{0}")]
    Cel(String),
    /// The value has no JSON form (a non-finite number, a map with keys
    /// that are not strings, bytes).
    #[error("the value {0} has no JSON form")]
    NotJson(String),
}

/// The name that reads the mission clock's time in seconds (the robot's
/// in a lockstep run, wall time since the start otherwise), unless the
/// blackboard has an entry of that name.
pub const NOW: &str = "now";

thread_local! {
    /// CEL's standard functions and macros, registered once per thread:
    /// each evaluation opens a child scope of it.
    static ROOT: Context<'static> = Context::default();
}

/// Reads blackboard entries as CEL variables, converting on demand (only
/// the entries an expression reads are converted).
struct Board<'b> {
    map: &'b BTreeMap<String, Value>,
    names: &'b [String],
    keys: &'b [String],
    cache: &'b Converted,
    /// The mission clock's time, read as `now` (when no entry is called so).
    now: f64,
}

impl cel::context::VariableResolver for Board<'_> {
    fn resolve(&self, name: &str) -> Option<cel::Value> {
        // `pose.x` is a field selection flattened at parse time: the field
        // is read from the JSON, without converting the whole entry.
        let (root, path) = match name.split_once('.') {
            Some((r, p)) => (r, Some(p)),
            None => (name, None),
        };
        let i = self.names.iter().position(|n| n == root)?;
        let Some(mut v) = self.map.get(&self.keys[i]) else {
            return (name == NOW).then_some(cel::Value::Float(self.now));
        };
        let Some(path) = path else {
            return Some(self.cache.get(i, v));
        };
        for seg in path.split('.') {
            v = v.as_object()?.get(seg)?;
        }
        Some(to_cel(v))
    }
}

/// The CEL values of the entries an expression last read, with the JSON
/// they came from: a structured entry (a pose, a list) is converted again
/// only when it changed, which is what a guard re-checked on every write
/// sees most (comparing the JSON costs a tenth of converting it).
#[derive(Debug, Default)]
struct Converted(std::sync::Mutex<Vec<Option<(Value, cel::Value)>>>);

impl Converted {
    fn get(&self, i: usize, v: &Value) -> cel::Value {
        // Scalars convert for nothing.
        if !matches!(v, Value::Array(_) | Value::Object(_)) {
            return to_cel(v);
        }
        let Ok(mut slots) = self.0.try_lock() else {
            // Evaluated on another thread right now: convert.
            return to_cel(v);
        };
        if slots.len() <= i {
            slots.resize(i + 1, None);
        }
        match &slots[i] {
            Some((json, cel)) if json == v => cel.clone(),
            _ => {
                let cel = to_cel(v);
                slots[i] = Some((v.clone(), cel.clone()));
                cel
            }
        }
    }
}

impl Expr {
    /// Parses `source`; the error is the parser's message.
    pub fn parse(source: &str) -> Result<Self, String> {
        if source.trim().is_empty() {
            return Err("the expression is empty".to_owned());
        }
        let mut ast = std::panic::catch_unwind(|| cel::parser::Parser::default().parse(source))
            .map_err(|_| "the expression cannot be parsed".to_owned())?
            .map_err(|e| parse_message(&e.to_string()))?;
        let mut names = Vec::new();
        free_names(&ast, &mut Vec::new(), &mut names);
        flatten(&mut ast, &mut Vec::new());
        names.sort();
        names.dedup();
        let names: Arc<[String]> = names.into();
        Ok(Self {
            source: source.into(),
            quick: quick::Quick::of(&ast, &names).map(Arc::new),
            ast: Arc::new(ast),
            keys: Arc::clone(&names),
            names,
            cache: Arc::default(),
        })
    }

    /// The same expression reading its names under `prefix` (inside a
    /// machine with its own blackboard).
    pub fn in_scope(&self, prefix: &str) -> Self {
        Self {
            keys: self.keys.iter().map(|k| format!("{prefix}{k}")).collect(),
            cache: Arc::default(),
            ..self.clone()
        }
    }

    /// The blackboard keys it reads (its names, under their scope's prefix).
    pub fn keys(&self) -> &[String] {
        &self.keys
    }

    /// The source text.
    pub fn source(&self) -> &str {
        &self.source
    }

    /// The blackboard entries it reads (CEL variables; a loop macro's own
    /// variable, as `x` in `l.all(x, x > 0)`, is not one).
    pub fn names(&self) -> &[String] {
        &self.names
    }

    /// True when it reads the mission clock's time (`now`): the caller can
    /// leave the time out (pass any value) when it does not.
    pub fn reads_clock(&self) -> bool {
        self.names.iter().any(|n| n == NOW)
    }

    /// True when it reads the blackboard entry `key`.
    pub fn reads(&self, key: &str) -> bool {
        self.keys.iter().any(|n| n == key)
    }

    /// Evaluates it on `board`, `now` (s) the mission clock's time.
    pub fn eval(&self, board: &BTreeMap<String, Value>, now: f64) -> Result<Value, EvalError> {
        match self.eval_cel(board, now) {
            Ok(v) => from_cel(&v),
            Err(e) => Err(self.explain(board, e)),
        }
    }

    /// Evaluates a condition: true or false, or why it is neither.
    pub fn eval_bool(&self, board: &BTreeMap<String, Value>, now: f64) -> Result<bool, EvalError> {
        if let Some(b) = self
            .quick
            .as_ref()
            .and_then(|q| q.eval(board, &self.names, &self.keys, now))
        {
            return Ok(b);
        }
        match self.eval_cel(board, now) {
            Ok(cel::Value::Bool(b)) => Ok(b),
            Ok(other) => Err(EvalError::Cel(format!(
                "the condition `{}` is {}, not true or false",
                self.source,
                type_name(&other)
            ))),
            Err(e) => Err(self.explain(board, e)),
        }
    }

    fn eval_cel(&self, board: &BTreeMap<String, Value>, now: f64) -> Result<cel::Value, ExecutionError> {
        let board = Board {
            map: board,
            names: &self.names,
            keys: &self.keys,
            cache: &self.cache,
            now,
        };
        ROOT.with(|root| {
            let mut ctx = root.new_inner_scope();
            ctx.set_variable_resolver(&board);
            cel::Value::resolve(&self.ast, &ctx)
        })
    }

    fn explain(&self, board: &BTreeMap<String, Value>, e: ExecutionError) -> EvalError {
        if let Some(i) = (0..self.keys.len()).find(|&i| !board.contains_key(&self.keys[i]) && self.names[i] != NOW) {
            return EvalError::Missing(self.names[i].clone());
        }
        EvalError::Cel(describe(&e))
    }

    /// Checks it at load on sample values of the entries it reads: `Err`
    /// is a type error (an operator between the wrong types, a field the
    /// value has no way to have, a call that does not apply), with what to
    /// write instead. Value errors a sample cannot predict (an index out of
    /// range, a division by zero) pass. Every sample is a closed shape
    /// ([`sample_of`]): a field it lacks is a field the value never has.
    /// `want` is the kind of value the place needs (`bool` for a condition).
    pub fn check(&self, samples: &BTreeMap<String, Value>, want: Want) -> Result<(), String> {
        match self.eval_cel(samples, 0.0) {
            Ok(v) => want.accepts(&v).then_some(()).ok_or_else(|| {
                format!(
                    "`{}` is {} here, but {} is needed",
                    self.source,
                    type_name(&v),
                    want.describe()
                )
            }),
            Err(e) => match e {
                ExecutionError::DivisionByZero(_)
                | ExecutionError::RemainderByZero(_)
                | ExecutionError::Overflow(..)
                | ExecutionError::IndexOutOfBounds(_)
                | ExecutionError::FunctionError { .. } => Ok(()),
                other => Err(self.with_types(samples, describe(&other))),
            },
        }
    }
}

/// The parser's first message, as `syntax error at column N: ...`
/// (without its copy of the source and caret).
fn parse_message(raw: &str) -> String {
    let first = raw
        .lines()
        .map(str::trim)
        .find(|l| !l.is_empty())
        .unwrap_or("syntax error");
    let rest = first.strip_prefix("ERROR: ").unwrap_or(first);
    // `<input>:LINE:COL: message`
    let mut parts = rest.splitn(4, ':');
    match (parts.next(), parts.next(), parts.next(), parts.next()) {
        (Some("<input>"), Some(_line), Some(col), Some(msg)) => {
            let msg = msg.trim();
            let msg = msg.strip_prefix("Syntax error: ").unwrap_or(msg);
            format!("syntax error at column {}: {msg}", col.trim())
        }
        _ => rest.to_owned(),
    }
}

/// Flattens field selections on free variables into one name
/// (`pose.x`, `wp.w1.z`), which the resolver reads from the JSON: CEL would
/// otherwise convert the whole entry into its own map on every evaluation.
/// `has(pose.x)` (a test) is kept as CEL writes it.
fn flatten(e: &mut IdedExpr, bound: &mut Vec<String>) {
    use cel::common::ast::{EntryExpr, Expr as E};
    if let E::Select(sel) = &e.expr
        && let Some(path) = select_path(sel, bound)
    {
        e.expr = E::Ident(path);
        return;
    }
    match &mut e.expr {
        E::Select(sel) => flatten(&mut sel.operand, bound),
        E::Call(c) => {
            if let Some(t) = &mut c.target {
                flatten(t, bound);
            }
            c.args.iter_mut().for_each(|a| flatten(a, bound));
        }
        E::Comprehension(c) => {
            flatten(&mut c.iter_range, bound);
            let n = bound.len();
            bound.push(c.accu_var.clone());
            flatten(&mut c.accu_init, bound);
            bound.push(c.iter_var.clone());
            bound.extend(c.iter_var2.iter().cloned());
            flatten(&mut c.loop_cond, bound);
            flatten(&mut c.loop_step, bound);
            flatten(&mut c.result, bound);
            bound.truncate(n);
        }
        E::List(l) => l.elements.iter_mut().for_each(|x| flatten(x, bound)),
        E::Map(m) => {
            for en in &mut m.entries {
                if let EntryExpr::MapEntry(me) = &mut en.expr {
                    flatten(&mut me.key, bound);
                    flatten(&mut me.value, bound);
                }
            }
        }
        E::Struct(st) => {
            for en in &mut st.entries {
                match &mut en.expr {
                    EntryExpr::StructField(f) => flatten(&mut f.value, bound),
                    EntryExpr::MapEntry(me) => {
                        flatten(&mut me.key, bound);
                        flatten(&mut me.value, bound);
                    }
                }
            }
        }
        E::Ident(_) | E::Literal(_) | E::Unspecified => {}
    }
}

/// `a.b.c` as one name, when `a` is a free variable and no step is a test.
fn select_path(sel: &cel::common::ast::SelectExpr, bound: &[String]) -> Option<String> {
    use cel::common::ast::Expr as E;
    if sel.test {
        return None;
    }
    let base = match &sel.operand.expr {
        E::Ident(n) if !n.starts_with('@') && !bound.contains(n) => n.clone(),
        E::Select(inner) => select_path(inner, bound)?,
        _ => return None,
    };
    Some(format!("{base}.{}", sel.field))
}

/// The variables `e` reads that no comprehension (`l.all(x, ...)`) binds.
fn free_names(e: &cel::common::ast::IdedExpr, bound: &mut Vec<String>, out: &mut Vec<String>) {
    use cel::common::ast::{EntryExpr, Expr as E};
    match &e.expr {
        E::Ident(n) => {
            if !n.starts_with('@') && !bound.contains(n) {
                out.push(n.clone());
            }
        }
        E::Call(c) => {
            if let Some(t) = &c.target {
                free_names(t, bound, out);
            }
            for a in &c.args {
                free_names(a, bound, out);
            }
        }
        E::Comprehension(c) => {
            free_names(&c.iter_range, bound, out);
            let n = bound.len();
            bound.push(c.accu_var.clone());
            free_names(&c.accu_init, bound, out);
            bound.push(c.iter_var.clone());
            bound.extend(c.iter_var2.iter().cloned());
            free_names(&c.loop_cond, bound, out);
            free_names(&c.loop_step, bound, out);
            free_names(&c.result, bound, out);
            bound.truncate(n);
        }
        E::List(l) => {
            for x in &l.elements {
                free_names(x, bound, out);
            }
        }
        E::Map(m) => {
            for en in &m.entries {
                if let EntryExpr::MapEntry(me) = &en.expr {
                    free_names(&me.key, bound, out);
                    free_names(&me.value, bound, out);
                }
            }
        }
        E::Struct(st) => {
            for en in &st.entries {
                match &en.expr {
                    EntryExpr::StructField(f) => free_names(&f.value, bound, out),
                    EntryExpr::MapEntry(me) => {
                        free_names(&me.key, bound, out);
                        free_names(&me.value, bound, out);
                    }
                }
            }
        }
        E::Select(sel) => free_names(&sel.operand, bound, out),
        E::Literal(_) | E::Unspecified => {}
    }
}

/// What kind of value a place needs.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Want {
    /// Any value (a parameter, an assignment).
    Any,
    /// A condition.
    Bool,
    /// A whole number (a repeat count).
    Int,
    /// A list (a loop's items).
    List,
}

impl Want {
    fn accepts(self, v: &cel::Value) -> bool {
        match self {
            Want::Any => true,
            Want::Bool => matches!(v, cel::Value::Bool(_)),
            Want::Int => matches!(v, cel::Value::Int(_) | cel::Value::UInt(_)),
            Want::List => matches!(v, cel::Value::List(_)),
        }
    }

    fn describe(self) -> &'static str {
        match self {
            Want::Any => "a value",
            Want::Bool => "true or false",
            Want::Int => "a whole number",
            Want::List => "a list",
        }
    }
}

impl Expr {
    /// A type error with the types of what the expression reads, and the
    /// int/double hint when both are in play.
    fn with_types(&self, samples: &BTreeMap<String, Value>, msg: String) -> String {
        let mut kinds = Vec::new();
        let mut ints = false;
        let mut doubles = self
            .source
            .as_bytes()
            .windows(3)
            .any(|w| w[0].is_ascii_digit() && w[1] == b'.' && w[2].is_ascii_digit());
        for n in self.names.iter() {
            if let Some(v) = samples.get(n) {
                let c = to_cel(v);
                kinds.push(format!("`{n}` is {}", type_name(&c)));
                leaf_kinds(v, &mut ints, &mut doubles);
            }
        }
        let mut out = if msg == "No such overload" {
            "an operator or function does not apply to these types".to_owned()
        } else {
            msg
        };
        if !kinds.is_empty() {
            out = format!("{out} ({})", kinds.join(", "));
        }
        if ints && doubles && !out.contains("does not mix") {
            out.push_str("; CEL does not mix int and double in arithmetic: write `2.0` for a double, or `double(n)`");
        }
        out
    }
}

/// Whether a value holds whole numbers and numbers with a point.
fn leaf_kinds(v: &Value, ints: &mut bool, doubles: &mut bool) {
    match v {
        Value::Number(n) if n.is_f64() => *doubles = true,
        Value::Number(_) => *ints = true,
        Value::Array(a) => a.iter().for_each(|x| leaf_kinds(x, ints, doubles)),
        Value::Object(m) => m.values().for_each(|x| leaf_kinds(x, ints, doubles)),
        _ => {}
    }
}

/// CEL's error in words a mission writer reads.
fn describe(e: &ExecutionError) -> String {
    match e {
        ExecutionError::NoSuchKey(k) => format!("no field `{k}`"),
        ExecutionError::UndeclaredReference(n) => match n.rsplit_once('.') {
            // A flattened field selection the value does not have.
            Some((_, field)) => format!("no field `{field}`"),
            None => format!("unknown name `{n}`"),
        },
        ExecutionError::UnsupportedBinaryOperator(op, a, b) => {
            let (a, b) = (type_name(a), type_name(b));
            if (a == "an int" && b == "a double") || (a == "a double" && b == "an int") {
                format!("`{op}` between {a} and {b}: CEL does not mix int and double in arithmetic")
            } else {
                format!("`{op}` does not apply to {a} and {b}")
            }
        }
        ExecutionError::ValuesNotComparable(a, b) => {
            format!("{} and {} cannot be compared", type_name(a), type_name(b))
        }
        ExecutionError::UnsupportedUnaryOperator(op, a) => format!("`{op}` does not apply to {}", type_name(a)),
        ExecutionError::IndexOutOfBounds(i) => format!("index {} is out of range", short(i)),
        ExecutionError::UnexpectedType { got, want } => format!("expected {want}, found {got}"),
        other => other.to_string(),
    }
}

fn short(v: &cel::Value) -> String {
    from_cel(v).map_or_else(|_| format!("{v:?}"), |j| j.to_string())
}

/// The CEL type of a value, with its article.
pub fn type_name(v: &cel::Value) -> &'static str {
    match v {
        cel::Value::List(_) => "a list",
        cel::Value::Map(_) => "a map",
        cel::Value::Function(..) => "a function",
        cel::Value::Int(_) | cel::Value::UInt(_) => "an int",
        cel::Value::Float(_) => "a double",
        cel::Value::String(_) => "a string",
        cel::Value::Bytes(_) => "bytes",
        cel::Value::Bool(_) => "a bool",
        cel::Value::Null => "null",
        _ => "an opaque value",
    }
}

/// A JSON value as CEL's: whole numbers written without a point are `int`,
/// other numbers `double`.
pub fn to_cel(v: &Value) -> cel::Value {
    match v {
        Value::Null => cel::Value::Null,
        Value::Bool(b) => cel::Value::Bool(*b),
        Value::Number(n) => match n.as_i64() {
            Some(i) => cel::Value::Int(i),
            None => match n.as_u64() {
                Some(u) => cel::Value::UInt(u),
                None => cel::Value::Float(n.as_f64().unwrap_or(f64::NAN)),
            },
        },
        Value::String(s) => cel::Value::String(Arc::new(s.clone())),
        Value::Array(a) => cel::Value::List(Arc::new(a.iter().map(to_cel).collect())),
        Value::Object(m) => {
            let map: std::collections::HashMap<Key, cel::Value> = m
                .iter()
                .map(|(k, v)| (Key::String(Arc::new(k.clone())), to_cel(v)))
                .collect();
            cel::Value::Map(Map { map: Arc::new(map) })
        }
    }
}

/// A CEL value as JSON (maps with sorted keys).
pub fn from_cel(v: &cel::Value) -> Result<Value, EvalError> {
    Ok(match v {
        cel::Value::Null => Value::Null,
        cel::Value::Bool(b) => Value::Bool(*b),
        cel::Value::Int(i) => Value::from(*i),
        cel::Value::UInt(u) => Value::from(*u),
        cel::Value::Float(f) => serde_json::Number::from_f64(*f)
            .map(Value::Number)
            .ok_or_else(|| EvalError::NotJson(f.to_string()))?,
        cel::Value::String(s) => Value::String(s.to_string()),
        cel::Value::List(l) => Value::Array(l.iter().map(from_cel).collect::<Result<_, _>>()?),
        cel::Value::Map(m) => {
            let mut out = serde_json::Map::new();
            let mut entries: Vec<(&Key, &cel::Value)> = m.map.iter().collect();
            entries.sort_by_key(|(k, _)| key_text(k));
            for (k, v) in entries {
                out.insert(key_text(k), from_cel(v)?);
            }
            Value::Object(out)
        }
        other => return Err(EvalError::NotJson(format!("{other:?}"))),
    })
}

fn key_text(k: &Key) -> String {
    match k {
        Key::String(s) => s.to_string(),
        Key::Int(i) => i.to_string(),
        Key::Uint(u) => u.to_string(),
        Key::Bool(b) => b.to_string(),
    }
}

/// A sample value of a JSON Schema's shape, for [`Expr::check`]: numbers
/// `0.0` (`0` for integers), strings empty, lists of one sample item,
/// mappings with their listed properties. `None` when the schema does not
/// close the shape (a mapping that may hold other keys, a list of anything):
/// expressions reading such an entry are not checked.
pub fn sample_of(schema: &Value) -> Option<Value> {
    sample_depth(schema, 0)
}

fn sample_depth(schema: &Value, depth: u32) -> Option<Value> {
    if depth > 8 {
        return None;
    }
    let ty = match schema.get("type") {
        Some(Value::String(t)) => t.as_str(),
        Some(Value::Array(ts)) => ts.iter().filter_map(Value::as_str).find(|t| *t != "null")?,
        _ => {
            return schema
                .get("const")
                .cloned()
                .or_else(|| schema.get("enum").and_then(|e| e.get(0)).cloned())
                .or_else(|| {
                    schema
                        .get("anyOf")
                        .or_else(|| schema.get("oneOf"))
                        .and_then(Value::as_array)
                        .and_then(|alts| alts.iter().find_map(|a| sample_depth(a, depth + 1)))
                });
        }
    };
    Some(match ty {
        "boolean" => Value::Bool(false),
        "integer" => Value::from(0),
        "number" => Value::from(0.0),
        "string" => schema
            .get("enum")
            .and_then(|e| e.get(0))
            .cloned()
            .unwrap_or_else(|| Value::String(String::new())),
        "array" => match schema.get("items").and_then(|i| sample_depth(i, depth + 1)) {
            Some(item) => Value::Array(vec![item]),
            None => return None,
        },
        "object" => {
            let mut out = serde_json::Map::new();
            if let Some(props) = schema.get("properties").and_then(Value::as_object) {
                for (k, s) in props {
                    out.insert(k.clone(), sample_depth(s, depth + 1)?);
                }
            }
            let closed = schema.get("additionalProperties") == Some(&Value::Bool(false));
            if !closed {
                return None;
            }
            Value::Object(out)
        }
        "null" => Value::Null,
        _ => return None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn board(v: Value) -> BTreeMap<String, Value> {
        v.as_object()
            .unwrap()
            .iter()
            .map(|(k, v)| (k.clone(), v.clone()))
            .collect()
    }

    /// Wherever the quick form gives a value, CEL gives the same; where
    /// CEL would refuse or might differ, it gives none.
    #[test]
    fn quick_conditions_agree_with_cel() {
        let boards = [
            json!({"b": 0.8, "n": 3, "s": "dock", "t": true, "f": false, "pose": {"x": 1.5, "y": -2},
                   "big": 18_446_744_073_709_551_615_u64, "l": [1, 2], "nul": null, "z": 0.0, "i0": 0}),
            json!({}),
            json!({"now": 5, "b": 0.1, "n": -7, "s": "", "t": false, "f": true, "pose": {"x": 9}}),
        ];
        let exprs = [
            "b >= 0.2",
            "b < 0.2",
            "n > 2",
            "n == 3",
            "n == 3.0",
            "b == 0.8",
            "n != 2",
            "s == \"dock\"",
            "s < \"e\"",
            "s == 1",
            "t",
            "!t",
            "f || t",
            "t && f",
            "pose.x < 3.0 && !f",
            "pose.y == -2",
            "pose.q > 1",
            "big > 1",
            "l == 1",
            "nul == null",
            "n > 1.5",
            "1.5 < n",
            "b > n",
            "missing > 1",
            "now > 1.0",
            "now > 1",
            "t == true",
            "z == 0",
            "i0 == 0.0",
            "t < f",
            "b >= 0.2 && missing",
            "n",
            "s",
            "pose.x >= pose.y",
            "n <= 3 || s != \"x\"",
            "n <= 3",
            "b >= 0.8",
            "n >= 3",
            "b <= 0.8",
        ];
        let (mut quick, mut all) = (0, 0);
        for b in &boards {
            let bb = board(b.clone());
            for src in exprs {
                let e = Expr::parse(src).unwrap();
                all += 1;
                let Some(v) = e.quick.as_ref().and_then(|q| q.eval(&bb, &e.names, &e.keys, 2.0)) else {
                    continue;
                };
                quick += 1;
                let cel = e.eval_cel(&bb, 2.0);
                assert!(
                    matches!(cel, Ok(cel::Value::Bool(c)) if c == v),
                    "`{src}` on {b}: quick {v}, CEL {cel:?}"
                );
            }
        }
        // Most take the quick path on the two boards that have the
        // entries (none can on the empty one).
        assert!(quick >= 40, "{quick} of {all}");
        let b = board(json!({"battery": 0.8, "pose": {"x": 1.5}}));
        let e = Expr::parse("battery >= 0.2 && pose.x < 3.0").unwrap();
        assert_eq!(
            e.quick.as_ref().and_then(|q| q.eval(&b, &e.names, &e.keys, 0.0)),
            Some(true)
        );
    }

    #[test]
    fn reads_fields_indices_and_sizes() {
        let b = board(json!({"wps": [{"x": 1.5}, {"x": 2.5}], "i": 1, "battery": 0.4}));
        assert_eq!(Expr::parse("wps[i].x").unwrap().eval(&b, 0.0).unwrap(), json!(2.5));
        assert!(
            Expr::parse("size(wps) == 2 && battery >= 0.2")
                .unwrap()
                .eval_bool(&b, 0.0)
                .unwrap()
        );
        assert!(!Expr::parse("battery < 0.2").unwrap().eval_bool(&b, 0.0).unwrap());
        assert_eq!(Expr::parse("i + 1").unwrap().eval(&b, 0.0).unwrap(), json!(2));
        let e = Expr::parse("wps[i].x > battery && i < 3").unwrap();
        assert_eq!(e.names(), ["battery", "i", "wps"]);
        let e = Expr::parse("wps.all(w, w.x > battery)").unwrap();
        assert_eq!(e.names(), ["battery", "wps"]);
        assert!(e.eval_bool(&b, 0.0).unwrap());
    }

    #[test]
    fn a_missing_entry_is_named() {
        let b = board(json!({"a": 1}));
        let e = Expr::parse("a + b").unwrap();
        assert_eq!(e.eval(&b, 0.0), Err(EvalError::Missing("b".into())));
    }

    #[test]
    fn a_parse_error_is_an_error_not_a_panic() {
        for bad in ["", "a +", "((", "a ? b", "\"open"] {
            assert!(Expr::parse(bad).is_err(), "{bad}");
        }
    }

    #[test]
    fn type_errors_are_found_on_samples() {
        let s = board(json!({"wp": {"x": 1.0, "y": 2.0}, "n": 3, "speed": 0.5, "name": "a"}));
        assert!(Expr::parse("wp.x + 1.0").unwrap().check(&s, Want::Any).is_ok());
        let e = Expr::parse("wp.z > 0.0").unwrap().check(&s, Want::Bool).unwrap_err();
        assert!(e.contains("no field `z`"), "{e}");
        let e = Expr::parse("n * speed").unwrap().check(&s, Want::Any).unwrap_err();
        assert!(e.contains("does not mix int and double"), "{e}");
        let e = Expr::parse("name + 1").unwrap().check(&s, Want::Any).unwrap_err();
        assert!(e.contains("does not apply") && e.contains("`name` is a string"), "{e}");
        let e = Expr::parse("n + 1").unwrap().check(&s, Want::Bool).unwrap_err();
        assert!(e.contains("true or false"), "{e}");
        // A value error a sample cannot predict passes.
        assert!(Expr::parse("10 / (n - 3)").unwrap().check(&s, Want::Any).is_ok());
    }

    #[test]
    fn samples_follow_the_schema() {
        let s = json!({"type": "object", "additionalProperties": false,
            "properties": {"x": {"type": "number"}, "tags": {"type": "array", "items": {"type": "string"}}}});
        assert_eq!(sample_of(&s), Some(json!({"x": 0.0, "tags": [""]})));
        assert_eq!(sample_of(&json!({"type": "object"})), None);
    }

    #[test]
    fn values_round_trip() {
        let v = json!({"a": [1, 2.5, "s", null, true], "b": {"c": -3}});
        assert_eq!(from_cel(&to_cel(&v)).unwrap(), v);
    }
}
