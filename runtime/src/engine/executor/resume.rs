use super::*;

/// Where a dead run stood, read from its journal (see [`Resume::from_journal`]).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Resume {
    /// The blackboard as the journal left it.
    pub blackboard: BTreeMap<String, Value>,
    /// States entered and not exited, with their attempt: they are entered
    /// again (at least once semantics for their skills).
    pub open: BTreeMap<String, u32>,
    /// The seq of the journal's last event.
    pub last_seq: u64,
    /// Its `elapsed`.
    pub elapsed: f64,
    /// Loops under way: state path -> the iteration to go on with (the
    /// iterations before it ended and go on after).
    pub iterations: BTreeMap<String, u64>,
}

impl Resume {
    /// Reads where a run stood from its journal's events. Errors when the
    /// run finished or the journal is not a run's.
    pub fn from_journal(events: &[Event]) -> Result<Self, ResumeError> {
        if !events.first().is_some_and(|e| e.event == Kind::MissionStarted) {
            return Err(ResumeError::NotARun);
        }
        if events.iter().any(|e| e.event == Kind::MissionFinished) {
            return Err(ResumeError::Finished);
        }
        let mut r = Resume::default();
        for (i, e) in events.iter().enumerate() {
            if e.seq != i as u64 {
                return Err(ResumeError::Gap { index: i, seq: e.seq });
            }
            match e.event {
                Kind::BlackboardSet => {
                    if let (Some(k), Some(v)) = (&e.key, &e.value) {
                        r.blackboard.insert(k.clone(), v.clone());
                    }
                }
                Kind::StateEntered => {
                    if let Some(s) = &e.state {
                        r.open.insert(s.clone(), e.attempt.unwrap_or(0));
                    }
                }
                Kind::StateExited => {
                    if let Some(s) = &e.state {
                        r.open.remove(s);
                        match e.next.as_deref().and_then(next_iteration) {
                            Some(i) => r.iterations.insert(s.clone(), i),
                            None => r.iterations.remove(s),
                        };
                    }
                }
                _ => {}
            }
            r.last_seq = e.seq;
            r.elapsed = e.elapsed;
        }
        Ok(r)
    }
}

/// The iteration an exit's `next` names (`PATH (iteration N)`).
fn next_iteration(next: &str) -> Option<u64> {
    next.strip_suffix(')')?.rsplit_once(" (iteration ")?.1.parse().ok()
}

/// Why a journal cannot be resumed.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum ResumeError {
    /// Its first event is not `mission_started`.
    #[error("it does not begin with mission_started")]
    NotARun,
    /// The run ended.
    #[error("the run already finished (mission_finished is in it)")]
    Finished,
    /// Events are missing.
    #[error("it has a gap: event {index} has seq {seq}")]
    Gap {
        /// The event's place in the journal.
        index: usize,
        /// Its seq.
        seq: u64,
    },
}
