//! Checks mission parameter values against a skill's JSON Schema.
//!
//! This covers the subset of JSON Schema that `schemars` emits for serde
//! parameter structs (type, properties, required, additionalProperties,
//! items, enum/const, numeric bounds and integer formats, `$ref` into
//! `$defs`, anyOf/oneOf/allOf). It works on the located YAML tree, so every
//! problem is reported at the node that causes it, and it defers blackboard
//! references (`$name`), whose values only exist at run time, to a type
//! check against whatever provides them.

use crate::model::raw::Spanned;
use serde_json::Value;

use crate::model::diag::{Pos, did_you_mean, list};
use crate::model::raw::{SValue, pos};

/// A parameter value problem.
#[derive(Debug, Clone)]
pub struct Issue {
    /// Where.
    pub pos: Pos,
    /// YAML path.
    pub path: String,
    /// What.
    pub message: String,
    /// Hint.
    pub help: Option<String>,
}

/// A blackboard reference met while checking, with the schema its value
/// must satisfy.
#[derive(Debug, Clone)]
pub struct RefUse {
    /// The entry name (first segment of `$name.field`).
    pub key: String,
    /// The full reference without `$`.
    pub full: String,
    /// Where it is written.
    pub pos: Pos,
    /// YAML path.
    pub path: String,
    /// The (resolved) schema at that place; `None` when unconstrained.
    pub schema: Option<Value>,
    /// `${...}`: the expression (its names are the entries it reads; `key`
    /// and `full` are then its source).
    pub expr: Option<crate::model::expr::Expr>,
}

/// If `s` is an expression (`${...}`), its source.
pub fn as_expression(s: &str) -> Option<&str> {
    s.strip_prefix("${")?.strip_suffix('}')
}

/// A reference met with no schema to check it against: its entries must
/// still be provided (inside an unconstrained parameter, a list, a map).
pub fn collect_refs(node: &Spanned<SValue>, path: &str, refs: &mut Vec<RefUse>) {
    match &node.value {
        SValue::Str(text) => {
            if let Some(r) = ref_use(text, node.pos, path, None) {
                refs.push(r);
            }
        }
        SValue::Seq(items) => {
            for (i, it) in items.iter().enumerate() {
                collect_refs(it, &format!("{path}[{i}]"), refs);
            }
        }
        SValue::Map(m) => {
            for (k, v) in &m.0 {
                collect_refs(v, &format!("{path}.{}", k.value), refs);
            }
        }
        _ => {}
    }
}

/// The reference or expression `text` stands for, if any. A `${...}` that
/// does not parse is returned with `expr: None` and `key` empty: the
/// builder reports it.
pub fn ref_use(text: &str, pos: Pos, path: &str, schema: Option<Value>) -> Option<RefUse> {
    if let Some(src) = as_expression(text) {
        let expr = crate::model::expr::Expr::parse(src).ok();
        return Some(RefUse {
            key: String::new(),
            full: src.to_owned(),
            pos,
            path: path.to_owned(),
            schema,
            expr,
        });
    }
    let r = as_reference(text)?;
    Some(RefUse {
        key: crate::model::mission::ref_path(r).next().unwrap_or(r).to_owned(),
        full: r.to_owned(),
        pos,
        path: path.to_owned(),
        schema,
        expr: None,
    })
}

/// If `s` is a blackboard reference (`$name` or `$name.field`), the
/// reference without the `$`.
pub fn as_reference(s: &str) -> Option<&str> {
    let r = s.strip_prefix('$')?;
    if r.starts_with('$') {
        return None;
    }
    // `name`, then `.field`, `.0` or `[0]` segments.
    let name = |seg: &str| {
        let mut c = seg.chars();
        c.next().is_some_and(|f| f.is_ascii_alphabetic() || f == '_')
            && c.all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '-')
    };
    let index = |seg: &str| !seg.is_empty() && seg.bytes().all(|b| b.is_ascii_digit());
    let (head, mut rest) = match r.find(['.', '[']) {
        Some(i) => (&r[..i], &r[i..]),
        None => (r, ""),
    };
    if !name(head) {
        return None;
    }
    while !rest.is_empty() {
        if let Some(after) = rest.strip_prefix('[') {
            let close = after.find(']')?;
            if !index(&after[..close]) {
                return None;
            }
            rest = &after[close + 1..];
        } else {
            let after = rest.strip_prefix('.')?;
            let end = after.find(['.', '[']).unwrap_or(after.len());
            let seg = &after[..end];
            if !name(seg) && !index(seg) {
                return None;
            }
            rest = &after[end..];
        }
    }
    Some(r)
}

