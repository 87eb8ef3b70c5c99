//! Building a checked [`Mission`] from the raw file, by concern:
//! [`machine`] (outcomes, states, reachability), [`state`] (what a state
//! runs, timeout, retry, transitions), [`concurrent`], [`skill_call`]
//! (parameters and results against the skill's manifest), and here the
//! mission itself and the blackboard references, checked once everything
//! that writes the blackboard is known.

mod bt;
mod concurrent;
mod flow;
mod machine;
mod scope;
mod skill_call;
mod state;

use std::collections::{BTreeMap, HashMap};
use std::path::Path;

use serde_json::Value;

use super::{Catalog, FORMAT_VERSION, Mission, valid_name};
use crate::model::diag::{Diagnostic, Pos, did_you_mean, list};
use crate::model::raw::{RawMission, Spanned, pos};
use crate::model::schema::{Checker, RefUse, type_fits};

/// A state's machine: its state names, their indices, its outcomes.
type Siblings<'a> = (&'a Vec<String>, &'a HashMap<&'a str, usize>, &'a Vec<String>);

/// Where a blackboard entry's value comes from.
#[derive(Debug, Clone)]
enum Provider {
    /// An initial value.
    Initial(Value),
    /// A skill result with this schema (`None`: unconstrained).
    Result(Option<Value>),
    /// An assignment's expression.
    Computed(crate::model::expr::Expr),
    /// Each item of a loop's list.
    ItemOf(crate::model::expr::Expr),
}

pub(super) struct Builder<'c> {
    catalog: Option<&'c dyn Catalog>,
    diags: Vec<Diagnostic>,
    provided: BTreeMap<String, Vec<Provider>>,
    refs: Vec<RefUse>,
    exprs: Vec<flow::ExprUse>,
    /// The file being built (includes are relative to it).
    file: std::path::PathBuf,
    /// The files including this one, outermost first (for cycles).
    stack: Vec<std::path::PathBuf>,
}

fn names(v: &Spanned<Vec<Spanned<String>>>) -> Vec<String> {
    v.value.iter().map(|s| s.value.clone()).collect()
}

impl<'c> Builder<'c> {
    /// A builder checking skills against `catalog` (none: structure only).
    pub(super) fn new(catalog: Option<&'c dyn Catalog>) -> Self {
        Self {
            catalog,
            diags: Vec::new(),
            provided: BTreeMap::new(),
            refs: Vec::new(),
            exprs: Vec::new(),
            file: std::path::PathBuf::new(),
            stack: Vec::new(),
        }
    }

    /// The diagnostics found, in the order of the file.
    pub(super) fn into_diagnostics(self) -> Vec<Diagnostic> {
        let mut diags = self.diags;
        diags.sort_by_key(|d| (d.pos.line, d.pos.col));
        diags
    }

    fn err(&mut self, pos: Pos, path: &str, msg: impl Into<String>) -> &mut Diagnostic {
        self.diags.push(Diagnostic::error(pos, path, msg));
        self.diags.last_mut().expect("just pushed")
    }

