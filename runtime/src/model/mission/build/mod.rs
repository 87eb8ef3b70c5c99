//! Building a checked [`Mission`] from the raw file, by concern:
//! [`machine`] (outcomes, states, reachability), [`state`] (what a state
//! runs, timeout, retry, transitions), [`concurrent`], [`skill_call`]
//! (parameters and results against the skill's manifest), and here the
//! mission itself and the blackboard references, checked once everything
//! that writes the blackboard is known.

mod concurrent;
mod machine;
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
}

pub(super) struct Builder<'c> {
    catalog: Option<&'c dyn Catalog>,
    diags: Vec<Diagnostic>,
    provided: BTreeMap<String, Vec<Provider>>,
    refs: Vec<RefUse>,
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
        Mission {
            name,
            description: raw.description,
            simulator: raw.simulator.as_ref().map(|s| s.value.clone()),
            isolation: raw.isolation.as_ref().map(|s| s.value),
            file: file.to_owned(),
            blackboard,
            success,
            root,
            structure: std::sync::OnceLock::new(),
        }
    }

    /// Every blackboard reference read somewhere: something must provide
    /// it, with a type that fits.
    pub(super) fn check_refs(&mut self) {
        let refs = std::mem::take(&mut self.refs);
        for r in refs {
            let Some(providers) = self.provided.get(&r.key) else {
                let keys: Vec<&str> = self.provided.keys().map(String::as_str).collect();
                let help = match did_you_mean(&r.key, keys.iter().copied()) {
                    Some(k) => format!("did you mean `${k}`?"),
                    None => format!(
                        "give it an initial value under `blackboard:` or write it from a skill's `results:`; to pass the literal text, write `$${}`",
                        r.full
                    ),
                };
                self.err(
                    r.pos,
                    &r.path,
                    format!(
                        "blackboard entry `{}` is read here, but no initial value or state provides it",
                        r.key
                    ),
                )
                .help = Some(help);
                continue;
            };
            let (Some(want), false) = (&r.schema, r.full.contains('.')) else {
                continue;
            };
            let checker = Checker::new(want);
            let want_types = checker.types(want);
            for p in providers.clone() {
                let problem = match &p {
                    Provider::Initial(v) => checker
                        .check_json(want, v)
                        .err()
                        .map(|e| format!("{e} (initial value {v})")),
                    Provider::Result(Some(s)) => {
                        let have = Checker::new(s).types(s);
                        match (&have, &want_types) {
                            (Some(have), Some(want_t)) if !have.iter().any(|h| type_fits(h, want_t)) => Some(format!(
                                "expected {}, but a skill result written to it is {}",
                                checker.describe(want),
                                have.join(" or ")
                            )),
                            _ => None,
                        }
                    }
                    Provider::Result(None) => None,
                };
                if let Some(problem) = problem {
                    self.err(r.pos, &r.path, format!("`${}` has the wrong type: {problem}", r.full));
                    break;
                }
            }
        }
    }
}