/// A checker bound to one schema document (for `$ref` resolution).
#[derive(Debug)]
pub struct Checker<'a> {
    root: &'a Value,
}

impl<'a> Checker<'a> {
    /// A checker for `root` (a full schema document).
    pub fn new(root: &'a Value) -> Self {
        Self { root }
    }

    /// Follows `$ref` chains into `$defs` / `definitions`.
    pub fn resolve<'s>(&'s self, mut schema: &'s Value) -> &'s Value {
        for _ in 0..32 {
            let Some(r) = schema.get("$ref").and_then(Value::as_str) else {
                return schema;
            };
            let target = r
                .strip_prefix("#/")
                .map(|p| p.split('/').try_fold(self.root, |v, seg| v.get(seg)));
            match target {
                Some(Some(t)) => schema = t,
                _ => return schema,
            }
        }
        schema
    }

    /// The property schemas of an object schema, following `$ref`/`allOf`.
    pub fn properties(&self, schema: &Value) -> Vec<(String, Value)> {
        let s = self.resolve(schema);
        let mut out: Vec<(String, Value)> = s
            .get("properties")
            .and_then(Value::as_object)
            .map(|m| m.iter().map(|(k, v)| (k.clone(), v.clone())).collect())
            .unwrap_or_default();
        if let Some(all) = s.get("allOf").and_then(Value::as_array) {
            for sub in all {
                out.extend(self.properties(sub));
            }
        }
        out
    }

    /// Required property names of an object schema.
    pub fn required(&self, schema: &Value) -> Vec<String> {
        let s = self.resolve(schema);
        s.get("required")
            .and_then(Value::as_array)
            .map(|a| a.iter().filter_map(|v| v.as_str().map(str::to_owned)).collect())
            .unwrap_or_default()
    }

    /// Whether an object schema accepts keys it does not list.
    pub fn open(&self, schema: &Value) -> bool {
        let s = self.resolve(schema);
        !matches!(s.get("additionalProperties"), Some(Value::Bool(false)))
            && !matches!(s.get("unevaluatedProperties"), Some(Value::Bool(false)))
    }

    /// Whether a *results* schema returns keys it does not list. A results
    /// struct lists everything it returns (schemars omits
    /// `additionalProperties` for it); only a map type says
    /// `additionalProperties: true` (or gives a value schema).
    pub fn returns_unlisted(&self, schema: &Value) -> bool {
        self.resolve(schema)
            .get("additionalProperties")
            .is_some_and(|a| a != &Value::Bool(false))
    }

    /// The JSON types a schema admits (`None` when unconstrained).
    pub fn types(&self, schema: &Value) -> Option<Vec<String>> {
        let s = self.resolve(schema);
        if let Some(t) = s.get("type") {
            return match t {
                Value::String(x) => Some(vec![x.clone()]),
                Value::Array(a) => Some(a.iter().filter_map(|v| v.as_str().map(str::to_owned)).collect()),
                _ => None,
            };
        }
        for key in ["anyOf", "oneOf"] {
            if let Some(branches) = s.get(key).and_then(Value::as_array) {
                let mut all = Vec::new();
                for b in branches {
                    all.extend(self.types(b)?);
                }
                return Some(all);
            }
        }
        if let Some(e) = s.get("enum").and_then(Value::as_array) {
            return Some(e.iter().map(|v| json_type(v).to_owned()).collect());
        }
        None
    }

    /// A short description of what a schema accepts, for messages.
    pub fn describe(&self, schema: &Value) -> String {
        let s = self.resolve(schema);
        if let Some(e) = s.get("enum").and_then(Value::as_array) {
            return format!(
                "one of {}",
                list(e.iter().map(|v| v.to_string().trim_matches('"').to_owned()))
            );
        }
        if let Some(c) = s.get("const") {
            return format!("exactly {c}");
        }
        match self.types(s) {
            Some(t) if !t.is_empty() => {
                let t: Vec<String> = t
                    .iter()
                    .filter(|x| *x != "null")
                    .map(|x| match x.as_str() {
                        "array" => match s.get("items") {
                            Some(items) => format!("a list of {}", self.describe(items)),
                            None => "a list".to_owned(),
                        },
                        "object" => "a mapping".to_owned(),
                        "integer" => "an integer".to_owned(),
                        "number" => "a number".to_owned(),
                        "string" => "a string".to_owned(),
                        "boolean" => "a boolean".to_owned(),
                        other => other.to_owned(),
                    })
                    .collect();
                let nullable = t.len() < self.types(s).map_or(0, |v| v.len());
                let mut d = t.join(" or ");
                if nullable {
                    d.push_str(" (or null)");
                }
                d
            }
            _ => "any value".to_owned(),
        }
    }

