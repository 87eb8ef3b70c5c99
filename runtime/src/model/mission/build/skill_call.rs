//! Skill calls: parameters and results checked against the skill's
//! manifest, blackboard references collected.

use mission_sdk::manifest::SkillManifest;
use serde_json::Value;

use super::{Builder, Provider};
use crate::model::diag::{Diagnostic, did_you_mean, list};
use crate::model::mission::{Param, SkillCall, valid_name};
use crate::model::raw::{RawState, SValue, Spanned, pos};
use crate::model::schema::{Checker, as_expression, as_reference};

impl<'c> Builder<'c> {
    /// A state's skill call, and the skill's outcomes (`None` when the
    /// skill is unknown or not checked).
    pub(super) fn skill_call(
        &mut self,
        ypath: &str,
        skill: &Spanned<String>,
        raw: &RawState,
    ) -> (SkillCall, Option<Vec<String>>) {
        let call = call_of(skill, raw);
        // Without a catalog (structure only), or for an unknown skill,
        // nothing about parameters, results or outcomes can be checked.
        let Some(m) = self.manifest_of(ypath, skill) else {
            for (_, v) in call.results.iter().chain(&call.feedback) {
                self.provided.entry(v.clone()).or_default().push(Provider::Result(None));
            }
            return (call, None);
        };
        self.check_params(ypath, skill, raw, m);
        let mut call = call;
        call.unlisted = self.check_results(ypath, raw, m).into();
        self.check_feedback(ypath, raw, m);
        (call, Some(m.outcomes.clone()))
    }

    /// The skill's manifest, borrowed from the catalog (the schemas are
    /// large); an error when the catalog has no such skill.
    fn manifest_of(&mut self, ypath: &str, skill: &Spanned<String>) -> Option<&'c SkillManifest> {
        let catalog = self.catalog?;
        let found = catalog.manifest(&skill.value);
        if found.is_none() {
            let names = catalog.skill_names();
            self.err(
                pos(skill),
                &format!("{ypath}.skill"),
                format!("unknown skill `{}`", skill.value),
            )
            .help = Some(match did_you_mean(&skill.value, names.iter().copied()) {
                Some(n) => format!("did you mean `{n}`?"),
                None if names.is_empty() => "no plugin is loaded; build the plugins or pass --plugins DIR".to_owned(),
                None => format!("loaded skills: {}; `mission skills` lists them", list(&names)),
            });
        }
        found
    }

    /// Parameters against the skill's schema; the blackboard references
    /// among them are kept, with their schema, for [`Builder::check_refs`].
    fn check_params(&mut self, ypath: &str, skill: &Spanned<String>, raw: &RawState, m: &SkillManifest) {
        let params = raw.params.as_ref();
        let checker = Checker::new(&m.params);
        let mut issues = Vec::new();
        let mut refs = Vec::new();
        // The `params` mapping (an empty one at the skill name when absent).
        let node = Spanned {
            value: SValue::Map(params.map(|p| p.value.clone()).unwrap_or_default()),
            pos: params.map_or(skill.pos, |p| p.pos),
        };
        checker.check(&m.params, &node, &format!("{ypath}.params"), &mut issues, &mut refs);
        for i in issues {
            let msg = if i.message.starts_with("unknown key") {
                i.message
                    .replacen("unknown key", &format!("skill `{}` has no parameter", m.name), 1)
            } else if i.message.starts_with("missing key") && i.path == format!("{ypath}.params") {
                i.message
                    .replacen("missing key", &format!("missing parameter for skill `{}`:", m.name), 1)
            } else {
                i.message
            };
            let mut d = Diagnostic::error(i.pos, i.path, msg);
            d.help = i.help;
            self.diags.push(d);
        }
        // Blackboard references get their schema from the skill; resolve
        // `$ref` against this skill's document now.
        for mut r in refs {
            r.schema = r.schema.map(|s| inline_refs(&m.params, &s));
            self.refs.push(r);
        }
    }

    /// The `results` mapping: each a result the skill returns, written to
    /// a valid blackboard key, which then has that result's schema.
    fn check_results(&mut self, ypath: &str, raw: &RawState, m: &SkillManifest) -> Vec<String> {
        let rchecker = Checker::new(&m.results);
        let rprops = rchecker.properties(&m.results);
        let ropen = rchecker.returns_unlisted(&m.results);
        let mut unlisted = Vec::new();
        let Some(rs) = &raw.results else { return unlisted };
        for (k, v) in &rs.value.0 {
            let schema = rprops
                .iter()
                .find(|(n, _)| *n == k.value)
                .map(|(_, s)| inline_refs(&m.results, s));
            if schema.is_none() && ropen {
                unlisted.push(k.value.clone());
            }
            if schema.is_none() && !ropen {
                let names: Vec<&str> = rprops.iter().map(|(n, _)| n.as_str()).collect();
                self.err(
                    pos(k),
                    &format!("{ypath}.results.{}", k.value),
                    format!("skill `{}` returns no result `{}`", m.name, k.value),
                )
                .help = Some(match did_you_mean(&k.value, names.iter().copied()) {
                    Some(n) => format!("did you mean `{n}`?"),
                    None => format!("its results are {}", list(names)),
                });
            }
            if !valid_name(&v.value) {
                self.err(
                    pos(v),
                    &format!("{ypath}.results.{}", k.value),
                    format!("invalid blackboard key `{}`", v.value),
                );
            }
            self.provided
                .entry(v.value.clone())
                .or_default()
                .push(Provider::Result(schema));
        }
        unlisted
    }
}

