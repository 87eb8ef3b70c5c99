//! The hierarchical state machine executor.
//!
//! One thread runs the mission; a skill runs on the thread of the state
//! that started it (the executor thread, or one thread per branch of a
//! concurrent state), so a skill that returns at once costs no thread
//! switch. Halting is cooperative and explicit: a state being left has its
//! cancellation token set, the skill sees it through its context and
//! returns, and only then is the next state entered. Other threads (Ctrl-C,
//! remote control) act through an [`ExecutorHandle`].

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::ffi::c_void;
use std::sync::atomic::{AtomicBool, AtomicU8, Ordering};
use std::sync::{Arc, Condvar, Mutex, mpsc};
use std::time::{Duration, Instant};

use mission_sdk::ERROR_OUTCOME;
use mission_sdk::abi::{HostApi, RBytes, RStr};
use serde_json::Value;

use crate::engine::clock::Clock;
use crate::engine::events::{Bus, Data, Event, Kind};
use crate::model::mission::{Body, Concurrent, Machine, Mission, Mode, SkillCall, State, TIMEOUT_OUTCOME, Target};
use crate::plugins::plugin::{Call, Isolation, Registry};
use mission_bus::Bus as Net;

mod bt;
mod concurrent;
mod control;
mod flow;
mod hostcalls;
mod machine;
mod resume;
mod skill;

pub use control::{AbandonHook, ExecutorHandle, Token};
use control::{Active, HookSlot, Shared, Watch};
pub use resume::{Resume, ResumeError};

/// Outcome of a mission stopped by Ctrl-C.
pub const INTERRUPTED: &str = "interrupted";
/// Outcome of a mission stopped by an abort command.
pub const ABORTED: &str = "aborted";
/// Outcome of a mission stopped by an emergency stop.
pub const ESTOPPED: &str = "estopped";

/// Why the whole run was stopped from outside.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Stop {
    /// Ctrl-C.
    Interrupted,
    /// An abort command.
    Aborted,
    /// An emergency stop.
    Estopped,
}

/// How a state ended, seen from its parent.
#[derive(Debug, Clone, PartialEq)]
pub enum Exit<'m> {
    /// It ended by itself with this outcome (and message); borrowed from
    /// the mission when it is one the mission names.
    Outcome(Cow<'m, str>, Option<String>),
    /// It was halted from above (with what happened to its skill, when
    /// there is something to say: killed, abandoned).
    Halted(Option<String>),
}

/// Settings of one run.
#[derive(Debug, Clone, Default)]
pub struct RunOptions {
    /// The run's seed; every skill's generator derives from it.
    pub seed: u64,
    /// Run id (journal name, event field).
    pub run_id: String,
    /// Blackboard values that replace the mission's initial ones.
    pub overrides: Vec<(String, Value)>,
    /// The zenoh session skills reach through their bus host calls (none:
    /// those calls answer "unavailable").
    pub net: Option<Net>,
    /// How long a halted skill may take to return before it is killed
    /// (hosted) or abandoned (inline); `None`: [`DEFAULT_HALT_GRACE`].
    pub halt_grace: Option<Duration>,
    /// Go on with a run whose runtime died instead of starting afresh.
    pub resume: Option<Resume>,
    /// The simulated world the run's robot lives in, when the runtime
    /// started it (journaled, so a replay can draw its map).
    pub world: Option<String>,
    /// That world's map as monitors draw it (walls, start, objects),
    /// journaled with it.
    pub map: Option<Value>,
    /// The guard that keeps skills' commands to one robot per name (and
    /// knows which robots the run drives); none: unguarded.
    pub robots: Option<Arc<crate::engine::robots::RobotGuard>>,
    /// The mission's clock (`timeout:`, skills' waits and deadlines); none:
    /// wall time from the start of the run.
    pub clock: Option<Clock>,
    /// How long a robot's link may be down before its skill gives up on
    /// it (skills read it through the `link.grace` host service); `None`:
    /// the mission's `link_grace:`, else [`DEFAULT_LINK_GRACE`].
    pub link_grace: Option<Duration>,
}

/// Default of [`RunOptions::halt_grace`].
pub const DEFAULT_HALT_GRACE: Duration = Duration::from_secs(2);