    pub(super) fn mission(&mut self, file: &Path, raw: RawMission) -> Mission {
        self.file = file.to_owned();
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
            d.help = Some(match did_you_mean(&w.value, names.iter().copied()) {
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
        // A file made to be included, run on its own: its inputs' defaults
        // are initial values; one without a default is given by `--set`.
        for (k, v) in raw.inputs.as_ref().map(|i| i.value.0.as_slice()).unwrap_or_default() {
            let value = v.value.to_json();
            let p = if value.is_null() {
                Provider::Result(None)
            } else {
                blackboard.push((k.value.clone(), value.clone()));
                Provider::Initial(value)
            };
            self.provided.entry(k.value.clone()).or_default().push(p);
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
        let link_grace = raw.link_grace.as_ref().and_then(|g| {
            if g.value.is_finite() && (0.0..=3600.0).contains(&g.value) {
                Some(std::time::Duration::from_secs_f64(g.value))
            } else {
                self.err(
                    pos(g),
                    "link_grace",
                    format!("link_grace must be 0 to 3600 seconds, not {}", g.value),
                )
                .help = Some("write the seconds a robot's link may be down, e.g. `link_grace: 3`".to_owned());
                None
            }
        });
        Mission {
            name,
            description: raw.description,
            simulator: raw.simulator.as_ref().map(|s| s.value.clone()),
            isolation: raw.isolation.as_ref().map(|s| s.value),
            link_grace,
            file: file.to_owned(),
            blackboard,
            success,
            root,
            structure: std::sync::OnceLock::new(),
        }
    }

    /// Every blackboard reference read somewhere: something must provide
    /// it, with a type that fits (its field or item, for `$wp.x` and
    /// `$wps[0]`; the value, for `${...}`).
    pub(super) fn check_refs(&mut self) {
        let refs = std::mem::take(&mut self.refs);
        for r in refs {
            if r.key.is_empty() {
                self.check_param_expr(&r);
                continue;
            }
            if !self.provided.contains_key(&r.key) {
                self.not_provided(&r.key, r.pos, &r.path, Some(&r.full));
                continue;
            }
            let Some(want) = &r.schema else { continue };
            let checker = Checker::new(want);
            let want_types = checker.types(want);
            let path: Vec<&str> = super::ref_path(&r.full).skip(1).collect();
            for p in self.provided[&r.key].clone() {
                let problem = match self.shape_at(&p, &path) {
                    Err(missing) => {
                        self.err(r.pos, &r.path, format!("`${}` has no value: {missing}", r.full));
                        break;
                    }
                    Ok(Shape::Value(v)) => checker.check_json(want, &v).err().map(|e| {
                        format!(
                            "{e} ({} {v})",
                            if path.is_empty() { "initial value" } else { "its value" }
                        )
                    }),
                    Ok(Shape::Schema(s)) => {
                        let have = Checker::new(&s).types(&s);
                        match (&have, &want_types) {
                            (Some(have), Some(want_t)) if !have.iter().any(|h| type_fits(h, want_t)) => Some(format!(
                                "expected {}, but what is written to it is {}",
                                checker.describe(want),
                                have.join(" or ")
                            )),
                            _ => None,
                        }
                    }
                    Ok(Shape::Unknown) => None,
                };
                if let Some(problem) = problem {
                    self.err(r.pos, &r.path, format!("`${}` has the wrong type: {problem}", r.full));
                    break;
                }
            }
        }
    }

    /// An entry read but never provided: a located error with a suggestion.
    fn not_provided(&mut self, key: &str, at: Pos, path: &str, full: Option<&str>) {
        let keys: Vec<&str> = self.provided.keys().map(String::as_str).collect();
        let help = match (did_you_mean(key, keys.iter().copied()), full) {
            (Some(k), Some(_)) => format!("did you mean `${k}`?"),
            (Some(k), None) => format!("did you mean `{k}`?"),
            (None, Some(full)) => format!(
                "give it an initial value under `blackboard:` or write it from a skill's `results:`; to pass the literal text, write `$${full}`"
            ),
            (None, None) => {
                "give it an initial value under `blackboard:`, or write it from a skill's `results:` or a `set:`"
                    .to_owned()
            }
        };
        self.err(
            at,
            path,
            format!("blackboard entry `{key}` is read here, but no initial value or state provides it"),
        )
        .help = Some(help);
    }

    /// What a provider gives at `path` below the entry: a value, a schema,
    /// or nothing known; `Err` when the path cannot be there.
    fn shape_at(&self, p: &Provider, path: &[&str]) -> Result<Shape, String> {
        let mut shape = match p {
            Provider::Initial(v) => Shape::Value(v.clone()),
            Provider::Result(Some(s)) => Shape::Schema(s.clone()),
            Provider::Result(None) => Shape::Unknown,
            Provider::Computed(_) | Provider::ItemOf(_) => match self.sample(p, 0) {
                Some(v) => Shape::Value(v),
                None => Shape::Unknown,
            },
        };
        for seg in path {
            shape = match shape {
                Shape::Unknown => return Ok(Shape::Unknown),
                Shape::Value(v) => {
                    let next = match &v {
                        Value::Array(items) => seg.parse::<usize>().ok().and_then(|i| items.get(i)),
                        Value::Object(m) => m.get(*seg),
                        _ => None,
                    };
                    match next {
                        Some(n) => Shape::Value(n.clone()),
                        None if v.is_array() && seg.parse::<usize>().is_ok() => Shape::Unknown,
                        None => return Err(missing_field(seg, &v)),
                    }
                }
                Shape::Schema(s) => {
                    let c = Checker::new(&s);
                    let here = c.resolve(&s).clone();
                    if seg.parse::<usize>().is_ok() && here.get("items").is_some() {
                        Shape::Schema(here["items"].clone())
                    } else if let Some((_, ps)) = c.properties(&here).into_iter().find(|(n, _)| n == seg) {
                        Shape::Schema(ps)
                    } else if c.open(&here) || here.get("type").is_none() {
                        Shape::Unknown
                    } else {
                        let names: Vec<String> = c.properties(&here).into_iter().map(|(n, _)| n).collect();
                        return Err(format!("it has no field `{seg}` (its fields: {})", list(&names)));
                    }
                }
            };
        }
        Ok(shape)
    }

    /// A sample value of what a provider writes, for checking expressions.
    fn sample(&self, p: &Provider, depth: u32) -> Option<Value> {
        if depth > 4 {
            return None;
        }
        match p {
            Provider::Initial(v) => Some(v.clone()),
            Provider::Result(Some(s)) => crate::model::expr::sample_of(s),
            Provider::Result(None) => None,
            Provider::Computed(e) => e.eval(&self.samples_for(e, depth + 1)?, 0.0).ok(),
            Provider::ItemOf(e) => match e.eval(&self.samples_for(e, depth + 1)?, 0.0).ok()? {
                Value::Array(items) => items.into_iter().next(),
                _ => None,
            },
        }
    }

    /// Samples of every entry `e` reads (the first provider's), or `None`
    /// when one is not known.
    fn samples_for(&self, e: &crate::model::expr::Expr, depth: u32) -> Option<BTreeMap<String, Value>> {
        let mut out = BTreeMap::new();
        for n in e.names() {
            let Some(providers) = self.provided.get(n) else {
                if n == crate::model::expr::NOW {
                    out.insert(n.clone(), Value::from(0.0));
                    continue;
                }
                return None;
            };
            let v = providers.iter().find_map(|p| self.sample(p, depth))?;
            out.insert(n.clone(), v);
        }
        Some(out)
    }

    /// Every expression: the entries it reads are provided, and on sample
    /// values it has the kind of value its place needs.
    pub(super) fn check_exprs(&mut self) {
        for u in std::mem::take(&mut self.exprs) {
            if let Some(missing) = u
                .expr
                .names()
                .iter()
                .find(|n| !self.provided.contains_key(*n) && *n != crate::model::expr::NOW)
            {
                self.not_provided(missing, u.pos, &u.path, None);
                continue;
            }
            if let Some(samples) = self.samples_for(&u.expr, 0)
                && let Err(e) = u.expr.check(&samples, u.want)
            {
                self.err(u.pos, &u.path, e);
            }
        }
    }

    /// `${...}` in a parameter: it parses, reads provided entries, and its
    /// value on samples fits the parameter's schema.
    fn check_param_expr(&mut self, r: &RefUse) {
        let Some(e) = &r.expr else {
            let msg = match crate::model::expr::Expr::parse(&r.full) {
                Err(m) => m,
                Ok(_) => "it cannot be read".to_owned(),
            };
            self.err(r.pos, &r.path, format!("`${{{}}}` is not an expression: {msg}", r.full));
            return;
        };
        if let Some(missing) = e
            .names()
            .iter()
            .find(|n| !self.provided.contains_key(*n) && *n != crate::model::expr::NOW)
        {
            self.not_provided(missing, r.pos, &r.path, None);
            return;
        }
        let Some(samples) = self.samples_for(e, 0) else { return };
        let value = match e.eval(&samples, 0.0) {
            Ok(v) => v,
            Err(_) => {
                if let Err(msg) = e.check(&samples, crate::model::expr::Want::Any) {
                    self.err(r.pos, &r.path, msg);
                }
                return;
            }
        };
        if let Some(want) = &r.schema
            && let Err(msg) = Checker::new(want).check_json(want, &value)
        {
            self.err(r.pos, &r.path, format!("`${{{}}}` has the wrong type: {msg}", r.full));
        }
    }
}

/// Why `seg` cannot be read from `v`.
fn missing_field(seg: &str, v: &Value) -> String {
    match v {
        Value::Object(m) => {
            let names: Vec<&str> = m.keys().map(String::as_str).collect();
            let help = did_you_mean(seg, names.iter().copied())
                .map(|n| format!("; did you mean `{n}`?"))
                .unwrap_or_default();
            format!("it has no field `{seg}` (its fields: {}){help}", list(&names))
        }
        Value::Array(_) => format!("`{seg}` is not an index of its list"),
        other => format!(
            "it is {}, which has no field `{seg}`",
            crate::model::schema::json_type(other)
        ),
    }
}

/// What is known of a value at a path below a blackboard entry.
enum Shape {
    /// A value (an initial one, or a sample).
    Value(Value),
    /// A schema.
    Schema(Value),
    /// Nothing.
    Unknown,
}
