//! The mission language's control flow: expressions read at their place,
//! assignments (`set`), choices, conditional transitions, the `while`
//! guard, the entry conditions (`skip_if`, `success_if`, `failure_if`),
//! `on_exit` assignments and loops. Every expression is parsed here and
//! kept with its place; [`Builder::check_exprs`] checks them once every
//! writer of the blackboard is known.

use mission_sdk::ERROR_OUTCOME;

use super::{Builder, Provider, Siblings};
use crate::model::diag::{Pos, did_you_mean, list};
use crate::model::expr::{Expr, Want};
use crate::model::mission::{
    DONE_OUTCOME, FAILED_OUTCOME, Flow, Guarded, Loop, SKIPPED_OUTCOME, SUCCEEDED_OUTCOME, TIMEOUT_OUTCOME, Target,
    Transitions, WHILE_FALSE_OUTCOME, valid_name,
};
use crate::model::raw::{Assignments, RawState, SValue, Spanned, SpannedMap, pos};

/// An expression met while building, checked by [`Builder::check_exprs`].
#[derive(Debug, Clone)]
pub(super) struct ExprUse {
    pub(super) expr: Expr,
    pub(super) pos: Pos,
    pub(super) path: String,
    pub(super) want: Want,
}

impl Builder<'_> {
    /// Parses the expression `src` written at `at`; a parse error is
    /// reported there. The use is kept for [`Builder::check_exprs`].
    pub(super) fn expr_at(&mut self, src: &str, at: Pos, ypath: &str, want: Want) -> Option<Expr> {
        match Expr::parse(src) {
            Ok(e) => {
                self.exprs.push(ExprUse {
                    expr: e.clone(),
                    pos: at,
                    path: ypath.to_owned(),
                    want,
                });
                Some(e)
            }
            Err(msg) => {
                self.err(at, ypath, format!("`{src}` is not an expression: {msg}")).help = Some(
                    "expressions are CEL: `battery < 0.2`, `wps[i].x + 1.0`, `size(todo) > 0 && !done`; see docs/mission-format.md"
                        .to_owned(),
                );
                None
            }
        }
    }

    /// A node holding an expression: a string is its source, another scalar
    /// (a number, a boolean) a literal written as one.
    fn expr_node(&mut self, node: &Spanned<SValue>, ypath: &str, want: Want) -> Option<Expr> {
        let src = match &node.value {
            SValue::Str(s) => s.clone(),
            SValue::Null => "null".to_owned(),
            other => other.to_json().to_string(),
        };
        self.expr_at(&src, pos(node), ypath, want)
    }

    /// `{entry: expression, ...}`: assignments, each entry then provided.
    pub(super) fn assignments(&mut self, ypath: &str, m: &Spanned<SpannedMap<Spanned<SValue>>>) -> Vec<(String, Expr)> {
        let mut out = Vec::new();
        if m.value.0.is_empty() {
            self.err(pos(m), ypath, "nothing to set").help =
                Some("write `{entry: expression}`, e.g. `{count: \"count + 1\"}`".to_owned());
        }
        for (k, v) in &m.value.0 {
            let kp = format!("{ypath}.{}", k.value);
            if !valid_name(&k.value) {
                self.err(pos(k), &kp, format!("invalid blackboard key `{}`", k.value));
            }
            if let Some(e) = self.expr_node(v, &kp, Want::Any) {
                self.provided
                    .entry(k.value.clone())
                    .or_default()
                    .push(Provider::Computed(e.clone()));
                out.push((k.value.clone(), e));
            }
        }
        out
    }

    /// `choice: [{if, goto}, ..., {goto}]` as conditional transitions of
    /// the outcome `done`.
    pub(super) fn choice(
        &mut self,
        ypath: &str,
        c: &Spanned<Vec<Spanned<SValue>>>,
        sib: Option<Siblings<'_>>,
    ) -> (Transitions, Guarded) {
        let Some(sib) = sib else {
            self.err(pos(c), ypath, "a concurrent branch cannot be a choice").help =
                Some("a choice picks the next state of a machine; put it in a machine".to_owned());
            return (Vec::new(), Vec::new());
        };
        let node = Spanned {
            value: SValue::Seq(c.value.clone()),
            pos: c.pos,
        };
        match self.guarded_list(ypath, &node, sib, "choice") {
            Some((alts, fallback)) => (
                vec![(DONE_OUTCOME.to_owned(), fallback)],
                vec![(DONE_OUTCOME.to_owned(), alts)],
            ),
            None => (Vec::new(), Vec::new()),
        }
    }

    /// `[{if: C, goto: T}, ..., {goto: T}]`: the conditional targets and
    /// the last, unconditional one.
    pub(super) fn guarded_list(
        &mut self,
        ypath: &str,
        node: &Spanned<SValue>,
        sib: Siblings<'_>,
        what: &str,
    ) -> Option<(Vec<(Expr, Target)>, Target)> {
        let SValue::Seq(items) = &node.value else {
            self.err(
                pos(node),
                ypath,
                format!("a {what} is a list of `{{if: CONDITION, goto: TARGET}}`"),
            );
            return None;
        };
        let mut alts = Vec::new();
        let mut fallback = None;
        for (i, it) in items.iter().enumerate() {
            let ip = format!("{ypath}[{i}]");
            let SValue::Map(m) = &it.value else {
                self.err(
                    pos(it),
                    &ip,
                    "expected `{if: CONDITION, goto: TARGET}` or `{goto: TARGET}`",
                );
                continue;
            };
            if fallback.is_some() {
                self.err(pos(it), &ip, "nothing after the entry without `if` is ever chosen")
                    .help = Some("the entry without `if` is the last one: move it to the end".to_owned());
            }
            for (k, _) in &m.0 {
                if k.value != "if" && k.value != "goto" {
                    self.err(
                        pos(k),
                        &format!("{ip}.{}", k.value),
                        format!("unknown key `{}`", k.value),
                    )
                    .help = Some("each entry has `if` (a condition) and `goto` (a state or outcome)".to_owned());
                }
            }
            let target = match m.get("goto") {
                Some(g) => self.target_node(&format!("{ip}.goto"), g, sib),
                None => {
                    self.err(pos(it), &ip, "missing `goto`");
                    None
                }
            };
            match m.get("if") {
                Some(c) => {
                    let cond = self.expr_node(c, &format!("{ip}.if"), Want::Bool);
                    if let (Some(c), Some(t)) = (cond, target) {
                        alts.push((c, t));
                    }
                }
                None => fallback = fallback.or(target.map(Some)).or(Some(None)),
            }
        }
        match fallback {
            Some(Some(t)) => Some((alts, t)),
            Some(None) => None,
            None => {
                self.err(pos(node), ypath, format!("the {what} has no entry without `if`"))
                    .help = Some("end it with `{goto: TARGET}`: where to go when no condition holds".to_owned());
                None
            }
        }
    }

    /// A transition's target by name: a sibling state or an outcome of the
    /// machine.
    pub(super) fn target_node(&mut self, ypath: &str, node: &Spanned<SValue>, sib: Siblings<'_>) -> Option<Target> {
        let (states, index, machine_outcomes) = sib;
        let SValue::Str(name) = &node.value else {
            self.err(
                pos(node),
                ypath,
                format!("expected a state or outcome name, found {}", node.value.kind()),
            );
            return None;
        };
        if let Some(&i) = index.get(name.as_str()) {
            return Some(Target::State(i));
        }
        if machine_outcomes.contains(name) {
            return Some(Target::Exit(name.clone()));
        }
        let cands = states.iter().chain(machine_outcomes.iter()).map(String::as_str);
        self.err(
            pos(node),
            ypath,
            format!("transition to `{name}`, which is neither a state nor an outcome of this machine"),
        )
        .help = Some(match did_you_mean(name, cands) {
            Some(m) => format!("did you mean `{m}`?"),
            None => format!("states: {}; outcomes: {}", list(states), list(machine_outcomes)),
        });
        None
    }

    /// The control-flow keys of a state; the outcomes they add are pushed
    /// onto `outcomes`.
    pub(super) fn flow(&mut self, ypath: &str, raw: &RawState, outcomes: &mut Vec<String>, known: bool) -> Flow {
        let mut add = |o: &str| {
            if !outcomes.iter().any(|x| x == o) {
                outcomes.push(o.to_owned());
            }
        };
        let guard = raw.while_.as_ref().and_then(|w| {
            add(WHILE_FALSE_OUTCOME);
            self.expr_at(&w.value, pos(w), &format!("{ypath}.while"), Want::Bool)
        });
        let mut pre = Vec::new();
        for (key, node, outcome) in [
            ("failure_if", &raw.failure_if, FAILED_OUTCOME),
            ("success_if", &raw.success_if, SUCCEEDED_OUTCOME),
            ("skip_if", &raw.skip_if, SKIPPED_OUTCOME),
        ] {
            if let Some(n) = node {
                add(outcome);
                if let Some(e) = self.expr_at(&n.value, pos(n), &format!("{ypath}.{key}"), Want::Bool) {
                    pre.push((e, outcome));
                }
            }
        }
        // `on_exit` runs after each run of the state (each iteration of a
        // loop), so its keys are the outcomes of one run.
        let on_exit = match &raw.on_exit {
            Some(m) => self.on_exit(&format!("{ypath}.on_exit"), m, outcomes, known),
            None => Vec::new(),
        };
        let looped = raw
            .loop_
            .as_ref()
            .and_then(|l| self.loop_of(&format!("{ypath}.loop"), l, outcomes, known));
        Flow {
            guarded: Vec::new(),
            guard,
            pre,
            on_exit,
            looped,
        }
    }

    fn on_exit(
        &mut self,
        ypath: &str,
        m: &Spanned<SpannedMap<Spanned<Assignments>>>,
        outcomes: &[String],
        known: bool,
    ) -> Vec<(String, Vec<(String, Expr)>)> {
        let mut out = Vec::new();
        for (k, v) in &m.value.0 {
            let kp = format!("{ypath}.{}", k.value);
            if known && k.value != "any" && k.value != "halted" && !outcomes.contains(&k.value) {
                self.err(pos(k), &kp, format!("the state never ends with `{}`", k.value))
                    .help = Some(format!(
                    "`on_exit` keys are outcomes ({}), `any` or `halted`",
                    list(outcomes)
                ));
                continue;
            }
            let a = self.assignments(&kp, v);
            out.push((k.value.clone(), a));
        }
        out
    }

    /// `loop: {for_each, as, index, times, until, continue_on}`.
    fn loop_of(
        &mut self,
        ypath: &str,
        node: &Spanned<SValue>,
        outcomes: &mut Vec<String>,
        known: bool,
    ) -> Option<Loop> {
        let SValue::Map(m) = &node.value else {
            self.err(
                pos(node),
                ypath,
                "a loop is a mapping: `{for_each: LIST, as: NAME}`, `{times: N}` or `{until: CONDITION}`",
            );
            return None;
        };
        let mut l = Loop {
            items: None,
            item: None,
            index: None,
            times: None,
            until: None,
            continue_on: Vec::new(),
        };
        let mut continue_on = None;
        for (k, v) in &m.0 {
            let kp = format!("{ypath}.{}", k.value);
            match k.value.as_str() {
                "for_each" => l.items = self.expr_node(v, &kp, Want::List),
                "times" => l.times = self.expr_node(v, &kp, Want::Int),
                "until" => l.until = self.expr_node(v, &kp, Want::Bool),
                "as" | "index" => {
                    let name = match &v.value {
                        SValue::Str(s) if valid_name(s) => Some(s.clone()),
                        _ => {
                            self.err(pos(v), &kp, format!("`{}` names a blackboard entry", k.value));
                            None
                        }
                    };
                    if k.value == "as" {
                        l.item = name;
                    } else {
                        l.index = name;
                    }
                }
                "continue_on" => continue_on = Some((v, kp)),
                other => {
                    self.err(pos(k), &kp, format!("unknown key `{other}` in loop")).help =
                        Some("a loop takes `for_each`, `as`, `index`, `times`, `until` and `continue_on`".to_owned());
                }
            }
        }
        if l.items.is_none() && l.times.is_none() && l.until.is_none() {
            self.err(pos(node), ypath, "the loop never ends").help =
                Some("give it `for_each: LIST`, `times: N` or `until: CONDITION`".to_owned());
        }
        if l.item.is_some() && l.items.is_none() {
            self.err(pos(node), ypath, "`as` names each item of `for_each`, which is missing");
        }
        self.loop_provides(&l);
        l.continue_on = self.continue_on(ypath, node, continue_on, outcomes, known);
        // An outcome the loop goes on after never ends it; `done` does.
        outcomes.retain(|o| !l.continue_on.contains(o));
        if !outcomes.iter().any(|o| o == DONE_OUTCOME) {
            outcomes.push(DONE_OUTCOME.to_owned());
        }
        Some(l)
    }

    /// The entries a loop writes: each item (its sample the first of the
    /// list's) and the index.
    fn loop_provides(&mut self, l: &Loop) {
        if let (Some(item), Some(items)) = (&l.item, &l.items) {
            self.provided
                .entry(item.clone())
                .or_default()
                .push(Provider::ItemOf(items.clone()));
        }
        if let Some(index) = &l.index {
            self.provided
                .entry(index.clone())
                .or_default()
                .push(Provider::Initial(serde_json::Value::from(0)));
        }
    }

    /// The outcomes after which a loop goes on: as written, or the body's
    /// one outcome besides `error` and `timeout`.
    fn continue_on(
        &mut self,
        ypath: &str,
        node: &Spanned<SValue>,
        given: Option<(&Spanned<SValue>, String)>,
        outcomes: &[String],
        known: bool,
    ) -> Vec<String> {
        let ordinary: Vec<&String> = outcomes
            .iter()
            .filter(|o| ![ERROR_OUTCOME, TIMEOUT_OUTCOME, WHILE_FALSE_OUTCOME].contains(&o.as_str()))
            .collect();
        let Some((v, kp)) = given else {
            if !known {
                return ordinary.into_iter().cloned().collect();
            }
            if ordinary.len() == 1 {
                return vec![ordinary[0].clone()];
            }
            self.err(pos(node), ypath, "say after which outcomes the loop goes on")
                .help = Some(format!(
                "add `continue_on: [...]`: the state can end with {}",
                list(&ordinary)
            ));
            return Vec::new();
        };
        let SValue::Seq(items) = &v.value else {
            self.err(pos(v), &kp, "`continue_on` is a list of outcomes");
            return Vec::new();
        };
        let mut out = Vec::new();
        for it in items {
            match &it.value {
                SValue::Str(o) if !known || outcomes.contains(o) => out.push(o.clone()),
                SValue::Str(o) => {
                    self.err(pos(it), &kp, format!("the state never ends with `{o}`")).help =
                        Some(format!("it can end with {}", list(outcomes)));
                }
                other => {
                    self.err(
                        pos(it),
                        &kp,
                        format!("expected an outcome name, found {}", other.kind()),
                    );
                }
            }
        }
        out
    }
}
