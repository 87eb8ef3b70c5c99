//! Machines with their own blackboard: a nested machine that declares
//! `inputs` or `outputs`, and another file run as a machine (`include:`).
//! Each is built by a builder of its own, so what it reads must be its
//! inputs, its own entries or what its states write (nothing leaks in),
//! and then every key inside it is put under the machine's prefix (nothing
//! leaks out but its outputs).

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use serde_json::Value;

use super::{Builder, Provider};
use crate::model::diag::{Pos, Report, did_you_mean, list};
use crate::model::mission::{Body, Machine, Param, Scope, State, valid_name};
use crate::model::raw::{RawMachine, RawMission, RawState, SValue, Spanned, SpannedMap, pos};

/// A machine's declared interface.
#[derive(Debug, Default)]
struct Interface {
    /// Input, its default (`None`: must be given), where declared.
    inputs: Vec<(String, Option<Value>, Pos)>,
    /// Output, where declared.
    outputs: Vec<(String, Pos)>,
    /// The machine's own entries' initial values.
    locals: Vec<(String, Value)>,
}

impl<'c> Builder<'c> {
    /// A builder for a machine of `file` with its own blackboard.
    fn sub(&self, file: PathBuf) -> Builder<'c> {
        let mut b = Builder::new(self.catalog);
        b.stack = self.stack.clone();
        b.file = file;
        b
    }

    /// A state's nested machine: on the enclosing blackboard, or on its own
    /// when it declares `inputs` or `outputs`.
    pub(super) fn nested(&mut self, path: &str, ypath: &str, m: &Spanned<RawMachine>, raw: &RawState) -> Machine {
        let r = &m.value;
        if r.inputs.is_none() && r.outputs.is_none() {
            if let Some((k, _)) = r.blackboard.0.first() {
                self.err(pos(k), &format!("{ypath}.blackboard"), "a machine's own entries need `inputs` or `outputs`")
                    .help = Some("declare `inputs:` and `outputs:` (even empty, `outputs: []`): the machine then has a blackboard of its own".to_owned());
            }
            self.no_binding(ypath, raw);
            return self.machine(path, ypath, &r.outcomes, &r.initial, &r.states);
        }
        let mut sub = self.sub(self.file.clone());
        let iface = sub.declare(ypath, r.inputs.as_ref(), r.outputs.as_ref(), &r.blackboard);
        let mm = sub.machine(path, ypath, &r.outcomes, &r.initial, &r.states);
        sub.close(ypath, &iface);
        self.diags.extend(sub.diags);
        self.bind(path, ypath, mm, &iface, raw)
    }

    /// A state's `include:`: the file read and built as a machine with its
    /// own blackboard; its errors are reported in it, at the include site.
    pub(super) fn include(&mut self, path: &str, ypath: &str, inc: &Spanned<String>, raw: &RawState) -> Machine {
        let empty = Machine {
            path: path.to_owned(),
            initial: 0,
            states: Vec::new(),
            outcomes: Vec::new(),
            scope: None,
        };
        let at = pos(inc);
        let ip = format!("{ypath}.include");
        let file = self.file.parent().unwrap_or(Path::new(".")).join(&inc.value);
        let key = std::fs::canonicalize(&file).unwrap_or_else(|_| file.clone());
        if self.stack.contains(&key) || std::fs::canonicalize(&self.file).ok().as_ref() == Some(&key) {
            let mut chain: Vec<String> = self.stack.iter().map(|p| p.display().to_string()).collect();
            chain.push(key.display().to_string());
            self.err(at, &ip, format!("include cycle: `{}` includes itself", inc.value))
                .help = Some(format!("the chain: {}", chain.join(" -> ")));
            return empty;
        }
        let text = match std::fs::read_to_string(&file) {
            Ok(t) => t,
            Err(e) => {
                self.err(at, &ip, format!("cannot read `{}`: {e}", file.display())).help =
                    Some("the path is relative to this file".to_owned());
                return empty;
            }
        };
        let parsed = crate::model::yaml::parse(&text).and_then(|t| crate::model::yaml::from_node::<RawMission>(&t));
        let rm = match parsed {
            Ok(rm) => rm,
            Err(e) => {
                let d = crate::model::diag::Diagnostic::error(e.pos.unwrap_or(Pos::START), "", e.message);
                self.included_errors(at, &ip, &file, text, vec![d]);
                return empty;
            }
        };
        let mut sub = self.sub(file.clone());
        sub.stack.push(key);
        if rm.version.value != crate::model::mission::FORMAT_VERSION {
            sub.err(
                pos(&rm.version),
                "version",
                format!("unsupported mission format version {}", rm.version.value),
            );
        }
        let iface = sub.declare("", rm.inputs.as_ref(), rm.outputs.as_ref(), &rm.blackboard);
        let mm = sub.machine(path, "", &rm.outcomes, &rm.initial, &rm.states);
        sub.close("", &iface);
        if sub
            .diags
            .iter()
            .any(|d| d.severity == crate::model::diag::Severity::Error)
        {
            let diags = std::mem::take(&mut sub.diags);
            self.included_errors(at, &ip, &file, text, diags);
        }
        let mut mm = self.bind(path, ypath, mm, &iface, raw);
        if let Some(sc) = &mut mm.scope {
            sc.include = Some(inc.value.clone());
        }
        mm
    }

    /// An included file's errors, as one error at the include site that
    /// shows each in its file.
    fn included_errors(
        &mut self,
        at: Pos,
        ypath: &str,
        file: &Path,
        text: String,
        diags: Vec<crate::model::diag::Diagnostic>,
    ) {
        let n = diags
            .iter()
            .filter(|d| d.severity == crate::model::diag::Severity::Error)
            .count();
        let mut diagnostics: Vec<_> = diags
            .into_iter()
            .filter(|d| d.severity == crate::model::diag::Severity::Error)
            .collect();
        diagnostics.sort_by_key(|d| (d.pos.line, d.pos.col));
        let report = Report {
            file: file.to_owned(),
            source: text,
            diagnostics,
        };
        let s = if n == 1 { "" } else { "s" };
        self.err(
            at,
            ypath,
            format!("the included file `{}` has {n} error{s}", file.display()),
        )
        .help = Some(format!("fix them there:\n{}", report.to_string().trim_end()));
    }

    /// `inputs`, `outputs` and the machine's own entries, provided inside.
    fn declare(
        &mut self,
        ypath: &str,
        inputs: Option<&Spanned<SpannedMap<Spanned<SValue>>>>,
        outputs: Option<&Spanned<Vec<Spanned<String>>>>,
        locals: &SpannedMap<Spanned<SValue>>,
    ) -> Interface {
        let under = |k: &str| {
            if ypath.is_empty() {
                k.to_owned()
            } else {
                format!("{ypath}.{k}")
            }
        };
        let mut iface = Interface::default();
        for (k, v) in inputs.map(|i| i.value.0.as_slice()).unwrap_or_default() {
            self.check_key(k, &under("inputs"));
            let default = match &v.value {
                SValue::Null => None,
                other => Some(other.to_json()),
            };
            let p = match &default {
                Some(d) => Provider::Initial(d.clone()),
                None => Provider::Result(None),
            };
            self.provided.entry(k.value.clone()).or_default().push(p);
            iface.inputs.push((k.value.clone(), default, pos(k)));
        }
        for o in outputs.map(|o| o.value.as_slice()).unwrap_or_default() {
            self.check_key(o, &under("outputs"));
            iface.outputs.push((o.value.clone(), pos(o)));
        }
        for (k, v) in &locals.0 {
            self.check_key(k, &under("blackboard"));
            let value = v.value.to_json();
            self.provided
                .entry(k.value.clone())
                .or_default()
                .push(Provider::Initial(value.clone()));
            iface.locals.push((k.value.clone(), value));
        }
        iface
    }

    fn check_key(&mut self, k: &Spanned<String>, ypath: &str) {
        if !valid_name(&k.value) {
            self.err(
                pos(k),
                &format!("{ypath}.{}", k.value),
                format!("invalid blackboard key `{}`", k.value),
            );
        }
    }

    /// The machine's own checks once it is built: what it reads is
    /// provided inside, every output is written or given.
    fn close(&mut self, ypath: &str, iface: &Interface) {
        self.check_refs();
        self.check_exprs();
        for (o, at) in &iface.outputs {
            if !self.provided.contains_key(o) {
                let p = if ypath.is_empty() {
                    "outputs".to_owned()
                } else {
                    format!("{ypath}.outputs")
                };
                self.err(*at, &p, format!("output `{o}` is never written")).help = Some(
                    "write it from a state (`results:`, `set:`), or give it an initial value under `blackboard:`"
                        .to_owned(),
                );
            }
        }
    }

    /// A state without a machine of its own blackboard has no `inputs`
    /// or `outputs` to give.
    pub(super) fn no_binding(&mut self, ypath: &str, raw: &RawState) {
        if let Some(i) = &raw.inputs {
            self.err(
                pos(i),
                &format!("{ypath}.inputs"),
                "`inputs` are given to a machine that declares them, or to an `include:`",
            )
            .help = Some("declare `inputs:` in the machine".to_owned());
        }
        if let Some(o) = &raw.outputs {
            self.err(
                pos(o),
                &format!("{ypath}.outputs"),
                "`outputs` are taken from a machine that declares them, or from an `include:`",
            )
            .help = Some("declare `outputs:` in the machine".to_owned());
        }
    }

    /// Binds a machine with its own blackboard to the state that runs it:
    /// the inputs it is given (read here), where its outputs go; then
    /// every key inside is put under the machine's prefix.
    fn bind(&mut self, path: &str, ypath: &str, mut mm: Machine, iface: &Interface, raw: &RawState) -> Machine {
        let prefix = format!("{path}:");
        let declared: Vec<&str> = iface.inputs.iter().map(|(n, _, _)| n.as_str()).collect();
        let mut given = BTreeMap::new();
        for (k, v) in raw.inputs.as_ref().map(|i| i.value.0.as_slice()).unwrap_or_default() {
            let kp = format!("{ypath}.inputs.{}", k.value);
            if !declared.contains(&k.value.as_str()) {
                self.err(pos(k), &kp, format!("the machine has no input `{}`", k.value))
                    .help = Some(match did_you_mean(&k.value, declared.iter().copied()) {
                    Some(n) => format!("did you mean `{n}`?"),
                    None => format!("its inputs are {}", list(&declared)),
                });
                continue;
            }
            crate::model::schema::collect_refs(v, &kp, &mut self.refs);
            given.insert(k.value.clone(), super::skill_call::to_param(&v.value));
        }
        let mut scope = Scope {
            prefix: prefix.clone(),
            ..Scope::default()
        };
        for (name, default, _) in &iface.inputs {
            match (given.remove(name), default) {
                (Some(p), _) => scope.inputs.push((format!("{prefix}{name}"), p)),
                (None, Some(d)) => scope.defaults.push((format!("{prefix}{name}"), d.clone())),
                (None, None) => {
                    let at = raw.inputs.as_ref().map_or(Pos::START, pos);
                    let at = if at == Pos::START {
                        raw.include.as_ref().map_or(at, pos)
                    } else {
                        at
                    };
                    self.err(
                        at,
                        &format!("{ypath}.inputs"),
                        format!("input `{name}` has no default and is not given"),
                    )
                    .help = Some(format!("give it: `inputs: {{{name}: $entry}}`"));
                }
            }
        }
        for (name, v) in &iface.locals {
            scope.defaults.push((format!("{prefix}{name}"), v.clone()));
        }
        let outs: Vec<&str> = iface.outputs.iter().map(|(n, _)| n.as_str()).collect();
        let mut mapped: BTreeMap<&str, String> = BTreeMap::new();
        for (k, v) in raw.outputs.as_ref().map(|o| o.value.0.as_slice()).unwrap_or_default() {
            let kp = format!("{ypath}.outputs.{}", k.value);
            if !outs.contains(&k.value.as_str()) {
                self.err(pos(k), &kp, format!("the machine has no output `{}`", k.value))
                    .help = Some(match did_you_mean(&k.value, outs.iter().copied()) {
                    Some(n) => format!("did you mean `{n}`?"),
                    None => format!("its outputs are {}", list(&outs)),
                });
                continue;
            }
            if !valid_name(&v.value) {
                self.err(pos(v), &kp, format!("invalid blackboard key `{}`", v.value));
            }
            mapped.insert(
                outs.iter().find(|o| **o == k.value).copied().unwrap_or_default(),
                v.value.clone(),
            );
        }
        for o in outs {
            let to = mapped.remove(o).unwrap_or_else(|| o.to_owned());
            self.provided
                .entry(to.clone())
                .or_default()
                .push(Provider::Result(None));
            scope.outputs.push((format!("{prefix}{o}"), to));
        }
        for st in &mut mm.states {
            rename_state(st, &prefix);
        }
        mm.scope = Some(scope);
        mm
    }
}

