//! Behaviour-tree nodes, run with BehaviorTree.CPP v4's semantics where a
//! state that blocks can have them (docs/mission-format.md,
//! "Behaviour-tree nodes"): children are states run through
//! [`Executor::run_state`] (journaled, halted through the halt path), and
//! a node's result is `success`, `failure` or `skipped`, each child's
//! outcome counted by the node's [`Judge`](crate::model::mission::Judge).
//!
//! What BT.CPP re-ticks, a reactive node watches: the conditions among
//! its earlier children are re-checked on every write of an entry they
//! read (the `while` guard's watch), and the child running then is halted
//! when one turns.

use std::collections::HashMap;

use crate::model::mission::{
    Class, Expr, FAILURE_OUTCOME, Node, SKIPPED_OUTCOME, SUCCESS_OUTCOME, Tree, WHILE_FALSE_OUTCOME,
};

use super::*;

/// What each `run_once` node's first run returned, by the node's path.
pub(super) type Once = Mutex<HashMap<Arc<str>, (Class, Option<String>)>>;

/// How a node ended: how it counts and why, or `Err` when halted from
/// above (with what happened to its skill).
type Ended = Result<(Class, Option<String>), Option<String>>;

/// A child run while a reactive node watches its conditions.
enum Watched {
    /// It ended (or was halted from above).
    Ran(Ended),
    /// The condition of this child turned, and why; the child was halted
    /// (or not started).
    Turned(String, String),
}

/// The outcome a node ends with.
fn outcome_of(c: Class) -> &'static str {
    match c {
        Class::Success => SUCCESS_OUTCOME,
        Class::Failure => FAILURE_OUTCOME,
        Class::Skipped => SKIPPED_OUTCOME,
    }
}

/// `name` ended `outcome` (and what it said).
fn said(name: &str, outcome: &str, msg: Option<&str>) -> String {
    match msg {
        Some(m) => format!("`{name}` ended `{outcome}`: {m}"),
        None => format!("`{name}` ended `{outcome}`"),
    }
}

/// Counts the children (or branches) that ended, until a threshold is met.
#[derive(Debug)]
pub(super) struct Tally {
    n: usize,
    /// Successes that decide success.
    success: Option<usize>,
    /// Failures that decide failure.
    failure: Option<usize>,
    /// Skipped children count towards `success` (a parallel's "all").
    skipped_count: bool,
    /// Failure as soon as `success` can no longer be met (a parallel).
    give_up: bool,
    succeeded: Vec<usize>,
    failed: usize,
    skipped: usize,
}

impl Tally {
    /// A tally of `n` children.
    pub(super) fn new(n: usize, success: Option<usize>, failure: Option<usize>) -> Self {
        Self {
            n,
            success,
            failure,
            skipped_count: false,
            give_up: false,
            succeeded: Vec::new(),
            failed: 0,
            skipped: 0,
        }
    }

    /// Child `i` ended counting as `c`: the verdict, once a threshold is met.
    pub(super) fn add(&mut self, i: usize, c: Class) -> Option<Class> {
        match c {
            Class::Success => self.succeeded.push(i),
            Class::Failure => self.failed += 1,
            Class::Skipped => self.skipped += 1,
        }
        if let Some(k) = self.success {
            let extra = if self.skipped_count { self.skipped } else { 0 };
            if self.succeeded.len() + extra >= k {
                return Some(Class::Success);
            }
            if self.give_up && self.n - self.failed < k {
                return Some(Class::Failure);
            }
        }
        match self.failure {
            Some(f) if self.failed >= f => Some(Class::Failure),
            _ => None,
        }
    }

    /// What it counted, for messages: `K of N succeeded, F failed`.
    fn counted(&self, what: &str) -> String {
        let mut s = format!(
            "{} of {} {what} succeeded, {} failed",
            self.succeeded.len(),
            self.n,
            self.failed
        );
        if self.skipped > 0 {
            s.push_str(&format!(", {} skipped", self.skipped));
        }
        s
    }
}