/// How a run ended.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// The mission's final outcome (or `interrupted` / `aborted`).
    pub outcome: String,
    /// Whether it is one of the mission's success outcomes.
    pub success: bool,
    /// Set when the run was stopped from outside.
    pub stopped: Option<Stop>,
    /// Number of events emitted.
    pub events: u64,
    /// The final blackboard.
    pub blackboard: BTreeMap<String, Value>,
}

/// Runs one mission against a registry of skills.
#[derive(Debug)]
pub struct Executor<'a> {
    mission: &'a Mission,
    registry: &'a Registry,
    shared: Arc<Shared>,
    options: RunOptions,
    /// Resuming: the states still to enter again, with their attempt.
    resume_at: Mutex<BTreeMap<String, u32>>,
    /// True while `resume_at` is not empty (keeps its lock off the path
    /// of every state of an ordinary run).
    resuming: AtomicBool,
    /// Resuming: loops under way and the iteration each goes on with.
    resume_iterations: Mutex<BTreeMap<String, u64>>,
    /// What each `run_once` node's first run returned.
    once: bt::Once,
}

impl<'a> Executor<'a> {
    /// Prepares a run; events go to `bus`.
    pub fn new(mission: &'a Mission, registry: &'a Registry, bus: Bus, options: RunOptions) -> Self {
        let clock = options.clock.clone().unwrap_or_else(Clock::wall);
        bus.set_clock(clock.clone());
        let shared = Arc::new(Shared {
            bus,
            root: Token::root(clock),
            paused: AtomicBool::new(false),
            stop: AtomicU8::new(0),
            wake: (Mutex::new(()), Condvar::new()),
            active: Mutex::new(Vec::new()),
            blackboard: Mutex::new(BTreeMap::new()),
            net: options.net.clone(),
            robots: options.robots.clone(),
            abandon: Mutex::new(HookSlot::default()),
            finished: AtomicBool::new(false),
            guards: Mutex::new(Vec::new()),
            n_guards: std::sync::atomic::AtomicUsize::new(0),
            link_grace: options
                .link_grace
                .or(mission.link_grace)
                .unwrap_or(mission_sdk::robot::DEFAULT_LINK_GRACE),
        });
        if let Some(g) = &options.robots {
            let weak = Arc::downgrade(&shared);
            g.set_reporter(move |n| {
                if let Some(sh) = weak.upgrade() {
                    let mut e = Event::new(Kind::Robot);
                    e.level = Some(if n.refused { "error" } else { "info" }.to_owned());
                    e.message = Some(n.message.clone());
                    e.data = Some(serde_json::json!({"robot": n.robot, "zids": n.zids, "refused": n.refused}).into());
                    sh.bus.emit(e);
                }
            });
        }
        Self {
            mission,
            registry,
            shared,
            options,
            resume_at: Mutex::new(BTreeMap::new()),
            resuming: AtomicBool::new(false),
            resume_iterations: Mutex::new(BTreeMap::new()),
            once: bt::Once::default(),
        }
    }

    /// A handle for pause/resume/abort/interrupt from other threads.
    pub fn handle(&self) -> ExecutorHandle {
        ExecutorHandle(Arc::clone(&self.shared))
    }

    /// The event bus (to add sinks before running).
    pub fn bus(&self) -> &Bus {
        &self.shared.bus
    }

    /// Sets what happens when the watchdog abandons an inline skill that
    /// ignored its halt for the grace period. The run's last events
    /// (`state_exited`, `mission_finished`) are emitted first; without a
    /// hook, [`Executor::run`] stays blocked in the skill.
    pub fn on_abandon(&self, hook: AbandonHook) {
        self.shared.abandon.lock().unwrap_or_else(|e| e.into_inner()).0 = Some(hook);
    }

    fn grace(&self) -> Duration {
        self.options.halt_grace.unwrap_or(DEFAULT_HALT_GRACE)
    }

