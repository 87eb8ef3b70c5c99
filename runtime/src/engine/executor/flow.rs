//! The mission language's steps: entry conditions, the `while` guard
//! (re-checked on every write of an entry it reads, on the writing
//! thread, so a guard that stops holding halts its state before the
//! writer goes on), assignments, `on_exit` and loops.

use crate::model::mission::{DONE_OUTCOME, Expr, Loop, Scope, WHILE_FALSE_OUTCOME};

use super::*;

impl<'a> Executor<'a> {
    /// `failure_if`, `success_if`, `skip_if`: the first that holds ends
    /// the state before it runs.
    pub(super) fn entry_check(&self, st: &'a State) -> Option<Exit<'a>> {
        if st.pre().is_empty() {
            return None;
        }
        let now = self.shared.now();
        let bb = self.shared.blackboard.lock().unwrap_or_else(|e| e.into_inner());
        for (cond, outcome) in st.pre() {
            match cond.eval_bool(&bb, now) {
                Ok(true) => {
                    return Some(Exit::Outcome(
                        Cow::Borrowed(outcome),
                        Some(format!("`{}` holds", cond.source())),
                    ));
                }
                Ok(false) => {}
                Err(e) => {
                    return Some(Exit::Outcome(
                        ERROR_OUTCOME.into(),
                        Some(format!("the condition `{}`: {e}", cond.source())),
                    ));
                }
            }
        }
        None
    }

    /// Starts watching a state's `while` guard; `Err` is the state's exit
    /// when the guard does not hold at entry.
    pub(super) fn watch(&self, g: &Expr, token: &Arc<Token>) -> Result<Arc<Mutex<Option<String>>>, Exit<'a>> {
        let tripped = Arc::new(Mutex::new(None));
        let mut guards = self.shared.guards.lock().unwrap_or_else(|e| e.into_inner());
        // Checked under the guards' lock: a write between this check and
        // the registration is re-checked by its writer.
        let holds = {
            let now = self.shared.now();
            let bb = self.shared.blackboard.lock().unwrap_or_else(|e| e.into_inner());
            g.eval_bool(&bb, now)
        };
        match holds {
            Ok(true) => {}
            Ok(false) => {
                return Err(Exit::Outcome(
                    Cow::Borrowed(WHILE_FALSE_OUTCOME),
                    Some(format!("`{}` does not hold", g.source())),
                ));
            }
            Err(e) => {
                return Err(Exit::Outcome(
                    ERROR_OUTCOME.into(),
                    Some(format!("the condition `{}`: {e}", g.source())),
                ));
            }
        }
        guards.push(Watch {
            expr: g.clone(),
            token: Arc::clone(token),
            tripped: Arc::clone(&tripped),
        });
        self.shared.n_guards.store(guards.len(), Ordering::Release);
        Ok(tripped)
    }

    /// Stops watching; a guard that tripped turns the halted body into the
    /// outcome `while_false`.
    pub(super) fn unwatch(&self, w: Arc<Mutex<Option<String>>>, exit: Exit<'a>, token: &Arc<Token>) -> Exit<'a> {
        {
            let mut guards = self.shared.guards.lock().unwrap_or_else(|e| e.into_inner());
            if let Some(i) = guards.iter().position(|g| Arc::ptr_eq(&g.tripped, &w)) {
                guards.remove(i);
            }
            self.shared.n_guards.store(guards.len(), Ordering::Release);
        }
        let why = w.lock().unwrap_or_else(|e| e.into_inner()).take();
        match (why, exit) {
            // Halted from above as well: the parent's halt wins.
            (Some(_), Exit::Halted(m)) if token.parent.as_ref().is_some_and(|p| p.is_cancelled()) => Exit::Halted(m),
            (Some(why), Exit::Halted(_)) => Exit::Outcome(Cow::Borrowed(WHILE_FALSE_OUTCOME), Some(why)),
            // The body ended by itself before the halt reached it.
            (_, exit) => exit,
        }
    }

    /// `set:`: each entry from its expression, in order (a later one reads
    /// what an earlier one wrote).
    pub(super) fn run_set(&self, st: &'a State, assign: &'a [(String, Expr)]) -> Exit<'a> {
        match self.assign(st, assign) {
            Ok(()) => Exit::Outcome(Cow::Borrowed(DONE_OUTCOME), None),
            Err(e) => Exit::Outcome(ERROR_OUTCOME.into(), Some(e)),
        }
    }

