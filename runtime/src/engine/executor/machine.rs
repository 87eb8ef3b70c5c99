use super::*;

impl<'a> Executor<'a> {
    pub(super) fn run_machine(&self, m: &'a Machine, token: &Arc<Token>) -> Exit<'a> {
        let mut cur = self.start_of(m);
        loop {
            if !self.shared.wait_unpaused(token) || token.is_cancelled() {
                return Exit::Halted(None);
            }
            let Some(st) = m.states.get(cur) else {
                return Exit::Outcome(ERROR_OUTCOME.into(), Some(format!("{} has no state {cur}", m.path)));
            };
            let next_of = |o: &str| match st.target(o) {
                Some(Target::State(i)) => Some(m.states[*i].path.to_string()),
                Some(Target::Exit(name)) => Some(format!("outcome:{name}")),
                None => Some(format!("outcome:{ERROR_OUTCOME} (unhandled `{o}`)")),
            };
            match self.run_state(st, token, &next_of) {
                Exit::Halted(m) => return Exit::Halted(m),
                Exit::Outcome(o, msg) => match st.target(&o) {
                    Some(Target::State(i)) => cur = *i,
                    Some(Target::Exit(name)) => return Exit::Outcome(Cow::Borrowed(name), msg),
                    None => {
                        let why = msg.map(|m| format!(": {m}")).unwrap_or_default();
                        return Exit::Outcome(
                            ERROR_OUTCOME.into(),
                            Some(format!("`{o}` of {} is not handled{why}", st.path)),
                        );
                    }
                },
            }
        }
    }

    pub(super) fn run_state(
        &self,
        st: &'a State,
        parent: &Arc<Token>,
        next_of: &dyn Fn(&str) -> Option<String>,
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
            let token = match st.timeout {
                Some(t) => parent.child(Some(Instant::now() + t)),
                None => Arc::clone(parent),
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
            let leaf = skill.is_some();
            if leaf {
                self.shared
                    .active
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push(Active {
                        path: st.path.clone(),
                        attempt,
                        token: Arc::clone(&token),
                        halted_at: None,
                    });
            }
            let exit = match &st.body {
                Body::Skill(c) => self.run_skill(st, c, &token, attempt),
                Body::Machine(m) => self.run_machine(m, &token),
                Body::Concurrent(c) => self.run_concurrent(c, &token),
            };
            if leaf {
                let mut a = self.shared.active.lock().unwrap_or_else(|e| e.into_inner());
                if let Some(i) = a.iter().rposition(|p| Arc::ptr_eq(&p.path, &st.path)) {
                    a.remove(i);
                }
            }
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
}