    fn finish(&self, outcome: String, success: bool, message: Option<String>) -> RunSummary {
        let mut e = Event::new(Kind::MissionFinished);
        e.outcome = Some(outcome.clone());
        e.success = Some(success);
        e.message = message;
        e.mission = Some(self.mission.name.clone());
        let last = self.shared.bus.emit(e);
        RunSummary {
            outcome,
            success,
            stopped: self.shared.stop_reason(),
            events: last + 1,
            blackboard: self.handle().blackboard(),
        }
    }

    /// Runs the mission to its end.
    pub fn run(&self) -> RunSummary {
        if let Some(r) = &self.options.resume {
            self.begin_resumed(r);
        } else {
            self.begin();
        }
        self.run_rest()
    }

    fn begin_resumed(&self, r: &Resume) {
        let mut e = Event::new(Kind::MissionResumed);
        e.mission = Some(self.mission.name.clone());
        e.run = Some(self.options.run_id.clone());
        e.seed = Some(self.options.seed);
        let open: Vec<&String> = r.open.keys().collect();
        e.message = Some(format!(
            "its runtime died after seq {}; entering again: {}",
            r.last_seq,
            if open.is_empty() {
                "the initial state".to_owned()
            } else {
                open.iter().map(|s| s.as_str()).collect::<Vec<_>>().join(", ")
            }
        ));
        e.data = Some(serde_json::json!({"after_seq": r.last_seq, "states": open}).into());
        self.shared.bus.emit(e);
        *self.shared.blackboard.lock().unwrap_or_else(|e| e.into_inner()) = r.blackboard.clone();
        *self.resume_at.lock().unwrap_or_else(|e| e.into_inner()) = r.open.clone();
        *self.resume_iterations.lock().unwrap_or_else(|e| e.into_inner()) = r.iterations.clone();
        self.resuming.store(!r.open.is_empty(), Ordering::Release);
    }

    fn begin(&self) {
        let m = self.mission;
        let mut e = Event::new(Kind::MissionStarted);
        e.mission = Some(m.name.clone());
        e.file = Some(m.file.display().to_string());
        e.seed = Some(self.options.seed);
        e.run = Some(self.options.run_id.clone());
        self.shared.bus.emit_with(|| {
            e.data = Some(self.described());
            e
        });
        let mut initial: Vec<(String, Value)> = m.blackboard.clone();
        for (k, v) in &self.options.overrides {
            match initial.iter_mut().find(|(key, _)| key == k) {
                Some(slot) => slot.1 = v.clone(),
                None => initial.push((k.clone(), v.clone())),
            }
        }
        for (k, v) in initial {
            self.set(&m.name, &k, v);
        }
    }

