//! Behaviour-tree nodes: conditions, composites (their children, the
//! `success:` rule, parallel thresholds), decorators (their child and
//! parameters), the outcomes each can end with, and the conditions a
//! reactive node watches.

use std::time::Duration;

use super::Builder;
use crate::model::diag::list;
use crate::model::expr::Want;
use crate::model::mission::{
    Body, Class, Expr, FAILURE_OUTCOME, Judge, Node, SKIPPED_OUTCOME, SUCCESS_OUTCOME, State, Tree,
};
use crate::model::raw::{RawChild, RawComposite, RawState, RawWrap, Spanned, fields_of, pos};

/// The composite keys of a state, in the order they are looked for.
fn composites(raw: &RawState) -> [(&'static str, Option<&Spanned<RawComposite>>); 5] {
    [
        ("sequence", raw.sequence.as_deref()),
        ("fallback", raw.fallback.as_deref()),
        ("reactive_sequence", raw.reactive_sequence.as_deref()),
        ("reactive_fallback", raw.reactive_fallback.as_deref()),
        ("parallel", raw.parallel.as_deref()),
    ]
}

/// The decorator keys of a state.
fn decorators(raw: &RawState) -> [(&'static str, Option<&Spanned<RawWrap>>); 8] {
    [
        ("inverter", raw.inverter.as_deref()),
        ("force_success", raw.force_success.as_deref()),
        ("force_failure", raw.force_failure.as_deref()),
        ("repeat", raw.repeat.as_deref()),
        ("retry_until_successful", raw.retry_until_successful.as_deref()),
        ("delay", raw.delay.as_deref()),
        ("run_once", raw.run_once.as_deref()),
        ("keep_running_until_failure", raw.keep_running_until_failure.as_deref()),
    ]
}

/// How many tree-node keys (`condition` included) a state has.
pub(super) fn kinds(raw: &RawState) -> usize {
    usize::from(raw.condition.is_some())
        + composites(raw).iter().filter(|(_, c)| c.is_some()).count()
        + decorators(raw).iter().filter(|(_, d)| d.is_some()).count()
}

/// What an unnamed child is named after: its skill, or what it is.
fn what(raw: &RawState) -> String {
    if let Some(s) = &raw.skill {
        return s.value.clone();
    }
    let plain = [
        ("machine", raw.machine.is_some()),
        ("concurrent", raw.concurrent.is_some()),
        ("set", raw.set.is_some()),
        ("choice", raw.choice.is_some()),
        ("condition", raw.condition.is_some()),
    ];
    let trees = composites(raw)
        .into_iter()
        .map(|(k, c)| (k, c.is_some()))
        .chain(decorators(raw).into_iter().map(|(k, d)| (k, d.is_some())));
    plain
        .into_iter()
        .chain(trees)
        .find(|(_, on)| *on)
        .map_or_else(|| "child".to_owned(), |(k, _)| k.to_owned())
}

/// True when `st` can end with `skipped` and `judge` counts it as such.
fn can_skip(st: &State, judge: &Judge) -> bool {
    st.outcomes.iter().any(|o| o == SKIPPED_OUTCOME) && judge.class(SKIPPED_OUTCOME) == Class::Skipped
}

/// The expression that holds when `s`, a condition, would succeed; `None`
/// when `s` is not one (it runs something, or has a key that changes how
/// it runs).
fn pure_source(s: &State) -> Option<String> {
    let plain = s.guard().is_none()
        && s.pre().is_empty()
        && s.on_exit().is_empty()
        && s.looped().is_none()
        && s.timeout.is_none()
        && s.retry.attempts == 0;
    let Body::Tree(t) = &s.body else { return None };
    if !plain || t.judge.success.is_some() {
        return None;
    }
    let kids = || t.children.iter().map(pure_source).collect::<Option<Vec<_>>>();
    match &t.kind {
        Node::Condition(e) => Some(format!("({})", e.source())),
        Node::Sequence | Node::ReactiveSequence => Some(format!("({})", kids()?.join(" && "))),
        Node::Fallback | Node::ReactiveFallback => Some(format!("({})", kids()?.join(" || "))),
        Node::Inverter => Some(format!("(!{})", kids()?.first()?)),
        Node::ForceSuccess => kids().map(|_| "true".to_owned()),
        Node::ForceFailure => kids().map(|_| "false".to_owned()),
        _ => None,
    }
}

/// What a reactive node watches for each child (see [`Tree::watch`]).
fn watched(kind: &Node, children: &[State]) -> Vec<Option<Expr>> {
    let negate = match kind {
        Node::ReactiveSequence => false,
        Node::ReactiveFallback => true,
        _ => return Vec::new(),
    };
    children
        .iter()
        .map(|c| {
            let src = pure_source(c)?;
            Expr::parse(&if negate { format!("!{src}") } else { src }).ok()
        })
        .collect()
}

/// A tree node's outcomes: `success`, `failure`, and `skipped` when
/// `skips`.
fn outcomes(skips: bool) -> Vec<String> {
    let mut o = vec![SUCCESS_OUTCOME.to_owned(), FAILURE_OUTCOME.to_owned()];
    if skips {
        o.push(SKIPPED_OUTCOME.to_owned());
    }
    o
}

impl Builder<'_> {
    /// The tree node a state is, if it is one: its body, outcomes, and
    /// whether those are known.
    pub(super) fn tree(&mut self, path: &str, ypath: &str, raw: &RawState) -> Option<(Body, Vec<String>, bool)> {
        if let Some(c) = &raw.condition {
            let cp = format!("{ypath}.condition");
            return Some(match self.expr_at(&c.value, pos(c), &cp, Want::Bool) {
                Some(e) => {
                    let t = Tree {
                        kind: Node::Condition(e),
                        children: Vec::new(),
                        judge: Judge::default(),
                        watch: Vec::new(),
                    };
                    (Body::Tree(t), outcomes(false), true)
                }
                None => (Body::Choice, outcomes(false), true),
            });
        }
        if let Some((key, c)) = composites(raw).into_iter().find_map(|(k, c)| c.map(|c| (k, c))) {
            let (t, skips) = self.composite(path, &format!("{ypath}.{key}"), key, c);
            let known = t.children.iter().all(|c| c.outcomes_known);
            return Some((Body::Tree(t), outcomes(skips), known));
        }
        let (key, d) = decorators(raw).into_iter().find_map(|(k, d)| d.map(|d| (k, d)))?;
        let (t, skips) = self.decorator(path, &format!("{ypath}.{key}"), key, d);
        let known = t.children.iter().all(|c| c.outcomes_known);
        Some((Body::Tree(t), outcomes(skips), known))
    }

    /// A composite node, and whether it can end `skipped`.
    fn composite(&mut self, path: &str, ypath: &str, key: &str, c: &Spanned<RawComposite>) -> (Tree, bool) {
        let r = &c.value.0;
        if r.children.is_empty() {
            self.err(pos(c), ypath, format!("a `{key}` needs at least one child"))
                .help = Some(format!("write `{key}: [{{skill: ...}}, ...]`"));
        }
        let children = self.children(path, ypath, &r.children);
        let judge = self.judge(ypath, r.success.as_ref(), &children, "child");
        let all_skip = !children.is_empty() && children.iter().all(|ch| can_skip(ch, &judge));
        let kind = match key {
            "sequence" => Node::Sequence,
            "fallback" => Node::Fallback,
            "reactive_sequence" => Node::ReactiveSequence,
            "reactive_fallback" => Node::ReactiveFallback,
            _ => self.parallel(ypath, c, children.len()),
        };
        if key != "parallel" {
            for (k, v) in [("success_count", &r.success_count), ("failure_count", &r.failure_count)] {
                if let Some(v) = v {
                    self.err(
                        pos(v),
                        &format!("{ypath}.{k}"),
                        format!("`{k}` only applies to `parallel`"),
                    );
                }
            }
        }
        // A parallel whose success count is "all" counts skipped children
        // towards it: all skipped is a success (BT.CPP).
        let skips = all_skip && !matches!(kind, Node::Parallel { success_all: true, .. });
        let watch = watched(&kind, &children);
        let t = Tree {
            kind,
            children,
            judge,
            watch,
        };
        (t, skips)
    }

    /// `parallel`'s thresholds, resolved against its `n` children.
    fn parallel(&mut self, ypath: &str, c: &Spanned<RawComposite>, n: usize) -> Node {
        let r = &c.value.0;
        let resolve = |this: &mut Self, key: &str, v: Option<&Spanned<i64>>, default: i64| {
            let given = v.map_or(default, |v| v.value);
            let count = if given < 0 { n as i64 + given + 1 } else { given };
            if n > 0 && (given == 0 || count < 1 || count > n as i64) {
                let at = v.map_or(pos(c), pos);
                this.err(
                    at,
                    &format!("{ypath}.{key}"),
                    format!("`{key}: {given}` cannot be met by {n} children"),
                )
                .help = Some(format!(
                    "give a count from 1 to {n}, or -1 for all of them (-2: all but one, ...)"
                ));
            }
            (count.clamp(1, n.max(1) as i64) as usize, given < 0)
        };
        let (success, success_all) = resolve(self, "success_count", r.success_count.as_ref(), -1);
        let (failure, _) = resolve(self, "failure_count", r.failure_count.as_ref(), 1);
        Node::Parallel {
            success,
            failure,
            success_all,
        }
    }

    /// A composite's children, each a state without transitions, named as
    /// written or after what it runs and its place (`Sleep_2`).
    fn children(&mut self, path: &str, ypath: &str, list: &[Spanned<RawChild>]) -> Vec<State> {
        let mut out: Vec<State> = Vec::new();
        for (i, item) in list.iter().enumerate() {
            let (key, cp) = match &item.value.name {
                Some(n) => (n.clone(), format!("{ypath}[{i}].{}", n.value)),
                None => {
                    let name = format!("{}_{}", what(&item.value.state.value), i + 1);
                    (
                        Spanned {
                            value: name,
                            pos: item.pos,
                        },
                        format!("{ypath}[{i}]"),
                    )
                }
            };
            if out.iter().any(|c| c.name == key.value) {
                self.err(pos(&key), &cp, format!("two children named `{}`", key.value))
                    .help = Some("give each child of a node its own name".to_owned());
            }
            let st = self.child(path, &cp, &key, &item.value.state);
            out.push(st);
        }
        out
    }

    /// A child state: built as a concurrent branch is (no transitions), its
    /// diagnostics worded for a tree node.
    fn child(&mut self, path: &str, ypath: &str, key: &Spanned<String>, st: &Spanned<Box<RawState>>) -> State {
        let n = self.diags.len();
        let s = self.state(path, ypath, key, st, None);
        for d in &mut self.diags[n..] {
            if d.message.starts_with("a concurrent branch") {
                d.message = d.message.replacen("a concurrent branch", "a child of a tree node", 1);
                d.help = Some("the node's own state decides what happens next".to_owned());
            } else if d.message.ends_with("runs nothing") && d.pos == key.pos {
                d.help = Some(
                    "a child written `NAME: {...}` cannot be named after a state key (`retry`, `timeout`, `delay`, `repeat`, ...): it is read as that key; rename it"
                        .to_owned(),
                );
            }
        }
        s
    }

    /// `success: [...]`: each listed outcome is one a child can end with.
    fn judge(
        &mut self,
        ypath: &str,
        success: Option<&Spanned<Vec<Spanned<String>>>>,
        children: &[State],
        what: &str,
    ) -> Judge {
        let Some(listed) = success else {
            return Judge::default();
        };
        let sp = format!("{ypath}.success");
        if listed.value.is_empty() {
            self.err(pos(listed), &sp, "an empty `success` list: nothing could ever succeed")
                .help = Some("list the children's outcomes that count as success, or leave `success` out".to_owned());
        }
        let known = children.iter().all(|c| c.outcomes_known);
        let mut all: Vec<&str> = Vec::new();
        for o in children.iter().flat_map(|c| &c.outcomes) {
            if !all.contains(&o.as_str()) {
                all.push(o);
            }
        }
        for o in &listed.value {
            if known && !all.contains(&o.value.as_str()) {
                self.err(pos(o), &sp, format!("no {what} ends with `{}`", o.value)).help =
                    Some(format!("they can end with {}", list(&all)));
            }
        }
        Judge {
            success: Some(listed.value.iter().map(|o| o.value.clone()).collect()),
        }
    }

    /// A decorator node, and whether it can end `skipped`.
    fn decorator(&mut self, path: &str, ypath: &str, key: &str, d: &Spanned<RawWrap>) -> (Tree, bool) {
        let r = &d.value.node;
        let rc = &r.child.value;
        let at = if d.value.short { pos(d) } else { r.child.pos };
        let (name, cp) = match &rc.name {
            Some(n) => (n.clone(), format!("{ypath}.{}", n.value)),
            None => {
                let value = what(&rc.state.value);
                (Spanned { value, pos: at }, ypath.to_owned())
            }
        };
        let child = self.child(path, &cp, &name, &rc.state);
        let judge = self.judge(ypath, r.success.as_ref(), std::slice::from_ref(&child), "child");
        let kind = self.decorator_kind(ypath, key, d);
        let skips = can_skip(&child, &judge) || matches!(kind, Node::RunOnce { then_skip: true });
        let t = Tree {
            kind,
            children: vec![child],
            judge,
            watch: Vec::new(),
        };
        (t, skips)
    }

    /// A decorator's kind from its parameters: each only where it applies,
    /// and present where it is needed.
    fn decorator_kind(&mut self, ypath: &str, key: &str, d: &Spanned<RawWrap>) -> Node {
        let r = &d.value.node;
        let params = [
            ("times", "repeat", r.times.as_ref().map(pos)),
            ("attempts", "retry_until_successful", r.attempts.as_ref().map(pos)),
            ("seconds", "delay", r.seconds.as_ref().map(pos)),
            ("then_skip", "run_once", r.then_skip.as_ref().map(pos)),
        ];
        for (param, owner, at) in params {
            match at {
                Some(at) if owner != key => {
                    self.err(
                        at,
                        &format!("{ypath}.{param}"),
                        format!("`{param}` only applies to `{owner}`"),
                    )
                    .help = Some(format!("`{key}` takes {}", list(options_of(key))));
                }
                None if owner == key && param != "then_skip" => {
                    self.err(pos(d), ypath, format!("`{key}` needs `{param}`")).help = Some(format!(
                        "write `{key}: {{{param}: {}, child: {{skill: ...}}}}`",
                        if param == "seconds" { "0.5" } else { "3" }
                    ));
                }
                _ => {}
            }
        }
        match key {
            "inverter" => Node::Inverter,
            "force_success" => Node::ForceSuccess,
            "force_failure" => Node::ForceFailure,
            "repeat" => Node::Repeat(r.times.as_ref().and_then(|t| self.count(ypath, "times", t))),
            "retry_until_successful" => {
                Node::RetryUntilSuccessful(r.attempts.as_ref().and_then(|t| self.count(ypath, "attempts", t)))
            }
            "delay" => Node::Delay(r.seconds.as_ref().map_or(Duration::ZERO, |s| self.seconds(ypath, s))),
            "run_once" => Node::RunOnce {
                then_skip: r.then_skip.as_ref().is_none_or(|t| t.value),
            },
            _ => Node::KeepRunningUntilFailure,
        }
    }

    /// `times` / `attempts`: a count from 1, or -1 for forever (`None`).
    fn count(&mut self, ypath: &str, key: &str, v: &Spanned<i64>) -> Option<u32> {
        match v.value {
            -1 => None,
            n if (1..=1_000_000).contains(&n) => Some(n as u32),
            n => {
                self.err(
                    pos(v),
                    &format!("{ypath}.{key}"),
                    format!("`{key}: {n}` is not a count"),
                )
                .help = Some("give a whole number from 1 to 1000000, or -1 for forever".to_owned());
                Some(1)
            }
        }
    }

    /// `delay`'s `seconds`: finite and not negative.
    fn seconds(&mut self, ypath: &str, v: &Spanned<f64>) -> Duration {
        if v.value.is_finite() && (0.0..1e9).contains(&v.value) {
            return Duration::from_secs_f64(v.value);
        }
        self.err(
            pos(v),
            &format!("{ypath}.seconds"),
            format!("`seconds: {}` is not a delay", v.value),
        )
        .help = Some("give a number of seconds, 0 or more".to_owned());
        Duration::ZERO
    }
}

/// The long-form keys a decorator takes.
fn options_of(key: &str) -> Vec<&'static str> {
    let own = match key {
        "repeat" => Some("times"),
        "retry_until_successful" => Some("attempts"),
        "delay" => Some("seconds"),
        "run_once" => Some("then_skip"),
        _ => None,
    };
    let all = fields_of::<crate::model::raw::RawDecorator>();
    all.iter()
        .copied()
        .filter(|k| ["child", "success"].contains(k) || Some(*k) == own)
        .collect()
}

