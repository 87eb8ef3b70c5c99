use super::*;

impl<'a> Executor<'a> {
    pub(super) fn run_skill(
        &self,
        st: &'a State,
        c: &'a SkillCall,
        token: &Arc<Token>,
        attempt: u32,
        iteration: u64,
    ) -> Exit<'a> {
        let Some(entry) = self.registry.skills.get(&c.skill) else {
            return Exit::Outcome(ERROR_OUTCOME.into(), Some(format!("skill `{}` is not loaded", c.skill)));
        };
        let resolved;
        let params: &[u8] = match &c.constant_json {
            Some(p) => p,
            None => {
                let now = self.shared.now();
                let bb = self.shared.blackboard.lock().unwrap_or_else(|e| e.into_inner());
                let v = c.params.resolve(&bb, now);
                drop(bb);
                match v {
                    Ok(v) => {
                        resolved = serde_json::to_vec(&v).unwrap_or_default();
                        &resolved
                    }
                    Err(why) => {
                        return Exit::Outcome(ERROR_OUTCOME.into(), Some(format!("{why} when {} starts", st.path)));
                    }
                }
            }
        };
        let call = Call {
            state: &st.path,
            params,
            // Each iteration of a loop draws afresh (the first as a state
            // without a loop does).
            seed: seed_for(self.options.seed, st.seed_key ^ iteration_key(iteration), attempt),
            attempt,
        };
        let returned = hostcalls::with_host_api(&self.shared, token, &st.path, &c.feedback, |api| {
            self.registry.run(entry, &call, api, self.grace())
        });
        let r = returned.reply();
        if r.halted || token.is_cancelled() {
            return Exit::Halted(r.halted.then(|| r.message.map(str::to_owned)).flatten());
        }
        // Results are parsed only when the state keeps some.
        if !c.results.is_empty()
            && let Some(json) = r.results
        {
            match serde_json::from_slice::<Value>(json) {
                Ok(Value::Object(mut results)) => {
                    for (rk, bk) in &c.results {
                        if let Some(v) = results.remove(rk) {
                            self.set(&st.path, bk, v);
                        } else if c.unlisted.contains(rk) {
                            return Exit::Outcome(
                                ERROR_OUTCOME.into(),
                                Some(format!("skill `{}` returned no result `{rk}` (for `{bk}`)", c.skill)),
                            );
                        }
                    }
                }
                Ok(_) => {}
                Err(e) => {
                    return Exit::Outcome(
                        ERROR_OUTCOME.into(),
                        Some(format!("skill `{}` returned results that are not JSON: {e}", c.skill)),
                    );
                }
            }
        }
        // The outcome as the mission spells it (no copy), else as returned.
        let outcome = match st.outcomes.iter().find(|o| o.as_str() == r.outcome) {
            Some(o) => Cow::Borrowed(o.as_str()),
            None => Cow::Owned(r.outcome.to_owned()),
        };
        Exit::Outcome(outcome, r.message.map(str::to_owned))
    }
}

/// An iteration's share of a skill's seed: 0 for the first.
fn iteration_key(iteration: u64) -> u64 {
    if iteration == 0 {
        0
    } else {
        iteration.wrapping_mul(0xd6e8_feb8_6659_fd93).rotate_left(17) | 1
    }
}