    fn assign(&self, st: &'a State, assign: &[(String, Expr)]) -> Result<(), String> {
        for (key, e) in assign {
            let v = {
                let now = self.shared.now();
                let bb = self.shared.blackboard.lock().unwrap_or_else(|e| e.into_inner());
                e.eval(&bb, now)
            };
            match v {
                Ok(v) => self.set(&st.path, key, v),
                Err(err) => return Err(format!("`{key}: {}`: {err}", e.source())),
            }
        }
        Ok(())
    }

    /// `on_exit`: the assignments of the outcome the state ended with (or
    /// of `halted`), then those of `any`. A failing one ends the state
    /// with `error`.
    pub(super) fn on_exit(&self, st: &'a State, exit: Exit<'a>) -> Exit<'a> {
        if st.on_exit().is_empty() {
            return exit;
        }
        let key = match &exit {
            Exit::Outcome(o, _) => o.as_ref(),
            Exit::Halted(_) => "halted",
        };
        for (k, assign) in st.on_exit() {
            if k == key
                && let Err(e) = self.assign(st, assign)
            {
                return Exit::Outcome(ERROR_OUTCOME.into(), Some(format!("on_exit {k}: {e}")));
            }
        }
        if let Some((_, assign)) = st.on_exit().iter().find(|(k, _)| k == "any")
            && let Err(e) = self.assign(st, assign)
        {
            return Exit::Outcome(ERROR_OUTCOME.into(), Some(format!("on_exit any: {e}")));
        }
        exit
    }

    /// A state's loop: the items and the count are read once, at start;
    /// each iteration writes the item and the index, then runs the state
    /// once; the loop ends with `done` when it runs out (or `until`
    /// holds), and with an iteration's outcome when that is not one it
    /// goes on after.
    pub(super) fn run_loop(
        &self,
        st: &'a State,
        l: &'a Loop,
        parent: &Arc<Token>,
        next_of: &dyn Fn(&str) -> Option<String>,
    ) -> Exit<'a> {
        let (items, times) = match self.loop_bounds(l) {
            Ok(b) => b,
            Err(e) => return Exit::Outcome(ERROR_OUTCOME.into(), Some(format!("{}: {e}", st.path))),
        };
        let n = match (&items, times) {
            (Some(v), Some(t)) => v.len().min(t),
            (Some(v), None) => v.len(),
            (None, Some(t)) => t,
            (None, None) => usize::MAX,
        };
        // Resuming a loop under way: the iterations that ended are not run
        // again.
        let mut i = match self.resuming.load(Ordering::Acquire) {
            true => self
                .resume_iterations
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .remove(&*st.path)
                .map_or(0, |i| usize::try_from(i).unwrap_or(usize::MAX)),
            false => 0,
        };
        while i < n {
            // A loop of instant steps still stops, and pauses, when asked.
            if !self.shared.wait_unpaused(parent) || parent.is_cancelled() {
                return Exit::Halted(None);
            }
            if let Some(name) = &l.index {
                self.set(&st.path, name, Value::from(i));
            }
            if let (Some(name), Some(v)) = (&l.item, &items) {
                self.set(&st.path, name, v[i].clone());
            }
            // Whether the loop ends after this iteration, decided when its
            // exit is journaled (`until` reads the blackboard then).
            let ends = std::cell::Cell::new(false);
            let next_iter = |o: &str| {
                if !l.continue_on.iter().any(|c| c == o) {
                    return next_of(o);
                }
                let last = i + 1 >= n || l.until.as_ref().is_some_and(|u| self.holds(u));
                ends.set(last);
                if last {
                    next_of(DONE_OUTCOME)
                } else {
                    Some(format!("{} (iteration {})", st.path, i + 1))
                }
            };
            match self.run_once(st, parent, &next_iter, i as u64) {
                Exit::Outcome(o, m) if !l.continue_on.iter().any(|c| *c == o) => return Exit::Outcome(o, m),
                Exit::Outcome(o, _) => {
                    if ends.get() {
                        return Exit::Outcome(
                            Cow::Borrowed(DONE_OUTCOME),
                            Some(format!("{}; the last ended `{o}`", iterations(i + 1))),
                        );
                    }
                }
                halted => return halted,
            }
            i += 1;
        }
        Exit::Outcome(Cow::Borrowed(DONE_OUTCOME), Some(iterations(i)))
    }

    /// A machine's own blackboard at its start: its defaults, then its
    /// inputs read from the enclosing blackboard.
    pub(super) fn enter_scope(&self, path: &str, sc: &Scope) -> Result<(), String> {
        for (k, v) in &sc.defaults {
            self.set(path, k, v.clone());
        }
        for (k, p) in &sc.inputs {
            let v = {
                let now = self.shared.now();
                let bb = self.shared.blackboard.lock().unwrap_or_else(|e| e.into_inner());
                p.resolve(&bb, now)
            };
            match v {
                Ok(v) => self.set(path, k, v),
                Err(e) => {
                    let name = k.strip_prefix(&sc.prefix).unwrap_or(k);
                    return Err(format!("input `{name}` of {path}: {e}"));
                }
            }
        }
        Ok(())
    }

    /// Its outputs written back to the enclosing blackboard.
    pub(super) fn leave_scope(&self, path: &str, sc: &Scope) {
        for (from, to) in &sc.outputs {
            let v = self
                .shared
                .blackboard
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .get(from)
                .cloned();
            if let Some(v) = v {
                self.set(path, to, v);
            }
        }
    }

    /// True when `e` holds now (false when it cannot be evaluated).
    fn holds(&self, e: &Expr) -> bool {
        let now = self.shared.now();
        let bb = self.shared.blackboard.lock().unwrap_or_else(|e| e.into_inner());
        e.eval_bool(&bb, now).unwrap_or(false)
    }

    /// The loop's items and count, read at its start.
    fn loop_bounds(&self, l: &Loop) -> Result<(Option<Vec<Value>>, Option<usize>), String> {
        let now = self.shared.now();
        let bb = self.shared.blackboard.lock().unwrap_or_else(|e| e.into_inner());
        let items = match &l.items {
            Some(e) => match e.eval(&bb, now) {
                Ok(Value::Array(v)) => Some(v),
                Ok(other) => return Err(format!("`for_each: {}` is {other}, not a list", e.source())),
                Err(err) => return Err(format!("`for_each: {}`: {err}", e.source())),
            },
            None => None,
        };
        let times = match &l.times {
            Some(e) => match e.eval(&bb, now) {
                Ok(v) => match v.as_u64() {
                    Some(t) => Some(usize::try_from(t).unwrap_or(usize::MAX)),
                    None => return Err(format!("`times: {}` is {v}, not a whole number", e.source())),
                },
                Err(err) => return Err(format!("`times: {}`: {err}", e.source())),
            },
            None => None,
        };
        Ok((items, times))
    }
}