impl Builder<'_> {
    /// A concurrent state's `succeed_when` and `fail_when` (`mode: all`
    /// only; from 1 to the number of branches) and its `success:` rule;
    /// the outcomes they end it with are pushed onto `outcomes`.
    pub(super) fn thresholds(
        &mut self,
        ypath: &str,
        r: &crate::model::raw::RawConcurrent,
        mode: crate::model::mission::Mode,
        branches: &[State],
        outcomes: &mut Vec<String>,
    ) -> (Option<usize>, Option<usize>, Judge) {
        use crate::model::mission::{FAILED_OUTCOME, Mode, SUCCEEDED_OUTCOME};
        let n = branches.len();
        let mut counts = [None, None];
        for (i, (key, v, outcome)) in [
            ("succeed_when", &r.succeed_when, SUCCEEDED_OUTCOME),
            ("fail_when", &r.fail_when, FAILED_OUTCOME),
        ]
        .into_iter()
        .enumerate()
        {
            let Some(v) = v else { continue };
            let kp = format!("{ypath}.{key}");
            if mode == Mode::First {
                self.err(pos(v), &kp, format!("`{key}` only applies to `mode: all`"));
                continue;
            }
            if v.value < 1 || v.value > n as i64 {
                self.err(
                    pos(v),
                    &kp,
                    format!("`{key}: {}` cannot be met by {n} branches", v.value),
                )
                .help = Some(format!("give a number of branches from 1 to {n}"));
                continue;
            }
            counts[i] = Some(v.value as usize);
            if !outcomes.iter().any(|o| o == outcome) {
                outcomes.push(outcome.to_owned());
            }
        }
        if let Some(s) = &r.success
            && counts.iter().all(Option::is_none)
        {
            self.err(
                pos(s),
                &format!("{ypath}.success"),
                "`success` says what `succeed_when` and `fail_when` count; give one of them",
            );
        }
        let judge = self.judge(ypath, r.success.as_ref(), branches, "branch");
        (counts[0], counts[1], judge)
    }
}
