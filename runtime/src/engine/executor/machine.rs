use std::cell::Cell;

use super::*;

impl<'a> Executor<'a> {
    /// Runs a machine: on its own blackboard, when it has one, whose
    /// entries are set from its defaults and inputs first and whose
    /// outputs are written back when it ends with an outcome.
    pub(super) fn run_machine(&self, m: &'a Machine, token: &Arc<Token>) -> Exit<'a> {
        let Some(sc) = &m.scope else {
            return self.run_states(m, token);
        };
        if let Err(e) = self.enter_scope(&m.path, sc) {
            return Exit::Outcome(ERROR_OUTCOME.into(), Some(e));
        }
        let exit = self.run_states(m, token);
        if matches!(exit, Exit::Outcome(..)) {
            self.leave_scope(&m.path, sc);
        }
        exit
    }

    fn run_states(&self, m: &'a Machine, token: &Arc<Token>) -> Exit<'a> {
        let mut cur = self.start_of(m);
        loop {
            if !self.shared.wait_unpaused(token) || token.is_cancelled() {
                return Exit::Halted(None);
            }
            let Some(st) = m.states.get(cur) else {
                return Exit::Outcome(ERROR_OUTCOME.into(), Some(format!("{} has no state {cur}", m.path)));
            };
            // Where the outcome leads is decided once, when the state's
            // exit is journaled (conditional transitions read the
            // blackboard then), and followed here.
            let chosen: Cell<Option<Result<Option<&'a Target>, String>>> = Cell::new(None);
            let next_of = |o: &str| {
                let t = self.target_of(st, o);
                let next = match &t {
                    Ok(Some(Target::State(i))) => m.states[*i].path.to_string(),
                    Ok(Some(Target::Exit(name))) => format!("outcome:{name}"),
                    Ok(None) => format!("outcome:{ERROR_OUTCOME} (unhandled `{o}`)"),
                    Err(e) => format!("outcome:{ERROR_OUTCOME} ({e})"),
                };
                chosen.set(Some(t));
                Some(next)
            };
            match self.run_state(st, token, &next_of) {
                Exit::Halted(m) => return Exit::Halted(m),
                Exit::Outcome(o, msg) => {
                    let t = chosen.take().unwrap_or_else(|| self.target_of(st, &o));
                    match t {
                        Ok(Some(Target::State(i))) => cur = *i,
                        Ok(Some(Target::Exit(name))) => return Exit::Outcome(Cow::Borrowed(name), msg),
                        Ok(None) => return unhandled(&o, st, msg),
                        Err(e) => return Exit::Outcome(ERROR_OUTCOME.into(), Some(format!("{}: {e}", st.path))),
                    }
                }
            }
        }
    }

    /// Where `outcome` of `st` leads now: conditional transitions read the
    /// blackboard.
    #[inline]
    fn target_of(&self, st: &'a State, outcome: &str) -> Result<Option<&'a Target>, String> {
        if st.guarded().is_empty() {
            return Ok(st.target(outcome));
        }
        let now = self.shared.now();
        let bb = self.shared.blackboard.lock().unwrap_or_else(|e| e.into_inner());
        st.target_on(outcome, &bb, now)
    }

    /// Runs a state: once, or as its loop says.
    #[inline]
    pub(super) fn run_state(
        &self,
        st: &'a State,
        parent: &Arc<Token>,
        next_of: &dyn Fn(&str) -> Option<String>,
    ) -> Exit<'a> {
        match st.looped() {
            Some(l) => self.run_loop(st, l, parent, next_of),
            None => self.run_once(st, parent, next_of, 0),
        }
    }

    /// One run of a state (iteration `iteration` of its loop): its entry
    /// conditions, its body with its timeout, `while` guard and retries,
    /// its `on_exit` assignments.
    pub(super) fn run_once(
        &self,
        st: &'a State,
        parent: &Arc<Token>,
        next_of: &dyn Fn(&str) -> Option<String>,
        iteration: u64,
    ) -> Exit<'a> {
        let mut attempt = if self.resuming.load(Ordering::Acquire) {
            let mut plan = self.resume_at.lock().unwrap_or_else(|e| e.into_inner());
            let a = plan.remove(&*st.path).unwrap_or(0);
            self.resuming.store(!plan.is_empty(), Ordering::Release);
            a
        } else {
            0
        };
        loop {
            let deadline = st.timeout.map(|t| parent.clock.now() + t.as_secs_f64());
            let token = if deadline.is_some() || st.guard().is_some() {
                parent.child(deadline)
            } else {
                Arc::clone(parent)
            };
            let skill = match &st.body {
                Body::Skill(c) => Some(c.skill.as_str()),
                _ => None,
            };
            self.shared.bus.emit_with(|| {
                let mut e = Event::new(Kind::StateEntered).state(&st.path);
                e.skill = skill.map(str::to_owned);
                e.attempt = Some(attempt);
                e
            });
            let exit = match self.entry_check(st) {
                Some(exit) => exit,
                None => self.run_guarded(st, &token, attempt, iteration),
            };
            let exit = match (exit, st.timeout) {
                (Exit::Halted(why), Some(t)) if token.own_deadline_passed() && !parent.is_cancelled() => {
                    let why = why.map(|w| format!("; {w}")).unwrap_or_default();
                    Exit::Outcome(
                        TIMEOUT_OUTCOME.into(),
                        Some(format!("timed out after {} s{why}", t.as_secs_f64())),
                    )
                }
                (e, _) => e,
            };
            let retry = matches!(&exit, Exit::Outcome(o, _) if st.retry.on.iter().any(|r| r == o))
                && attempt < st.retry.attempts
                && !parent.is_cancelled();
            let exit = if retry { exit } else { self.on_exit(st, exit) };
            self.shared.bus.emit_with(|| {
                let mut e = Event::new(Kind::StateExited).state(&st.path);
                e.skill = skill.map(str::to_owned);
                e.attempt = Some(attempt);
                match &exit {
                    Exit::Outcome(o, msg) => {
                        e.outcome = Some(o.to_string());
                        e.message = msg.clone();
                        e.next = if retry {
                            Some(format!("{} (retry {} of {})", st.path, attempt + 1, st.retry.attempts))
                        } else {
                            next_of(o)
                        };
                    }
                    Exit::Halted(why) => {
                        e.halted = Some(true);
                        e.message = why.clone();
                    }
                }
                e
            });
            if retry {
                attempt += 1;
                continue;
            }
            return exit;
        }
    }

    /// The body under its `while` guard (when it has one), with the leaf
    /// registered for the halt watchdog and `active`.
    #[inline(always)]
    fn run_guarded(&self, st: &'a State, token: &Arc<Token>, attempt: u32, iteration: u64) -> Exit<'a> {
        let watch = match st.guard() {
            Some(g) => match self.watch(g, token) {
                Ok(w) => Some(w),
                Err(exit) => return exit,
            },
            None => None,
        };
        let leaf = matches!(st.body, Body::Skill(_));
        if leaf {
            self.shared
                .active
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .push(Active {
                    path: st.path.clone(),
                    attempt,
                    token: Arc::clone(token),
                    halted_at: None,
                });
        }
        let exit = match &st.body {
            Body::Skill(c) => self.run_skill(st, c, token, attempt, iteration),
            Body::Machine(m) => self.run_machine(m, token),
            Body::Concurrent(c) => self.run_concurrent(c, token),
            Body::Set(assign) => self.run_set(st, assign),
            Body::Choice => Exit::Outcome(Cow::Borrowed(crate::model::mission::DONE_OUTCOME), None),
            Body::Tree(t) => self.run_tree(st, t, token),
        };
        if leaf {
            let mut a = self.shared.active.lock().unwrap_or_else(|e| e.into_inner());
            if let Some(i) = a.iter().rposition(|p| Arc::ptr_eq(&p.path, &st.path)) {
                a.remove(i);
            }
        }
        match watch {
            Some(w) => self.unwatch(w, exit, token),
            None => exit,
        }
    }
}

/// A state's outcome that no transition takes: the machine ends `error`.
fn unhandled<'a>(o: &str, st: &State, msg: Option<String>) -> Exit<'a> {
    let why = msg.map(|m| format!(": {m}")).unwrap_or_default();
    Exit::Outcome(
        ERROR_OUTCOME.into(),
        Some(format!("`{o}` of {} is not handled{why}", st.path)),
    )
}
