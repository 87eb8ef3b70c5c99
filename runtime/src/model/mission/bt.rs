//! Behaviour-tree nodes, checked: what a tree-node state runs, and how a
//! child's outcome counts (success, failure or skipped) for its parent
//! node and for a concurrent state's thresholds.

use std::time::Duration;

use mission_sdk::ERROR_OUTCOME;

use super::{Expr, FAILED_OUTCOME, SKIPPED_OUTCOME, State, TIMEOUT_OUTCOME, WHILE_FALSE_OUTCOME};

/// Outcome of a tree node that succeeded.
pub const SUCCESS_OUTCOME: &str = "success";

/// Outcome of a tree node that failed.
pub const FAILURE_OUTCOME: &str = "failure";

/// The outcomes that count as failure when a node gives no `success:`
/// list: `failure` (a tree node), `failed` (`failure_if`, a concurrent
/// state's `fail_when`), `error`, `timeout` and `while_false`.
pub const FAILURE_OUTCOMES: [&str; 5] = [
    FAILURE_OUTCOME,
    FAILED_OUTCOME,
    ERROR_OUTCOME,
    TIMEOUT_OUTCOME,
    WHILE_FALSE_OUTCOME,
];

/// How a child's outcome counts for its parent node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Class {
    /// BT.CPP's SUCCESS.
    Success,
    /// BT.CPP's FAILURE.
    Failure,
    /// BT.CPP's SKIPPED: the outcome `skipped` (`skip_if`, `run_once`).
    Skipped,
}

/// Which outcomes count as success: the rule of a node, or of a concurrent
/// state's thresholds.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct Judge {
    /// `success: [...]`: exactly these are success; `None`: all but
    /// `skipped` and [`FAILURE_OUTCOMES`].
    pub success: Option<Vec<String>>,
}

impl Judge {
    /// How `outcome` counts: with a `success:` list, success when listed,
    /// else skipped when `skipped`, else failure; without, skipped when
    /// `skipped`, failure when one of [`FAILURE_OUTCOMES`], else success.
    pub fn class(&self, outcome: &str) -> Class {
        match &self.success {
            Some(list) if list.iter().any(|s| s == outcome) => Class::Success,
            _ if outcome == SKIPPED_OUTCOME => Class::Skipped,
            Some(_) => Class::Failure,
            None if FAILURE_OUTCOMES.contains(&outcome) => Class::Failure,
            None => Class::Success,
        }
    }
}

/// A behaviour-tree node a state runs.
#[derive(Debug, Clone)]
pub struct Tree {
    /// Which node.
    pub kind: Node,
    /// Its children, in order (none for a condition, one for a decorator).
    pub children: Vec<State>,
    /// How the children's outcomes count.
    pub judge: Judge,
    /// Reactive nodes: for each child that is a condition (a `condition`,
    /// or sequences, fallbacks, inverters and forced results of
    /// conditions, with none of the state keys that change how a state
    /// runs), the expression watched while a later child runs: the
    /// condition (`reactive_sequence`: the running child is halted when it
    /// stops holding) or its negation (`reactive_fallback`: halted when it
    /// starts holding). Empty for the other nodes.
    pub watch: Vec<Option<Expr>>,
}

impl Tree {
    /// What graphs and monitors show: the node and its parameters.
    pub fn label(&self) -> String {
        let n = self.children.len();
        match &self.kind {
            Node::Condition(e) => format!("condition {}", e.source()),
            Node::Parallel { success, failure, .. } => {
                format!("parallel: success {success} of {n}, failure {failure} of {n}")
            }
            Node::Repeat(t) => match t {
                Some(t) => format!("repeat {t} times"),
                None => "repeat forever".to_owned(),
            },
            Node::RetryUntilSuccessful(t) => match t {
                Some(t) => format!("retry_until_successful, {t} attempts"),
                None => "retry_until_successful, forever".to_owned(),
            },
            Node::Delay(d) => format!("delay {} s", d.as_secs_f64()),
            Node::RunOnce { then_skip: true } => "run_once, then skipped".to_owned(),
            Node::RunOnce { then_skip: false } => "run_once, then its result".to_owned(),
            other => other.key().to_owned(),
        }
    }
}

/// The node kinds, with their parameters (BT.CPP v4's semantics; see
/// docs/mission-format.md).
#[derive(Debug, Clone)]
pub enum Node {
    /// `condition: EXPR`: `success` when it holds, else `failure`.
    Condition(Expr),
    /// Children in order; the first failure fails it.
    Sequence,
    /// Children in order; the first success succeeds it.
    Fallback,
    /// A sequence whose passed conditions are watched while later
    /// children run.
    ReactiveSequence,
    /// A fallback whose failed conditions are watched while later children
    /// run.
    ReactiveFallback,
    /// Children together.
    Parallel {
        /// Successes that end it with `success` (resolved: 1..=n).
        success: usize,
        /// Failures that end it with `failure` (resolved: 1..=n).
        failure: usize,
        /// The success count was given as all (negative): skipped children
        /// count towards it, as in BT.CPP.
        success_all: bool,
    },
    /// Success and failure swapped.
    Inverter,
    /// Success once the child ends.
    ForceSuccess,
    /// Failure once the child ends.
    ForceFailure,
    /// The child again while it succeeds, this many successes (`None`:
    /// forever).
    Repeat(Option<u32>),
    /// The child again while it fails, this many tries at most (`None`:
    /// forever).
    RetryUntilSuccessful(Option<u32>),
    /// Waits, then runs the child.
    Delay(Duration),
    /// The child on the first entry only; later entries end `skipped`
    /// (`then_skip`) or as the first did.
    RunOnce {
        /// End later entries with `skipped`.
        then_skip: bool,
    },
    /// The child again while it succeeds.
    KeepRunningUntilFailure,
}

impl Node {
    /// The state key that writes it.
    pub fn key(&self) -> &'static str {
        match self {
            Node::Condition(_) => "condition",
            Node::Sequence => "sequence",
            Node::Fallback => "fallback",
            Node::ReactiveSequence => "reactive_sequence",
            Node::ReactiveFallback => "reactive_fallback",
            Node::Parallel { .. } => "parallel",
            Node::Inverter => "inverter",
            Node::ForceSuccess => "force_success",
            Node::ForceFailure => "force_failure",
            Node::Repeat(_) => "repeat",
            Node::RetryUntilSuccessful(_) => "retry_until_successful",
            Node::Delay(_) => "delay",
            Node::RunOnce { .. } => "run_once",
            Node::KeepRunningUntilFailure => "keep_running_until_failure",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn outcomes_count_by_the_documented_rule() {
        let d = Judge::default();
        assert_eq!(d.class("done"), Class::Success);
        assert_eq!(d.class("low"), Class::Success);
        assert_eq!(d.class("skipped"), Class::Skipped);
        for f in FAILURE_OUTCOMES {
            assert_eq!(d.class(f), Class::Failure, "{f}");
        }
        let listed = Judge {
            success: Some(vec!["high".into()]),
        };
        assert_eq!(listed.class("high"), Class::Success);
        assert_eq!(listed.class("low"), Class::Failure);
        assert_eq!(listed.class("done"), Class::Failure);
        assert_eq!(listed.class("skipped"), Class::Skipped);
        let skip_ok = Judge {
            success: Some(vec!["skipped".into()]),
        };
        assert_eq!(skip_ok.class("skipped"), Class::Success);
    }
}