impl Builder<'_> {
    /// The `feedback` mapping: each a field of the skill's declared
    /// feedback, written to a valid blackboard key, which then has that
    /// field's schema.
    fn check_feedback(&mut self, ypath: &str, raw: &RawState, m: &SkillManifest) {
        let Some(fb) = &raw.feedback else { return };
        let declared = !m.feedback.is_null();
        let checker = Checker::new(&m.feedback);
        let props = if declared {
            checker.properties(&m.feedback)
        } else {
            Vec::new()
        };
        for (k, v) in &fb.value.0 {
            let kp = format!("{ypath}.feedback.{}", k.value);
            let schema = props
                .iter()
                .find(|(n, _)| *n == k.value)
                .map(|(_, s)| inline_refs(&m.feedback, s));
            if schema.is_none() {
                let names: Vec<&str> = props.iter().map(|(n, _)| n.as_str()).collect();
                self.err(
                    pos(k),
                    &kp,
                    format!("skill `{}` reports no feedback `{}`", m.name, k.value),
                )
                .help = Some(if !declared {
                    "it declares no feedback".to_owned()
                } else {
                    match did_you_mean(&k.value, names.iter().copied()) {
                        Some(n) => format!("did you mean `{n}`?"),
                        None => format!("its feedback fields are {}", list(names)),
                    }
                });
            }
            if !valid_name(&v.value) {
                self.err(pos(v), &kp, format!("invalid blackboard key `{}`", v.value));
            }
            self.provided
                .entry(v.value.clone())
                .or_default()
                .push(Provider::Result(schema));
        }
    }
}

/// The call as the executor makes it: parameters (constant ones encoded
/// once, here) and the results to keep.
fn call_of(skill: &Spanned<String>, raw: &RawState) -> SkillCall {
    let param = raw.params.as_ref().map_or(Param::Obj(Vec::new()), |p| {
        Param::Obj(
            p.value
                .0
                .iter()
                .map(|(k, v)| (k.value.clone(), to_param(&v.value)))
                .collect(),
        )
    });
    let pairs = |m: &Option<Spanned<crate::model::raw::SpannedMap<Spanned<String>>>>| -> Vec<(String, String)> {
        m.as_ref()
            .map(|r| {
                r.value
                    .0
                    .iter()
                    .map(|(k, v)| (k.value.clone(), v.value.clone()))
                    .collect()
            })
            .unwrap_or_default()
    };
    let results = pairs(&raw.results);
    let feedback = pairs(&raw.feedback);
    let constant_json = param
        .is_constant()
        .then(|| param.resolve(&std::collections::BTreeMap::new(), 0.0).ok())
        .flatten()
        .and_then(|v| serde_json::to_vec(&v).ok());
    SkillCall {
        skill: skill.value.clone(),
        params: param,
        results: results.into(),
        feedback: feedback.into(),
        unlisted: Box::default(),
        constant_json,
    }
}

/// Replaces `$ref`s inside `schema` with their targets in `root`, so the
/// schema stands alone (bounded depth, for recursive definitions).
fn inline_refs(root: &Value, schema: &Value) -> Value {
    fn go(root: &Value, v: &Value, depth: u32) -> Value {
        if depth > 16 {
            return Value::Bool(true);
        }
        match v {
            Value::Object(m) => {
                if let Some(r) = m.get("$ref").and_then(Value::as_str) {
                    let c = Checker::new(root);
                    let resolved = c.resolve(v);
                    if resolved.get("$ref").and_then(Value::as_str) == Some(r) {
                        return Value::Bool(true);
                    }
                    return go(root, resolved, depth + 1);
                }
                Value::Object(m.iter().map(|(k, x)| (k.clone(), go(root, x, depth + 1))).collect())
            }
            Value::Array(a) => Value::Array(a.iter().map(|x| go(root, x, depth + 1)).collect()),
            other => other.clone(),
        }
    }
    go(root, schema, 0)
}

pub(super) fn to_param(v: &SValue) -> Param {
    match v {
        SValue::Str(s) => {
            if let Some(r) = as_reference(s) {
                Param::Ref(r.to_owned())
            } else if let Some(e) = as_expression(s).and_then(|src| crate::model::expr::Expr::parse(src).ok()) {
                Param::Expr(e)
            } else {
                match s.strip_prefix("$$") {
                    Some(rest) => Param::Lit(Value::String(format!("${rest}"))),
                    None => Param::Lit(Value::String(s.clone())),
                }
            }
        }
        SValue::Seq(items) => {
            let ps: Vec<Param> = items.iter().map(|x| to_param(&x.value)).collect();
            if ps.iter().all(Param::is_constant) && !items.iter().any(|x| has_escape(&x.value)) {
                Param::Lit(v.to_json())
            } else {
                Param::List(ps)
            }
        }
        SValue::Map(m) => {
            let ps: Vec<(String, Param)> = m.0.iter().map(|(k, x)| (k.value.clone(), to_param(&x.value))).collect();
            if ps.iter().all(|(_, p)| p.is_constant()) && !m.0.iter().any(|(_, x)| has_escape(&x.value)) {
                Param::Lit(v.to_json())
            } else {
                Param::Obj(ps)
            }
        }
        other => Param::Lit(other.to_json()),
    }
}

fn has_escape(v: &SValue) -> bool {
    match v {
        SValue::Str(s) => s.starts_with("$$"),
        SValue::Seq(items) => items.iter().any(|x| has_escape(&x.value)),
        SValue::Map(m) => m.0.iter().any(|(_, x)| has_escape(&x.value)),
        _ => false,
    }
}
