//! Concurrent states: their mode, branches and how their outcome is decided.

use super::Builder;
use crate::model::diag::list;
use crate::model::mission::{Concurrent, Mode, State, valid_name};
use crate::model::raw::{RawConcurrent, Spanned, pos};

impl Builder<'_> {
    /// A concurrent state and the outcomes it can end with.
    pub(super) fn concurrent(
        &mut self,
        path: &str,
        ypath: &str,
        c: &Spanned<RawConcurrent>,
    ) -> (Concurrent, Vec<String>) {
        let r = &c.value;
        let mode = self.mode(ypath, r);
        if r.branches.value.0.is_empty() {
            self.err(
                pos(&r.branches),
                &format!("{ypath}.branches"),
                "a concurrent state needs at least one branch",
            );
        }
        let mut branches = Vec::new();
        for (k, b) in &r.branches.value.0 {
            branches.push(self.state(path, &format!("{ypath}.branches.{}", k.value), k, b, None));
        }
        let (outcome_map, mut outcomes) = match mode {
            Mode::First => (Vec::new(), self.first_outcomes(ypath, r, &branches)),
            Mode::All => self.all_outcomes(ypath, c, &branches),
        };
        let (succeed_when, fail_when, judge) = self.thresholds(ypath, r, mode, &branches, &mut outcomes);
        let cc = Concurrent {
            mode,
            branches,
            outcome_map,
            otherwise: r.otherwise.as_ref().map(|o| o.value.clone()),
            succeed_when,
            fail_when,
            judge,
        };
        (cc, outcomes)
    }

    fn mode(&mut self, ypath: &str, r: &RawConcurrent) -> Mode {
        match r.mode.value.as_str() {
            "first" => Mode::First,
            "all" => Mode::All,
            other => {
                self.err(
                    pos(&r.mode),
                    &format!("{ypath}.mode"),
                    format!("unknown concurrency mode `{other}`"),
                )
                .help = Some(
                    "use `first` (first branch to end decides) or `all` (wait for all, `outcome_map` decides)"
                        .to_owned(),
                );
                Mode::All
            }
        }
    }

    /// `mode: first`: any branch's outcome ends the state with it.
    fn first_outcomes(&mut self, ypath: &str, r: &RawConcurrent, branches: &[State]) -> Vec<String> {
        let mut outcomes = Vec::new();
        for b in branches {
            for o in &b.outcomes {
                if !outcomes.contains(o) {
                    outcomes.push(o.clone());
                }
            }
        }
        if let Some(m) = &r.outcome_map {
            self.err(
                pos(m),
                &format!("{ypath}.outcome_map"),
                "`outcome_map` only applies to `mode: all`",
            );
        }
        if let Some(o) = &r.otherwise {
            self.err(
                pos(o),
                &format!("{ypath}.otherwise"),
                "`otherwise` only applies to `mode: all`",
            );
        }
        outcomes
    }

    /// `mode: all`: the `outcome_map` entries, each a condition on the
    /// branches' outcomes, and `otherwise`.
    #[allow(clippy::type_complexity)]
    fn all_outcomes(
        &mut self,
        ypath: &str,
        c: &Spanned<RawConcurrent>,
        branches: &[State],
    ) -> (Vec<(String, Vec<(usize, String)>)>, Vec<String>) {
        let r = &c.value;
        let mut outcome_map = Vec::new();
        let mut outcomes = Vec::new();
        if let Some(m) = &r.outcome_map {
            for (out, conds) in &m.value.0 {
                let mp = format!("{ypath}.outcome_map.{}", out.value);
                if !valid_name(&out.value) {
                    self.err(pos(out), &mp, format!("invalid outcome name `{}`", out.value));
                }
                let mut cs = Vec::new();
                for (bname, bout) in &conds.value.0 {
                    let Some(i) = branches.iter().position(|b| b.name == bname.value) else {
                        self.err(
                            pos(bname),
                            &format!("{mp}.{}", bname.value),
                            format!("no branch named `{}`", bname.value),
                        )
                        .help = Some(format!("branches: {}", list(branches.iter().map(|b| b.name.as_str()))));
                        continue;
                    };
                    if branches[i].outcomes_known && !branches[i].outcomes.contains(&bout.value) {
                        self.err(
                            pos(bout),
                            &format!("{mp}.{}", bname.value),
                            format!("branch `{}` never ends with `{}`", bname.value, bout.value),
                        )
                        .help = Some(format!("it can end with {}", list(&branches[i].outcomes)));
                    }
                    cs.push((i, bout.value.clone()));
                }
                if !outcomes.contains(&out.value) {
                    outcomes.push(out.value.clone());
                }
                outcome_map.push((out.value.clone(), cs));
            }
        }
        match &r.otherwise {
            Some(o) => {
                if !outcomes.contains(&o.value) {
                    outcomes.push(o.value.clone());
                }
            }
            None => {
                self.err(
                    pos(c),
                    ypath,
                    "`mode: all` needs `otherwise`: the outcome when no `outcome_map` entry holds",
                )
                .help = Some("e.g. `otherwise: failed`".to_owned());
            }
        }
        (outcome_map, outcomes)
    }
}
