use super::*;

impl<'a> Executor<'a> {
    pub(super) fn run_concurrent(&self, c: &'a Concurrent, token: &Arc<Token>) -> Exit<'a> {
        let group = token.child(None);
        std::thread::scope(|s| {
            let (tx, rx) = mpsc::channel::<(usize, Exit)>();
            for (i, b) in c.branches.iter().enumerate() {
                let tx = tx.clone();
                let group = &group;
                std::thread::Builder::new()
                    .name(format!("branch {}", b.path))
                    .spawn_scoped(s, move || {
                        let e = self.run_state(b, group, &|_| None);
                        let _ = tx.send((i, e));
                    })
                    .map_err(|e| tracing::error!("cannot start a branch thread: {e}"))
                    .ok();
            }
            drop(tx);
            match c.mode {
                Mode::First => {
                    let first = rx.recv();
                    // Halt the others; the scope joins them before we return,
                    // so every branch has exited before the next state.
                    self.shared.cancel(&group);
                    match first {
                        Ok((_, Exit::Outcome(o, m))) if !token.is_cancelled() => Exit::Outcome(o, m),
                        _ => Exit::Halted(None),
                    }
                }
                Mode::All => {
                    let mut results: Vec<Option<Exit>> = vec![None; c.branches.len()];
                    let mut tally = super::bt::Tally::new(c.branches.len(), c.succeed_when, c.fail_when);
                    for (i, e) in rx {
                        // `succeed_when` / `fail_when`: decided as each branch ends.
                        if let Exit::Outcome(o, _) = &e
                            && let Some(v) = tally.add(i, c.judge.class(o))
                        {
                            self.shared.cancel(&group);
                            if token.is_cancelled() {
                                return Exit::Halted(None);
                            }
                            return self.threshold_met(c, &tally, v);
                        }
                        results[i] = Some(e);
                    }
                    if token.is_cancelled() {
                        return Exit::Halted(None);
                    }
                    let outcome_of = |i: usize| match &results[i] {
                        Some(Exit::Outcome(o, _)) => Some(o.as_ref()),
                        _ => None,
                    };
                    for (out, conds) in &c.outcome_map {
                        if conds.iter().all(|(i, want)| outcome_of(*i) == Some(want.as_str())) {
                            return Exit::Outcome(Cow::Borrowed(out), None);
                        }
                    }
                    let summary: Vec<String> = c
                        .branches
                        .iter()
                        .enumerate()
                        .map(|(i, b)| format!("{}: {}", b.name, outcome_of(i).unwrap_or("halted")))
                        .collect();
                    Exit::Outcome(
                        c.otherwise.as_deref().unwrap_or(ERROR_OUTCOME).into(),
                        Some(summary.join(", ")),
                    )
                }
            }
        })
    }
}