    /// Checks `node` against `schema`, collecting problems and references.
    pub fn check(
        &self,
        schema: &Value,
        node: &Spanned<SValue>,
        path: &str,
        issues: &mut Vec<Issue>,
        refs: &mut Vec<RefUse>,
    ) {
        let s = self.resolve(schema);
        let p = pos(node);
        let issue = |message: String| Issue {
            pos: p,
            path: path.to_owned(),
            message,
            help: None,
        };
        if let SValue::Str(text) = &node.value
            && let Some(r) = ref_use(text, p, path, Some(s.clone()))
        {
            refs.push(r);
            return;
        }
        match s {
            Value::Bool(true) => {
                collect_refs(node, path, refs);
                return;
            }
            Value::Bool(false) => {
                issues.push(issue("no value is allowed here".to_owned()));
                return;
            }
            Value::Object(_) => {}
            _ => {
                collect_refs(node, path, refs);
                return;
            }
        }
        if let Some(all) = s.get("allOf").and_then(Value::as_array) {
            for sub in all {
                self.check(sub, node, path, issues, refs);
            }
        }
        for key in ["anyOf", "oneOf"] {
            if let Some(branches) = s.get(key).and_then(Value::as_array) {
                self.check_branches(s, branches, node, path, issues, refs);
            }
        }
        if let Some(types) = self.types_here(s)
            && !types.iter().any(|t| kind_matches(t, &node.value))
        {
            issues.push(issue(format!(
                "expected {}, found {}",
                self.describe(s),
                show(&node.value)
            )));
            return;
        }
        if let Some(e) = s.get("enum").and_then(Value::as_array) {
            let v = node.value.to_json();
            if !e.contains(&v) {
                let mut i = issue(format!("{} is not {}", show(&node.value), self.describe(s)));
                if let SValue::Str(t) = &node.value {
                    let names: Vec<&str> = e.iter().filter_map(Value::as_str).collect();
                    i.help = did_you_mean(t, names).map(|m| format!("did you mean `{m}`?"));
                }
                issues.push(i);
            }
        }
        if let Some(c) = s.get("const")
            && &node.value.to_json() != c
        {
            issues.push(issue(format!("expected exactly {c}, found {}", show(&node.value))));
        }
        match &node.value {
            SValue::Int(_) | SValue::Float(_) => self.check_number(s, node, &issue, issues),
            SValue::Seq(items) => self.check_items(s, items, path, &issue, issues, refs),
            SValue::Map(m) => self.check_object(s, m, node, path, issues, refs),
            SValue::Str(t) => {
                let n = t.chars().count() as u64;
                if let Some(min) = s.get("minLength").and_then(Value::as_u64)
                    && n < min
                {
                    issues.push(issue(format!("expected at least {min} characters")));
                }
                if let Some(max) = s.get("maxLength").and_then(Value::as_u64)
                    && n > max
                {
                    issues.push(issue(format!("expected at most {max} characters")));
                }
            }
            _ => {}
        }
    }

    /// `anyOf` / `oneOf`: the node must fit one branch; when none fits,
    /// the problems of the branch it came closest to (or one line, when
    /// every branch failed at the node itself).
    fn check_branches(
        &self,
        s: &Value,
        branches: &[Value],
        node: &Spanned<SValue>,
        path: &str,
        issues: &mut Vec<Issue>,
        refs: &mut Vec<RefUse>,
    ) {
        let p = pos(node);
        let mut best: Option<(Vec<Issue>, Vec<RefUse>)> = None;
        for b in branches {
            let (mut i, mut r) = (Vec::new(), Vec::new());
            self.check(b, node, path, &mut i, &mut r);
            if i.is_empty() {
                refs.extend(r);
                best = None;
                break;
            }
            if best.as_ref().is_none_or(|(bi, _)| i.len() < bi.len()) {
                best = Some((i, r));
            }
        }
        if let Some((i, _)) = best {
            if branches.len() > 1 && i.iter().all(|x| x.pos == p) {
                issues.push(Issue {
                    pos: p,
                    path: path.to_owned(),
                    message: format!("expected {}, found {}", self.describe(s), node.value.kind()),
                    help: None,
                });
            } else {
                issues.extend(i);
            }
        }
    }