impl<'a> Executor<'a> {
    /// Runs the tree node of state `st`.
    pub(super) fn run_tree(&self, st: &'a State, t: &'a Tree, token: &Arc<Token>) -> Exit<'a> {
        let ended = match &t.kind {
            Node::Condition(e) => return self.condition(e),
            Node::Sequence | Node::Fallback => self.in_order(t, token),
            Node::ReactiveSequence | Node::ReactiveFallback => self.reactive(t, token),
            Node::Parallel { .. } => self.parallel(t, token),
            Node::Delay(d) if self.shared.wait(token, *d) => Err(None),
            Node::RunOnce { then_skip } => self.run_once_node(st, t, *then_skip, token),
            _ => self.decorated(t, token),
        };
        match ended {
            Ok((c, msg)) => Exit::Outcome(Cow::Borrowed(outcome_of(c)), msg),
            Err(why) => Exit::Halted(why),
        }
    }

    /// `condition: EXPR` on the blackboard now.
    fn condition(&self, e: &Expr) -> Exit<'a> {
        let holds = {
            let now = self.shared.now();
            let bb = self.shared.blackboard.lock().unwrap_or_else(|e| e.into_inner());
            e.eval_bool(&bb, now)
        };
        match holds {
            Ok(true) => Exit::Outcome(Cow::Borrowed(SUCCESS_OUTCOME), None),
            Ok(false) => Exit::Outcome(
                Cow::Borrowed(FAILURE_OUTCOME),
                Some(format!("`{}` does not hold", e.source())),
            ),
            Err(err) => Exit::Outcome(
                ERROR_OUTCOME.into(),
                Some(format!("the condition `{}`: {err}", e.source())),
            ),
        }
    }

    /// False when the node must stop before its next child (halted, or
    /// halted while paused).
    fn go_on(&self, token: &Arc<Token>) -> bool {
        self.shared.wait_unpaused(token) && !token.is_cancelled()
    }

    /// Runs child `c` under `token`: how its outcome counts for `t`.
    fn child(&self, t: &Tree, c: &'a State, token: &Arc<Token>) -> Ended {
        self.child_nth(t, c, token, 0)
    }

    /// The `n`-th run of child `c` by a repeating decorator: each run
    /// draws from its own seed, as a loop's iterations do.
    fn child_nth(&self, t: &Tree, c: &'a State, token: &Arc<Token>, n: u32) -> Ended {
        let exit = match c.looped() {
            Some(_) => self.run_state(c, token, &|_| None),
            None => self.run_once(c, token, &|_| None, u64::from(n)),
        };
        match exit {
            Exit::Outcome(o, m) => Ok((t.judge.class(&o), Some(said(&c.name, &o, m.as_deref())))),
            Exit::Halted(why) => Err(why),
        }
    }

    /// `sequence` (until a child fails) and `fallback` (until one
    /// succeeds); skipped children are passed over, and a node whose
    /// children were all skipped ends `skipped`.
    fn in_order(&self, t: &'a Tree, token: &Arc<Token>) -> Ended {
        let stop = match t.kind {
            Node::Sequence => Class::Failure,
            _ => Class::Success,
        };
        let mut all_skipped = true;
        let mut last = None;
        for c in &t.children {
            if !self.go_on(token) {
                return Err(None);
            }
            let (class, msg) = self.child(t, c, token)?;
            if class == stop {
                return Ok((stop, msg));
            }
            all_skipped &= class == Class::Skipped;
            last = msg;
        }
        Ok(self.ran_out(stop, all_skipped, last))
    }

    /// The result of a sequence or fallback that ran every child without
    /// meeting `stop`.
    fn ran_out(&self, stop: Class, all_skipped: bool, last: Option<String>) -> (Class, Option<String>) {
        match (all_skipped, stop) {
            (true, _) => (Class::Skipped, Some("every child was skipped".to_owned())),
            (false, Class::Failure) => (Class::Success, None),
            (false, _) => (
                Class::Failure,
                Some(format!("every child failed; the last: {}", last.unwrap_or_default())),
            ),
        }
    }

    /// `reactive_sequence` and `reactive_fallback`: in order as their plain
    /// kin, but while a child runs, the conditions among the children
    /// before it that passed are watched; one that turns halts it and ends
    /// the node (a sequence fails, a fallback succeeds).
    fn reactive(&self, t: &'a Tree, token: &Arc<Token>) -> Ended {
        let (stop, pass) = match t.kind {
            Node::ReactiveSequence => (Class::Failure, Class::Success),
            _ => (Class::Success, Class::Failure),
        };
        let turned = if stop == Class::Failure {
            "stopped holding"
        } else {
            "started holding"
        };
        let mut watched: Vec<(&'a State, &'a Expr)> = Vec::new();
        let mut all_skipped = true;
        let mut last = None;
        for (i, c) in t.children.iter().enumerate() {
            if !self.go_on(token) {
                return Err(None);
            }
            let ran = match self.child_watched(t, c, token, &watched) {
                Watched::Ran(r) => r,
                Watched::Turned(cond, why) => {
                    return Ok((stop, Some(format!("`{cond}` {turned} ({why}); `{}` halted", c.name))));
                }
            };
            let (class, msg) = ran?;
            if class == stop {
                return Ok((stop, msg));
            }
            all_skipped &= class == Class::Skipped;
            if class == pass
                && let Some(Some(e)) = t.watch.get(i)
            {
                watched.push((c, e));
            }
            last = msg;
        }
        Ok(self.ran_out(stop, all_skipped, last))
    }

    /// Runs `c` while `conds` are watched (on a token of its own, which a
    /// condition that turns cancels).
    fn child_watched(&self, t: &'a Tree, c: &'a State, token: &Arc<Token>, conds: &[(&'a State, &'a Expr)]) -> Watched {
        if conds.is_empty() {
            return Watched::Ran(self.child(t, c, token));
        }
        let sub = token.child(None);
        let mut ws = Vec::new();
        for (s, e) in conds {
            match self.watch(e, &sub) {
                Ok(w) => ws.push((*s, w)),
                // It turned between its run and now: `c` is not started.
                Err(exit) => {
                    for (_, w) in ws {
                        self.unwatch(w, Exit::Halted(None), &sub);
                    }
                    let why = match exit {
                        Exit::Outcome(_, m) => m.unwrap_or_default(),
                        Exit::Halted(m) => m.unwrap_or_default(),
                    };
                    return Watched::Turned(s.name.clone(), why);
                }
            }
        }
        let exit = self.run_state(c, &sub, &|_| None);
        let halted = matches!(exit, Exit::Halted(_));
        let mut turned = None;
        for (s, w) in ws {
            if let Exit::Outcome(o, why) = self.unwatch(w, exit.clone(), &sub)
                && halted
                && o == WHILE_FALSE_OUTCOME
                && turned.is_none()
            {
                turned = Some((s.name.clone(), why.unwrap_or_default()));
            }
        }
        match (turned, exit) {
            (Some((name, why)), _) if !token.is_cancelled() => Watched::Turned(name, why),
            (_, Exit::Outcome(o, m)) => Watched::Ran(Ok((t.judge.class(&o), Some(said(&c.name, &o, m.as_deref()))))),
            (_, Exit::Halted(why)) => Watched::Ran(Err(why)),
        }
    }

    /// `parallel`: every child at once; as soon as the successes or the
    /// failures reach their threshold (or success can no longer be met)
    /// the others are halted and the node ends.
    fn parallel(&self, t: &'a Tree, token: &Arc<Token>) -> Ended {
        let Node::Parallel {
            success,
            failure,
            success_all,
        } = t.kind
        else {
            return Ok((Class::Failure, None));
        };
        let n = t.children.len();
        let mut tally = Tally::new(n, Some(success), Some(failure));
        tally.skipped_count = success_all;
        tally.give_up = true;
        let group = token.child(None);
        let verdict = std::thread::scope(|s| {
            let (tx, rx) = mpsc::channel::<(usize, Exit)>();
            for (i, c) in t.children.iter().enumerate() {
                let tx = tx.clone();
                let group = &group;
                std::thread::Builder::new()
                    .name(format!("child {}", c.path))
                    .spawn_scoped(s, move || {
                        let _ = tx.send((i, self.run_state(c, group, &|_| None)));
                    })
                    .map_err(|e| tracing::error!("cannot start a child thread: {e}"))
                    .ok();
            }
            drop(tx);
            for (i, e) in rx {
                if let Exit::Outcome(o, _) = e
                    && let Some(v) = tally.add(i, t.judge.class(&o))
                {
                    // The others are halted; the scope joins them.
                    self.shared.cancel(&group);
                    return Some(v);
                }
            }
            None
        });
        if token.is_cancelled() {
            return Err(None);
        }
        let why = tally.counted("children");
        Ok(match verdict {
            Some(v) if tally.succeeded.len() + tally.failed + tally.skipped < n => {
                (v, Some(format!("{why}; the others were halted")))
            }
            Some(v) => (v, Some(why)),
            None if tally.skipped == n => (Class::Skipped, Some(why)),
            None => (Class::Failure, Some(why)),
        })
    }

    /// The decorators over their one child: inverter, force_success,
    /// force_failure, repeat, retry_until_successful,
    /// keep_running_until_failure, and the child of delay and run_once. A
    /// skipped child ends any of them `skipped`.
    fn decorated(&self, t: &'a Tree, token: &Arc<Token>) -> Ended {
        let Some(c) = t.children.first() else {
            return Ok((Class::Failure, None));
        };
        let mut runs = 0u32;
        loop {
            if !self.go_on(token) {
                return Err(None);
            }
            let (class, msg) = self.child_nth(t, c, token, runs)?;
            runs += 1;
            let more = |n: &Option<u32>| n.is_none_or(|n| runs < n);
            return Ok(match (&t.kind, class) {
                (_, Class::Skipped) => (Class::Skipped, msg),
                (Node::Inverter, Class::Success) => (Class::Failure, msg),
                (Node::Inverter, Class::Failure) => (Class::Success, msg),
                (Node::ForceSuccess, _) => (Class::Success, msg),
                (Node::ForceFailure, _) => (Class::Failure, msg),
                (Node::Repeat(n), Class::Success) if more(n) => continue,
                (Node::Repeat(_), Class::Success) => (Class::Success, Some(format!("{runs} successes"))),
                (Node::RetryUntilSuccessful(n), Class::Failure) if more(n) => continue,
                (Node::RetryUntilSuccessful(_), Class::Failure) => (
                    Class::Failure,
                    Some(format!("{runs} attempts failed; the last: {}", msg.unwrap_or_default())),
                ),
                (Node::KeepRunningUntilFailure, Class::Success) => continue,
                (_, c) => (c, msg),
            });
        }
    }

    /// `run_once`: the child on the node's first entry in this run; later
    /// entries end `skipped` (`then_skip`), or as the first did. A halted
    /// first run does not count.
    fn run_once_node(&self, st: &'a State, t: &'a Tree, then_skip: bool, token: &Arc<Token>) -> Ended {
        let first = self
            .once
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .get(&st.path)
            .cloned();
        if let Some((c, m)) = first {
            return Ok(if then_skip {
                (Class::Skipped, Some("it ran once already".to_owned()))
            } else {
                (c, m)
            });
        }
        let r = self.decorated(t, token)?;
        self.once
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(Arc::clone(&st.path), r.clone());
        Ok(r)
    }

    /// A concurrent state's `succeed_when` / `fail_when` met (verdict `v`):
    /// its outcome, `succeeded` or `failed`, and which branches ended how.
    pub(super) fn threshold_met(&self, c: &'a Concurrent, tally: &Tally, v: Class) -> Exit<'a> {
        use crate::model::mission::{FAILED_OUTCOME, SUCCEEDED_OUTCOME};
        let o = if v == Class::Success {
            SUCCEEDED_OUTCOME
        } else {
            FAILED_OUTCOME
        };
        let names: Vec<&str> = tally.succeeded.iter().map(|i| c.branches[*i].name.as_str()).collect();
        let mut why = tally.counted("branches");
        if !names.is_empty() {
            why.push_str(&format!(" (succeeded: {})", names.join(", ")));
        }
        Exit::Outcome(Cow::Borrowed(o), Some(why))
    }
}
