//! Machines: their outcomes, states, initial state and reachability.

use std::collections::{BTreeSet, HashMap};

use petgraph::graph::{Graph, NodeIndex};
use petgraph::visit::Dfs;

use super::{Builder, names};
use crate::model::diag::{Diagnostic, did_you_mean, list};
use crate::model::mission::{Machine, State, Target, valid_name};
use crate::model::raw::{RawState, Spanned, SpannedMap, pos};

/// A YAML path under `ypath` ("" at top level).
fn under(ypath: &str, k: &str) -> String {
    if ypath.is_empty() {
        k.to_owned()
    } else {
        format!("{ypath}.{k}")
    }
}

impl Builder<'_> {
    /// Builds a machine. `ypath` is the YAML path of the mapping holding
    /// `outcomes`/`initial`/`states` ("" at top level).
    pub(super) fn machine(
        &mut self,
        path: &str,
        ypath: &str,
        outcomes: &Spanned<Vec<Spanned<String>>>,
        initial: &Spanned<String>,
        states: &Spanned<SpannedMap<Spanned<Box<RawState>>>>,
    ) -> Machine {
        let outs = self.machine_outcomes(ypath, outcomes);
        let state_names: Vec<String> = states.value.keys().map(str::to_owned).collect();
        // Names to indices, the first of a name winning: transitions are
        // resolved through it, so loading stays linear in the states.
        let mut index: HashMap<&str, usize> = HashMap::with_capacity(state_names.len());
        for (i, n) in state_names.iter().enumerate() {
            index.entry(n.as_str()).or_insert(i);
        }
        for o in &outcomes.value {
            if index.contains_key(o.value.as_str()) {
                self.err(
                    pos(o),
                    &under(ypath, "outcomes"),
                    format!("`{}` is both a state and an outcome of this machine", o.value),
                )
                .help = Some("rename one of them so transitions are unambiguous".to_owned());
            }
        }
        if states.value.0.is_empty() {
            self.err(
                pos(states),
                &under(ypath, "states"),
                "a machine needs at least one state",
            );
        }
        let initial_idx = self.initial_index(ypath, initial, &index, &state_names);
        let mut built = Vec::new();
        let states_yp = under(ypath, "states");
        for (k, st) in &states.value.0 {
            let sp = format!("{states_yp}.{}", k.value);
            let state = self.state(path, &sp, k, st, Some((&state_names, &index, &outs)));
            built.push(state);
        }
        self.check_reachable(&built, states, initial, initial_idx, &states_yp);
        self.warn_unreached_outcomes(ypath, outcomes, &built);
        Machine {
            path: path.to_owned(),
            initial: initial_idx,
            states: built,
            outcomes: outs,
            scope: None,
        }
    }

    /// The machine's outcomes, each checked: at least one, no repeats,
    /// valid names.
    fn machine_outcomes(&mut self, ypath: &str, outcomes: &Spanned<Vec<Spanned<String>>>) -> Vec<String> {
        let outs = names(outcomes);
        if outs.is_empty() {
            self.err(
                pos(outcomes),
                &under(ypath, "outcomes"),
                "a machine needs at least one outcome",
            );
        }
        let mut seen = BTreeSet::new();
        for o in &outcomes.value {
            if !seen.insert(o.value.clone()) {
                self.err(
                    pos(o),
                    &under(ypath, "outcomes"),
                    format!("outcome `{}` is listed twice", o.value),
                );
            }
            if !valid_name(&o.value) {
                self.err(
                    pos(o),
                    &under(ypath, "outcomes"),
                    format!("invalid outcome name `{}`", o.value),
                );
            }
        }
        outs
    }

    /// The index of the initial state (0, after an error, when there is
    /// no such state).
    fn initial_index(
        &mut self,
        ypath: &str,
        initial: &Spanned<String>,
        index: &HashMap<&str, usize>,
        state_names: &[String],
    ) -> usize {
        if let Some(&i) = index.get(initial.value.as_str()) {
            return i;
        }
        let d = self.err(
            pos(initial),
            &under(ypath, "initial"),
            format!("initial state `{}` does not exist", initial.value),
        );
        d.help = Some(
            match did_you_mean(&initial.value, state_names.iter().map(String::as_str)) {
                Some(m) => format!("did you mean `{m}`?"),
                None => format!("states of this machine: {}", list(state_names)),
            },
        );
        0
    }

    /// Reachability over transitions, from the initial state (node `i` of
    /// the graph is state `i`: no hashing).
    fn check_reachable(
        &mut self,
        built: &[State],
        states: &Spanned<SpannedMap<Spanned<Box<RawState>>>>,
        initial: &Spanned<String>,
        initial_idx: usize,
        states_yp: &str,
    ) {
        if built.is_empty() {
            return;
        }
        let mut g = Graph::<(), ()>::with_capacity(built.len(), built.len());
        for _ in built {
            g.add_node(());
        }
        for (i, s) in built.iter().enumerate() {
            let guarded = s.guarded().iter().flat_map(|(_, alts)| alts.iter().map(|(_, t)| t));
            for t in s.transitions.iter().map(|(_, t)| t).chain(guarded) {
                if let Target::State(j) = t {
                    g.add_edge(NodeIndex::new(i), NodeIndex::new(*j), ());
                }
            }
        }
        let mut dfs = Dfs::new(&g, NodeIndex::new(initial_idx));
        while dfs.next(&g).is_some() {}
        for (i, (k, _)) in states.value.0.iter().enumerate() {
            if !dfs.discovered.contains(i) {
                self.err(
                    pos(k),
                    &format!("{states_yp}.{}", k.value),
                    format!(
                        "state `{}` can never be reached from the initial state `{}`",
                        k.value, initial.value
                    ),
                )
                .help = Some("add a transition to it, or remove it".to_owned());
            }
        }
    }

    /// An outcome no transition leads to is dead weight for the parent,
    /// which must still handle it: say so.
    fn warn_unreached_outcomes(&mut self, ypath: &str, outcomes: &Spanned<Vec<Spanned<String>>>, built: &[State]) {
        for o in &outcomes.value {
            let reached = built.iter().any(|s| {
                let guarded = s.guarded().iter().flat_map(|(_, alts)| alts.iter().map(|(_, t)| t));
                s.transitions
                    .iter()
                    .map(|(_, t)| t)
                    .chain(guarded)
                    .any(|t| matches!(t, Target::Exit(e) if *e == o.value))
            });
            if !reached && !built.is_empty() {
                self.diags.push(
                    Diagnostic::warning(
                        pos(o),
                        under(ypath, "outcomes"),
                        format!("no transition ends this machine with `{}`", o.value),
                    )
                    .with_help("remove the outcome, or add a transition that leads to it"),
                );
            }
        }
    }
}