/// Puts every blackboard key a state uses under `prefix`; a machine with
/// its own blackboard inside keeps its keys, only what it reads from and
/// writes to this one is renamed.
pub(super) fn rename_state(st: &mut State, prefix: &str) {
    let key = |k: &mut String| *k = format!("{prefix}{k}");
    if let Some(f) = &mut st.flow {
        if let Some(g) = &mut f.guard {
            *g = g.in_scope(prefix);
        }
        for (e, _) in &mut f.pre {
            *e = e.in_scope(prefix);
        }
        for (_, alts) in &mut f.guarded {
            for (e, _) in alts {
                *e = e.in_scope(prefix);
            }
        }
        for (_, assign) in &mut f.on_exit {
            for (k, e) in assign {
                key(k);
                *e = e.in_scope(prefix);
            }
        }
        if let Some(l) = &mut f.looped {
            for e in [&mut l.items, &mut l.times, &mut l.until].into_iter().flatten() {
                *e = e.in_scope(prefix);
            }
            for n in [&mut l.item, &mut l.index].into_iter().flatten() {
                key(n);
            }
        }
    }
    match &mut st.body {
        Body::Skill(c) => {
            rename_param(&mut c.params, prefix);
            for (_, k) in c.results.iter_mut().chain(c.feedback.iter_mut()) {
                key(k);
            }
        }
        Body::Set(assign) => {
            for (k, e) in assign {
                key(k);
                *e = e.in_scope(prefix);
            }
        }
        Body::Machine(m) => match &mut m.scope {
            Some(sc) => {
                for (_, p) in &mut sc.inputs {
                    rename_param(p, prefix);
                }
                for (_, to) in &mut sc.outputs {
                    key(to);
                }
            }
            None => {
                for s in &mut m.states {
                    rename_state(s, prefix);
                }
            }
        },
        Body::Concurrent(c) => {
            for b in &mut c.branches {
                rename_state(b, prefix);
            }
        }
        Body::Tree(t) => {
            if let crate::model::mission::Node::Condition(e) = &mut t.kind {
                *e = e.in_scope(prefix);
            }
            for e in t.watch.iter_mut().flatten() {
                *e = e.in_scope(prefix);
            }
            for c in &mut t.children {
                rename_state(c, prefix);
            }
        }
        Body::Choice => {}
    }
}

fn rename_param(p: &mut Param, prefix: &str) {
    match p {
        Param::Lit(_) => {}
        Param::Ref(r) => *r = format!("{prefix}{r}"),
        Param::Expr(e) => *e = e.in_scope(prefix),
        Param::List(items) => items.iter_mut().for_each(|x| rename_param(x, prefix)),
        Param::Obj(fields) => fields.iter_mut().for_each(|(_, x)| rename_param(x, prefix)),
    }
}
