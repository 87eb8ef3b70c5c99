//! States: what each runs, its timeout and retry, and its transitions.

use std::time::Duration;

use mission_sdk::ERROR_OUTCOME;

use super::{Builder, Siblings};
use crate::model::diag::{did_you_mean, list};
use crate::model::mission::{
    Body, DONE_OUTCOME, Guarded, Machine, Retry, State, TIMEOUT_OUTCOME, Transitions, path_key, valid_name,
};
use crate::model::raw::{RawState, SValue, Spanned, SpannedMap, pos};

impl Builder<'_> {
    /// Builds a state. `siblings` is its machine's states and outcomes for
    /// a state in a machine, `None` for a branch of a concurrent state.
    pub(super) fn state(
        &mut self,
        parent: &str,
        ypath: &str,
        key: &Spanned<String>,
        st: &Spanned<Box<RawState>>,
        siblings: Option<Siblings<'_>>,
    ) -> State {
        let name = key.value.clone();
        let path = format!("{parent}/{name}");
        if !valid_name(&name) {
            self.err(pos(key), ypath, format!("invalid state name `{name}`")).help =
                Some("use letters, digits, `_` and `-`, starting with a letter".to_owned());
        }
        let raw = &st.value;
        self.check_kind(ypath, key, raw);
        // `known` is false when a skill is unknown (or not checked): its
        // outcomes are then unknown too, and transitions are not checked
        // against them.
        let (body, mut outcomes, known) = self.body(&path, ypath, raw);
        let timeout = self.timeout(ypath, raw);
        if !outcomes.iter().any(|o| o == ERROR_OUTCOME) {
            outcomes.push(ERROR_OUTCOME.to_owned());
        }
        if timeout.is_some() && !outcomes.iter().any(|o| o == TIMEOUT_OUTCOME) {
            outcomes.push(TIMEOUT_OUTCOME.to_owned());
        }
        let mut flow = self.flow(ypath, raw, &mut outcomes, known);
        let retry = match &raw.retry {
            None => Retry::default(),
            Some(r) => self.retry(&format!("{ypath}.retry"), &name, r, &outcomes, known),
        };
        let (transitions, guarded) = match (siblings, &raw.choice) {
            (sib, Some(c)) => {
                if let Some(t) = &raw.transitions {
                    self.err(pos(t), &format!("{ypath}.transitions"), "a choice has no transitions")
                        .help = Some("its entries' `goto` say where it leads".to_owned());
                }
                self.choice(&format!("{ypath}.choice"), c, sib)
            }
            (None, None) => {
                if let Some(t) = &raw.transitions {
                    self.err(
                        pos(t),
                        &format!("{ypath}.transitions"),
                        "a concurrent branch has no transitions",
                    )
                    .help = Some("the concurrent state's own transitions decide what happens next".to_owned());
                }
                (Vec::new(), Vec::new())
            }
            (Some(sib), None) => {
                let own = Own {
                    ypath,
                    name: &name,
                    key,
                    outcomes: &outcomes,
                    known,
                    body: &body,
                };
                self.transitions(&own, raw.transitions.as_ref(), sib)
            }
        };
        State {
            name,
            seed_key: path_key(&path),
            path: path.into(),
            description: raw.description.clone(),
            body,
            transitions,
            flow: {
                flow.guarded = guarded;
                (!flow.is_empty()).then(|| Box::new(flow))
            },
            timeout,
            retry,
            outcomes,
            outcomes_known: known,
        }
    }

    /// Exactly one of `skill`, `machine`, `concurrent`; `params` and
    /// `results` only with a skill.
    fn check_kind(&mut self, ypath: &str, key: &Spanned<String>, raw: &RawState) {
        let name = &key.value;
        let kinds = [
            raw.skill.is_some(),
            raw.machine.is_some(),
            raw.concurrent.is_some(),
            raw.set.is_some(),
            raw.choice.is_some(),
            raw.include.is_some(),
        ];
        let n_kinds = kinds.iter().filter(|k| **k).count() + super::bt::kinds(raw);
        if n_kinds != 1 {
            let msg = if n_kinds == 0 {
                format!("state `{name}` runs nothing")
            } else {
                format!(
                    "state `{name}` has more than one of `skill`, `machine`, `concurrent`, `set`, `choice`, `include` and the tree nodes"
                )
            };
            self.err(pos(key), ypath, msg).help = Some(
                "give each state exactly one of `skill`, `machine`, `concurrent`, `set`, `choice`, `include`, `condition` or a tree node (`sequence`, `fallback`, `parallel`, `inverter`, ...)".to_owned(),
            );
        }
        if raw.machine.is_none() && raw.include.is_none() {
            self.no_binding(ypath, raw);
        }
        if raw.skill.is_none() {
            if let Some(p) = &raw.params {
                self.err(
                    pos(p),
                    &format!("{ypath}.params"),
                    "`params` only applies to a state that runs a skill",
                );
            }
            if let Some(r) = &raw.results {
                self.err(
                    pos(r),
                    &format!("{ypath}.results"),
                    "`results` only applies to a state that runs a skill",
                );
            }
            if let Some(r) = &raw.feedback {
                self.err(
                    pos(r),
                    &format!("{ypath}.feedback"),
                    "`feedback` only applies to a state that runs a skill",
                );
            }
        }
    }

    /// What the state runs, the outcomes it can end with, and whether
    /// those are known.
    fn body(&mut self, path: &str, ypath: &str, raw: &RawState) -> (Body, Vec<String>, bool) {
        if let Some(skill) = &raw.skill {
            let (call, outs) = self.skill_call(ypath, skill, raw);
            let known = outs.is_some();
            (Body::Skill(call), outs.unwrap_or_default(), known)
        } else if let Some(m) = &raw.machine {
            let mm = self.nested(path, &format!("{ypath}.machine"), m, raw);
            let outcomes = mm.outcomes.clone();
            (Body::Machine(mm), outcomes, true)
        } else if let Some(inc) = &raw.include {
            let mm = self.include(path, ypath, inc, raw);
            let known = !mm.states.is_empty();
            let outcomes = mm.outcomes.clone();
            (Body::Machine(mm), outcomes, known)
        } else if let Some(c) = &raw.concurrent {
            let (cc, outs) = self.concurrent(path, &format!("{ypath}.concurrent"), c);
            let known = cc.branches.iter().all(|b| b.outcomes_known);
            (Body::Concurrent(cc), outs, known)
        } else if let Some(m) = &raw.set {
            let a = self.assignments(&format!("{ypath}.set"), m);
            (Body::Set(a), vec![DONE_OUTCOME.to_owned()], true)
        } else if raw.choice.is_some() {
            (Body::Choice, vec![DONE_OUTCOME.to_owned()], true)
        } else if let Some(tree) = self.tree(path, ypath, raw) {
            tree
        } else {
            let empty = Machine {
                path: path.to_owned(),
                initial: 0,
                states: Vec::new(),
                outcomes: Vec::new(),
                scope: None,
            };
            (Body::Machine(empty), Vec::new(), true)
        }
    }

    /// `timeout:` in seconds, checked.
    fn timeout(&mut self, ypath: &str, raw: &RawState) -> Option<Duration> {
        raw.timeout.as_ref().and_then(|t| {
            if t.value.is_finite() && t.value > 0.0 && t.value < 1e9 {
                Some(Duration::from_secs_f64(t.value))
            } else {
                self.err(
                    pos(t),
                    &format!("{ypath}.timeout"),
                    format!("timeout must be a positive number of seconds, got {}", t.value),
                );
                None
            }
        })
    }

    /// A state's transitions in its machine, each checked against the
    /// state's outcomes and its machine's states and outcomes; every
    /// outcome but `error` and `timeout` must have one.
    fn transitions(
        &mut self,
        own: &Own<'_>,
        t: Option<&Spanned<SpannedMap<Spanned<SValue>>>>,
        sib: Siblings<'_>,
    ) -> (Transitions, Guarded) {
        let Own {
            ypath,
            name,
            key,
            outcomes,
            known,
            body,
        } = *own;
        let mut transitions = Vec::new();
        let mut guarded = Vec::new();
        let empty = SpannedMap::default();
        let tmap = t.map_or(&empty, |t| &t.value);
        for (o, target) in &tmap.0 {
            let tp = || format!("{ypath}.transitions.{}", o.value);
            if known && !outcomes.contains(&o.value) {
                self.err(
                    pos(o),
                    &tp(),
                    format!("state `{name}` never ends with outcome `{}`", o.value),
                )
                .help = Some(match did_you_mean(&o.value, outcomes.iter().map(String::as_str)) {
                    Some(m) => format!("did you mean `{m}`? it can end with {}", list(outcomes)),
                    None => format!("it can end with {}", list(outcomes)),
                });
                continue;
            }
            if matches!(target.value, SValue::Seq(_)) {
                if let Some((alts, fallback)) = self.guarded_list(&tp(), target, sib, "conditional transition") {
                    guarded.push((o.value.clone(), alts));
                    transitions.push((o.value.clone(), fallback));
                }
            } else if let Some(t) = self.target_node(&tp(), target, sib) {
                transitions.push((o.value.clone(), t));
            }
        }
        let tpos = t.map_or(pos(key), pos);
        let missing: Vec<&String> = outcomes
            .iter()
            .filter(|o| *o != ERROR_OUTCOME && *o != TIMEOUT_OUTCOME && tmap.get(o).is_none())
            .collect();
        if known && !missing.is_empty() {
            let what = match body {
                Body::Skill(c) => format!("skill `{}`", c.skill),
                Body::Machine(_) => "its machine".to_owned(),
                Body::Concurrent(_) => "its branches".to_owned(),
                Body::Set(_) | Body::Choice | Body::Tree(_) => "it".to_owned(),
            };
            self.err(
                tpos,
                &format!("{ypath}.transitions"),
                format!(
                    "state `{name}` has no transition for {} ({what} can end with it)",
                    list(&missing)
                ),
            )
            .help = Some(format!("add `{}: <state or outcome>` under `transitions`", missing[0]));
        }
        (transitions, guarded)
    }

    /// `retry: N` or `retry: {attempts: N, on: [outcome, ...]}`.
    pub(super) fn retry(
        &mut self,
        ypath: &str,
        state: &str,
        r: &Spanned<SValue>,
        outcomes: &[String],
        known: bool,
    ) -> Retry {
        let attempts = |this: &mut Self, node: &Spanned<SValue>| match node.value {
            SValue::Int(n) if (0..=1000).contains(&n) => n as u32,
            _ => {
                this.err(
                    pos(node),
                    ypath,
                    format!(
                        "retry attempts must be a whole number from 0 to 1000, found {}",
                        node.value.kind()
                    ),
                );
                0
            }
        };
        let mut retry = Retry {
            attempts: 0,
            on: Box::new([ERROR_OUTCOME.to_owned(), TIMEOUT_OUTCOME.to_owned()]),
        };
        let SValue::Map(m) = &r.value else {
            if matches!(r.value, SValue::Int(_)) {
                retry.attempts = attempts(self, r);
            } else {
                self.err(
                    pos(r),
                    ypath,
                    "retry must be a number of attempts or {attempts: N, on: [outcome, ...]}",
                );
            }
            return retry;
        };
        match m.get("attempts") {
            Some(a) => retry.attempts = attempts(self, a),
            None => {
                self.err(pos(r), ypath, "missing key `attempts` in retry");
            }
        }
        for (k, v) in &m.0 {
            match k.value.as_str() {
                "attempts" => {}
                "on" => {
                    let SValue::Seq(items) = &v.value else {
                        self.err(pos(v), &format!("{ypath}.on"), "retry `on` must be a list of outcomes");
                        continue;
                    };
                    let mut on = Vec::new();
                    for it in items {
                        match &it.value {
                            SValue::Str(o) if !known || outcomes.contains(o) => on.push(o.clone()),
                            SValue::Str(o) => {
                                self.err(
                                    pos(it),
                                    &format!("{ypath}.on"),
                                    format!("state `{state}` never ends with `{o}`"),
                                )
                                .help = Some(format!("it can end with {}", list(outcomes)));
                            }
                            other => {
                                self.err(
                                    pos(it),
                                    &format!("{ypath}.on"),
                                    format!("expected an outcome name, found {}", other.kind()),
                                );
                            }
                        }
                    }
                    retry.on = on.into();
                }
                other => {
                    self.err(
                        pos(k),
                        &format!("{ypath}.{other}"),
                        format!("unknown key `{other}` in retry"),
                    )
                    .help = Some("retry takes `attempts` and `on`".to_owned());
                }
            }
        }
        retry
    }
}

/// What [`Builder::transitions`] needs of the state they leave.
#[derive(Clone, Copy)]
struct Own<'a> {
    ypath: &'a str,
    name: &'a str,
    key: &'a Spanned<String>,
    outcomes: &'a [String],
    known: bool,
    body: &'a Body,
}