    /// A list's items and its length.
    fn check_items(
        &self,
        s: &Value,
        items: &[Spanned<SValue>],
        path: &str,
        issue: &dyn Fn(String) -> Issue,
        issues: &mut Vec<Issue>,
        refs: &mut Vec<RefUse>,
    ) {
        if let Some(item_schema) = s.get("items") {
            for (i, it) in items.iter().enumerate() {
                self.check(item_schema, it, &format!("{path}[{i}]"), issues, refs);
            }
        } else {
            for (i, it) in items.iter().enumerate() {
                collect_refs(it, &format!("{path}[{i}]"), refs);
            }
        }
        let n = items.len() as u64;
        if let Some(min) = s.get("minItems").and_then(Value::as_u64)
            && n < min
        {
            issues.push(issue(format!("expected at least {min} items, found {n}")));
        }
        if let Some(max) = s.get("maxItems").and_then(Value::as_u64)
            && n > max
        {
            issues.push(issue(format!("expected at most {max} items, found {n}")));
        }
    }

    /// `type` of this schema node only (not of its anyOf branches, which
    /// are checked as branches).
    fn types_here(&self, s: &Value) -> Option<Vec<String>> {
        match s.get("type")? {
            Value::String(x) => Some(vec![x.clone()]),
            Value::Array(a) => Some(a.iter().filter_map(|v| v.as_str().map(str::to_owned)).collect()),
            _ => None,
        }
    }

    fn check_number(
        &self,
        s: &Value,
        node: &Spanned<SValue>,
        issue: &dyn Fn(String) -> Issue,
        issues: &mut Vec<Issue>,
    ) {
        let x = match node.value {
            SValue::Int(i) => i as f64,
            SValue::Float(f) => f,
            _ => return,
        };
        let bound = |k: &str| s.get(k).and_then(Value::as_f64);
        let (mut lo, mut hi) = (bound("minimum"), bound("maximum"));
        if let Some(f) = s.get("format").and_then(Value::as_str) {
            let (flo, fhi) = match f {
                "uint8" => (0.0, u8::MAX as f64),
                "uint16" => (0.0, u16::MAX as f64),
                "uint32" | "uint" => (0.0, u32::MAX as f64),
                "uint64" => (0.0, u64::MAX as f64),
                "int8" => (i8::MIN as f64, i8::MAX as f64),
                "int16" => (i16::MIN as f64, i16::MAX as f64),
                "int32" | "int" => (i32::MIN as f64, i32::MAX as f64),
                _ => (f64::NEG_INFINITY, f64::INFINITY),
            };
            lo = Some(lo.map_or(flo, |l| l.max(flo)));
            hi = Some(hi.map_or(fhi, |h| h.min(fhi)));
        }
        if let Some(l) = lo
            && x < l
        {
            issues.push(issue(format!("{} is below the minimum {l}", show(&node.value))));
        }
        if let Some(h) = hi
            && x > h
        {
            issues.push(issue(format!("{} is above the maximum {h}", show(&node.value))));
        }
        if let Some(l) = bound("exclusiveMinimum")
            && x <= l
        {
            issues.push(issue(format!("{} must be greater than {l}", show(&node.value))));
        }
        if let Some(h) = bound("exclusiveMaximum")
            && x >= h
        {
            issues.push(issue(format!("{} must be less than {h}", show(&node.value))));
        }
    }

    fn check_object(
        &self,
        s: &Value,
        m: &crate::model::raw::SpannedMap<Spanned<SValue>>,
        node: &Spanned<SValue>,
        path: &str,
        issues: &mut Vec<Issue>,
        refs: &mut Vec<RefUse>,
    ) {
        let props = self.properties(s);
        let open = self.open(s);
        let extra = s.get("additionalProperties").filter(|v| v.is_object());
        for (k, v) in &m.0 {
            let sub = format!("{path}.{}", k.value);
            match props.iter().find(|(name, _)| *name == k.value) {
                Some((_, ps)) => self.check(ps, v, &sub, issues, refs),
                None if !open => {
                    let names: Vec<&str> = props.iter().map(|(n, _)| n.as_str()).collect();
                    issues.push(Issue {
                        pos: pos(k),
                        path: sub,
                        message: format!("unknown key `{}`", k.value),
                        help: Some(match did_you_mean(&k.value, names.iter().copied()) {
                            Some(m) => format!("did you mean `{m}`?"),
                            None => format!("expected one of {}", list(names)),
                        }),
                    });
                }
                None => {
                    let any = Value::Bool(true);
                    self.check(extra.unwrap_or(&any), v, &sub, issues, refs);
                }
            }
        }
        for r in self.required(s) {
            if m.get(&r).is_none() {
                let ty = props
                    .iter()
                    .find(|(n, _)| *n == r)
                    .map(|(_, ps)| format!(" ({})", self.describe(ps)))
                    .unwrap_or_default();
                issues.push(Issue {
                    pos: pos(node),
                    path: path.to_owned(),
                    message: format!("missing key `{r}`{ty}"),
                    help: None,
                });
            }
        }
    }