    /// What a monitor needs to draw the run without asking anyone: the
    /// machine tree, each skill's declared feedback schema, the world.
    fn described(&self) -> Data {
        let mut skills = serde_json::Map::new();
        fn used<'m>(states: &'m [State], out: &mut Vec<&'m str>) {
            for s in states {
                match &s.body {
                    Body::Skill(c) => out.push(&c.skill),
                    Body::Machine(mm) => used(&mm.states, out),
                    Body::Concurrent(c) => used(&c.branches, out),
                    Body::Tree(t) => used(&t.children, out),
                    Body::Set(_) | Body::Choice => {}
                }
            }
        }
        let mut names = Vec::new();
        used(&self.mission.root.states, &mut names);
        for n in names {
            if !skills.contains_key(n)
                && let Some(entry) = self.registry.skills.get(n)
                && !entry.manifest.feedback.is_null()
            {
                skills.insert(n.to_owned(), entry.manifest.feedback.clone());
            }
        }
        // The machine tree is encoded once per loaded mission, not per run.
        let mut d = vec![
            ("machine", Data::Encoded(crate::model::tree::encoded(self.mission))),
            ("feedback", Data::Value(Value::Object(skills))),
            ("clock", Data::Value(self.shared.root.clock.describe())),
        ];
        if let Some(w) = &self.options.world {
            d.push(("world", Data::Value(Value::String(w.clone()))));
        }
        if let Some(m) = &self.options.map {
            d.push(("map", Data::Value(m.clone())));
        }
        // Which robots the run drives: the embedded world's, or those found
        // on the network, by zenoh id.
        if let Some(g) = &self.options.robots {
            let mut drives = serde_json::Map::new();
            drives.insert(
                "source".into(),
                Value::String(
                    if self.options.world.is_some() {
                        "embedded"
                    } else {
                        "network"
                    }
                    .into(),
                ),
            );
            if let Some(w) = &self.options.world {
                drives.insert("world".into(), Value::String(w.clone()));
            }
            let robots = g.driven().into_iter().map(|(n, z)| (n, Value::String(z))).collect();
            drives.insert("robots".into(), Value::Object(robots));
            d.push(("drives", Data::Value(Value::Object(drives))));
        }
        Data::Object(d)
    }

    fn run_rest(&self) -> RunSummary {
        let m = self.mission;
        let any_inline = self.registry.plugins.iter().any(|p| p.isolation == Isolation::Inline);
        let exit = std::thread::scope(|s| {
            if any_inline {
                let _ = std::thread::Builder::new()
                    .name("watchdog".into())
                    .spawn_scoped(s, || self.watchdog());
            }
            let exit = self.run_machine(&m.root, &self.shared.root);
            let first = !self.shared.finished.swap(true, Ordering::AcqRel);
            self.shared.notify();
            first.then_some(exit)
        });
        let Some(exit) = exit else {
            // Abandoned by the watchdog, which ended the run; only reached
            // when the stuck skill returned after all.
            return RunSummary {
                outcome: ERROR_OUTCOME.to_owned(),
                success: false,
                stopped: self.shared.stop_reason(),
                events: self.shared.bus.next_seq(),
                blackboard: self.handle().blackboard(),
            };
        };
        let (outcome, message) = match exit {
            Exit::Outcome(o, msg) => (o.into_owned(), msg),
            Exit::Halted(_) => {
                let (o, why) = stop_outcome(self.shared.stop_reason().unwrap_or(Stop::Interrupted));
                (o.to_owned(), Some(why.to_owned()))
            }
        };
        let success = m.success.contains(&outcome) && self.shared.stop_reason().is_none();
        self.finish(outcome, success, message)
    }

    fn set(&self, state: &str, key: &str, value: Value) {
        self.shared.set(state, key, value);
    }

    /// The state of `m` to start at: the initial one, or, resuming, the
    /// one the dead run was in.
    fn start_of(&self, m: &Machine) -> usize {
        if !self.resuming.load(Ordering::Acquire) {
            return m.initial;
        }
        let plan = self.resume_at.lock().unwrap_or_else(|e| e.into_inner());
        m.states
            .iter()
            .position(|s| plan.contains_key(&*s.path))
            .unwrap_or(m.initial)
    }
}

/// The mission outcome and message of a run stopped from outside.
fn stop_outcome(stop: Stop) -> (&'static str, &'static str) {
    match stop {
        Stop::Aborted => (ABORTED, "aborted by command"),
        Stop::Estopped => (ESTOPPED, "emergency stop"),
        Stop::Interrupted => (INTERRUPTED, "interrupted"),
    }
}

/// The skill of the leaf state at `path` under `m`.
fn skill_at<'m>(m: &'m Machine, path: &str) -> Option<&'m str> {
    fn find<'m>(states: &'m [State], path: &str) -> Option<&'m State> {
        states.iter().find_map(|st| {
            if &*st.path == path {
                return Some(st);
            }
            if !path.starts_with(&*st.path) {
                return None;
            }
            match &st.body {
                Body::Machine(m) => find(&m.states, path),
                Body::Concurrent(c) => find(&c.branches, path),
                Body::Tree(t) => find(&t.children, path),
                Body::Skill(_) | Body::Set(_) | Body::Choice => None,
            }
        })
    }
    match &find(&m.states, path)?.body {
        Body::Skill(c) => Some(c.skill.as_str()),
        _ => None,
    }
}

pub use crate::model::mission::path_key;

/// The seed a skill run gets: a mix of the run seed, the state path (its
/// [`path_key`]) and the attempt, independent of timing and of other states.
pub fn seed_for(seed: u64, key: u64, attempt: u32) -> u64 {
    splitmix(seed ^ splitmix(key ^ u64::from(attempt).wrapping_mul(0x9e37_79b9_7f4a_7c15)))
}

fn splitmix(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9e37_79b9_7f4a_7c15);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}