impl Shared {
    /// Writes a blackboard entry, journals it, then re-checks the `while`
    /// guards that read it (a guard that no longer holds halts its state
    /// before the writer goes on).
    pub(super) fn set(&self, state: &str, key: &str, value: Value) {
        let e = self.bus.listened().then(|| {
            let mut e = Event::new(Kind::BlackboardSet).state(state);
            e.key = Some(key.to_owned());
            e.value = Some(value.clone());
            e
        });
        // With guards watching, the write and their re-check are one step
        // under the guards' lock (taken before the blackboard's, as `watch`
        // takes them): no guard comes or goes in between, and the
        // blackboard is locked once.
        let guards =
            (self.n_guards.load(Ordering::Acquire) > 0).then(|| self.guards.lock().unwrap_or_else(|e| e.into_inner()));
        let mut trips: Vec<(usize, String)> = Vec::new();
        {
            let mut bb = self.blackboard.lock().unwrap_or_else(|e| e.into_inner());
            bb.insert(key.to_owned(), value);
            for (i, g) in guards.iter().flat_map(|g| g.iter().enumerate()) {
                if !g.expr.reads(key) {
                    continue;
                }
                // Reading the clock costs more than most guards do.
                let now = if g.expr.reads_clock() { self.now() } else { 0.0 };
                match g.expr.eval_bool(&bb, now) {
                    Ok(true) => {}
                    Ok(false) => trips.push((i, format!("`{}` no longer holds (`{key}` changed)", g.expr.source()))),
                    Err(err) => trips.push((i, format!("the condition `{}`: {err}", g.expr.source()))),
                }
            }
        }
        // (Built before the insert, which takes the value, when a sink
        // listens; a sink added in between sees the key only.)
        self.bus.emit_with(|| {
            e.unwrap_or_else(|| {
                let mut e = Event::new(Kind::BlackboardSet).state(state);
                e.key = Some(key.to_owned());
                e
            })
        });
        if let Some(guards) = guards {
            for (i, why) in trips {
                let g = &guards[i];
                let mut t = g.tripped.lock().unwrap_or_else(|e| e.into_inner());
                if t.is_none() {
                    *t = Some(why);
                    self.cancel(&g.token);
                }
            }
        }
    }
}

fn iterations(n: usize) -> String {
    if n == 1 {
        "1 iteration".to_owned()
    } else {
        format!("{n} iterations")
    }
}