    /// Checks a plain JSON value (e.g. an initial blackboard value a
    /// reference points to) against `schema`; returns the first problem.
    pub fn check_json(&self, schema: &Value, value: &Value) -> Result<(), String> {
        let s = self.resolve(schema);
        match s {
            Value::Bool(false) => return Err("no value is allowed here".to_owned()),
            Value::Object(_) => {}
            _ => return Ok(()),
        }
        for key in ["anyOf", "oneOf"] {
            if let Some(branches) = s.get(key).and_then(Value::as_array)
                && !branches.iter().any(|b| self.check_json(b, value).is_ok())
            {
                return Err(format!("expected {}, found {}", self.describe(s), json_type(value)));
            }
        }
        if let Some(t) = self.types_here(s)
            && !t.iter().any(|t| json_kind_matches(t, value))
        {
            return Err(format!("expected {}, found {}", self.describe(s), json_type(value)));
        }
        if let Some(e) = s.get("enum").and_then(Value::as_array)
            && !e.contains(value)
        {
            return Err(format!("{value} is not {}", self.describe(s)));
        }
        match value {
            Value::Array(items) => {
                if let Some(is) = s.get("items") {
                    for it in items {
                        self.check_json(is, it)?;
                    }
                }
            }
            Value::Object(m) => {
                let props = self.properties(s);
                for (k, v) in m {
                    match props.iter().find(|(n, _)| n == k) {
                        Some((_, ps)) => self.check_json(ps, v)?,
                        None if !self.open(s) => return Err(format!("unknown key `{k}`")),
                        None => {}
                    }
                }
                for r in self.required(s) {
                    if !m.contains_key(&r) {
                        return Err(format!("missing key `{r}`"));
                    }
                }
            }
            _ => {}
        }
        Ok(())
    }
}

fn kind_matches(t: &str, v: &SValue) -> bool {
    matches!(
        (t, v),
        ("null", SValue::Null)
            | ("boolean", SValue::Bool(_))
            | ("integer", SValue::Int(_))
            | ("number", SValue::Int(_) | SValue::Float(_))
            | ("string", SValue::Str(_))
            | ("array", SValue::Seq(_))
            | ("object", SValue::Map(_))
    )
}

fn json_kind_matches(t: &str, v: &Value) -> bool {
    match (t, v) {
        ("null", Value::Null) | ("boolean", Value::Bool(_)) | ("string", Value::String(_)) => true,
        ("array", Value::Array(_)) | ("object", Value::Object(_)) => true,
        ("number", Value::Number(_)) => true,
        ("integer", Value::Number(n)) => n.is_i64() || n.is_u64(),
        _ => false,
    }
}

/// JSON type name of a value.
pub fn json_type(v: &Value) -> &'static str {
    match v {
        Value::Null => "null",
        Value::Bool(_) => "boolean",
        Value::Number(n) if n.is_i64() || n.is_u64() => "integer",
        Value::Number(_) => "number",
        Value::String(_) => "string",
        Value::Array(_) => "array",
        Value::Object(_) => "object",
    }
}

/// Whether a value of JSON type `have` can stand where one of `want` is
/// expected (an integer is a number).
pub fn type_fits(have: &str, want: &[String]) -> bool {
    want.iter().any(|w| w == have || (w == "number" && have == "integer"))
}

fn show(v: &SValue) -> String {
    match v {
        SValue::Str(s) => format!("string `{s}`"),
        SValue::Int(i) => format!("integer {i}"),
        SValue::Float(f) => format!("number {f}"),
        SValue::Bool(b) => format!("boolean {b}"),
        other => other.kind().to_owned(),
    }
}
