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

use crate::engine::events::{Bus, Data, Event, Kind};
use crate::model::mission::{Body, Concurrent, Machine, Mission, Mode, SkillCall, State, TIMEOUT_OUTCOME, Target};
use crate::plugins::plugin::{Call, Isolation, Registry};
use mission_bus::Bus as Net;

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

/// A cancellation token; cancelling one cancels its descendants.
#[derive(Debug)]
pub struct Token {
    parent: Option<Arc<Token>>,
    cancelled: AtomicBool,
    deadline: Option<Instant>,
}

impl Token {
    fn root() -> Arc<Self> {
        Arc::new(Self {
            parent: None,
            cancelled: AtomicBool::new(false),
            deadline: None,
        })
    }

    fn child(self: &Arc<Self>, deadline: Option<Instant>) -> Arc<Self> {
        Arc::new(Self {
            parent: Some(Arc::clone(self)),
            cancelled: AtomicBool::new(false),
            deadline,
        })
    }

    /// True when this token, an ancestor, or a deadline on the way has fired.
    pub fn is_cancelled(&self) -> bool {
        let mut t = Some(self);
        while let Some(x) = t {
            if x.cancelled.load(Ordering::Acquire) || x.deadline.is_some_and(|d| Instant::now() >= d) {
                return true;
            }
            t = x.parent.as_deref();
        }
        false
    }

    fn own_deadline_passed(&self) -> bool {
        self.deadline.is_some_and(|d| Instant::now() >= d)
    }

    fn nearest_deadline(&self) -> Option<Instant> {
        let mut best: Option<Instant> = None;
        let mut t = Some(self);
        while let Some(x) = t {
            if let Some(d) = x.deadline {
                best = Some(best.map_or(d, |b| b.min(d)));
            }
            t = x.parent.as_deref();
        }
        best
    }
}

/// State shared by the executor and its handles.
#[derive(Debug)]
struct Shared {
    bus: Bus,
    root: Arc<Token>,
    paused: AtomicBool,
    stop: AtomicU8,
    wake: (Mutex<()>, Condvar),
    active: Mutex<Vec<Active>>,
    blackboard: Mutex<BTreeMap<String, Value>>,
    net: Option<Net>,
    /// Keeps skills' commands to one robot per name.
    robots: Option<Arc<crate::engine::robots::RobotGuard>>,
    /// Called when the watchdog gives up on an inline skill.
    abandon: Mutex<HookSlot>,
    /// Set once the run has ended (normally or abandoned).
    finished: AtomicBool,
}

/// What to do once the watchdog has abandoned an inline skill that ignored
/// its halt: the executor thread is stuck in it, so the run cannot return.
/// The command line journals and exits; a library user decides.
pub type AbandonHook = Box<dyn FnOnce(RunSummary) + Send>;

/// A leaf state running now: what `active` reports and the halt watchdog
/// looks after.
#[derive(Debug)]
struct Active {
    path: Arc<str>,
    attempt: u32,
    token: Arc<Token>,
    /// When the watchdog first saw its token cancelled.
    halted_at: Option<Instant>,
}

/// Holds the [`AbandonHook`].
#[derive(Default)]
struct HookSlot(Option<AbandonHook>);

impl std::fmt::Debug for HookSlot {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(if self.0.is_some() {
            "HookSlot(set)"
        } else {
            "HookSlot(none)"
        })
    }
}

impl Shared {
    fn notify(&self) {
        let _g = self.wake.0.lock().unwrap_or_else(|e| e.into_inner());
        self.wake.1.notify_all();
    }

    fn cancel(&self, t: &Token) {
        t.cancelled.store(true, Ordering::Release);
        self.notify();
    }

    /// Blocks up to `d` or until `t` is cancelled; true when cancelled.
    fn wait(&self, t: &Token, d: Duration) -> bool {
        let end = Instant::now() + d.min(Duration::from_secs(86_400 * 365));
        let mut g = self.wake.0.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if t.is_cancelled() {
                return true;
            }
            let now = Instant::now();
            if now >= end {
                return false;
            }
            let until = t.nearest_deadline().map_or(end, |dl| dl.min(end));
            let step = until.saturating_duration_since(now).max(Duration::from_micros(100));
            g = self.wake.1.wait_timeout(g, step).unwrap_or_else(|e| e.into_inner()).0;
        }
    }

    /// Blocks while paused; false when cancelled meanwhile.
    fn wait_unpaused(&self, t: &Token) -> bool {
        if !self.paused.load(Ordering::Acquire) {
            return true;
        }
        let mut g = self.wake.0.lock().unwrap_or_else(|e| e.into_inner());
        while self.paused.load(Ordering::Acquire) {
            if t.is_cancelled() {
                return false;
            }
            g = self
                .wake
                .1
                .wait_timeout(g, Duration::from_millis(50))
                .unwrap_or_else(|e| e.into_inner())
                .0;
        }
        !t.is_cancelled()
    }

    fn stop_reason(&self) -> Option<Stop> {
        match self.stop.load(Ordering::Acquire) {
            1 => Some(Stop::Interrupted),
            2 => Some(Stop::Aborted),
            3 => Some(Stop::Estopped),
            _ => None,
        }
    }
}

/// Controls a running executor from another thread.
#[derive(Debug, Clone)]
pub struct ExecutorHandle(Arc<Shared>);

impl ExecutorHandle {
    fn command(&self, what: &str, from: &str, claimed: Option<&str>) -> Event {
        let mut e = Event::new(Kind::Command);
        e.message = Some(what.to_owned());
        e.from = Some(from.to_owned());
        e.claimed = claimed.map(str::to_owned);
        e
    }

    /// Holds the executor before it enters its next state; running skills
    /// see `paused` through their context. `from` names the sender.
    pub fn pause(&self, from: &str) {
        self.obey("pause", from, None);
    }

    /// Lets a paused executor go on.
    pub fn resume(&self, from: &str) {
        self.obey("resume", from, None);
    }

    /// Halts every running skill and ends the mission with `aborted`.
    pub fn abort(&self, from: &str) {
        self.obey("abort", from, None);
    }

    /// Emergency stop: commands every robot on the network to stop at once
    /// (`robots/{robot}/cmd/estop`), then halts every running skill and ends
    /// the mission with `estopped`. Returns the robots told to stop.
    pub fn estop(&self, from: &str) -> Vec<String> {
        self.obey("estop", from, None)
    }

    /// Carries out `command` (`pause`, `resume`, `abort` or `estop`; anything
    /// else is ignored) sent by `from`, journaling `claimed` beside it: who
    /// the request itself says sent it. Returns the robots an e-stop told to
    /// stop.
    pub fn obey(&self, command: &str, from: &str, claimed: Option<&str>) -> Vec<String> {
        let e = self.command(command, from, claimed);
        match command {
            "pause" => {
                self.0.bus.emit(e);
                if !self.0.paused.swap(true, Ordering::AcqRel) {
                    self.0.bus.emit(Event::new(Kind::Paused));
                }
            }
            "resume" => {
                self.0.bus.emit(e);
                if self.0.paused.swap(false, Ordering::AcqRel) {
                    self.0.bus.emit(Event::new(Kind::Resumed));
                }
                self.0.notify();
            }
            "abort" => {
                self.0.bus.emit(e);
                let _ = self.0.stop.compare_exchange(0, 2, Ordering::AcqRel, Ordering::Acquire);
                self.0.cancel(&self.0.root);
            }
            "estop" => return self.estop_robots(e, from),
            _ => {}
        }
        Vec::new()
    }

    fn estop_robots(&self, mut e: Event, from: &str) -> Vec<String> {
        let mut robots = Vec::new();
        if let Some(net) = &self.0.net {
            let stop = serde_json::json!({ "from": from }).to_string();
            // Robots in this process (the embedded simulator) answer at
            // once; remote ones within the timeout.
            let keys = net
                .alive("robots/*/alive", Duration::from_millis(200))
                .unwrap_or_default();
            for k in keys {
                let Some(name) = k.strip_prefix("robots/").and_then(|r| r.strip_suffix("/alive")) else {
                    continue;
                };
                if let Err(e) = net.put(&format!("robots/{name}/cmd/estop"), stop.clone()) {
                    tracing::error!("e-stop to robot {name} failed: {e}");
                }
                robots.push(name.to_string());
            }
        }
        e.data = Some(serde_json::json!({ "robots": robots }).into());
        self.0.bus.emit(e);
        let _ = self.0.stop.compare_exchange(0, 3, Ordering::AcqRel, Ordering::Acquire);
        self.0.cancel(&self.0.root);
        robots
    }

    /// Halts every running skill and ends the mission with `interrupted`
    /// (what Ctrl-C does).
    pub fn interrupt(&self) {
        self.0.bus.emit(self.command("interrupt", "signal", None));
        let _ = self.0.stop.compare_exchange(0, 1, Ordering::AcqRel, Ordering::Acquire);
        self.0.cancel(&self.0.root);
    }

    /// True while paused.
    pub fn is_paused(&self) -> bool {
        self.0.paused.load(Ordering::Acquire)
    }

    /// The states active now (innermost paths; several inside a concurrent
    /// state).
    pub fn active(&self) -> Vec<String> {
        self.0
            .active
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .iter()
            .map(|a| a.path.to_string())
            .collect()
    }

    /// A copy of the blackboard.
    pub fn blackboard(&self) -> BTreeMap<String, Value> {
        self.0.blackboard.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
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
}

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
}

impl Resume {
    /// Reads where a run stood from its journal's events. Errors when the
    /// run finished or the journal is not a run's.
    pub fn from_journal(events: &[Event]) -> Result<Self, String> {
        if !events.first().is_some_and(|e| e.event == Kind::MissionStarted) {
            return Err("it does not begin with mission_started".to_owned());
        }
        if events.iter().any(|e| e.event == Kind::MissionFinished) {
            return Err("the run already finished (mission_finished is in it)".to_owned());
        }
        let mut r = Resume::default();
        for (i, e) in events.iter().enumerate() {
            if e.seq != i as u64 {
                return Err(format!("it has a gap: event {i} has seq {}", e.seq));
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
}

impl<'a> Executor<'a> {
    /// Prepares a run; events go to `bus`.
    pub fn new(mission: &'a Mission, registry: &'a Registry, bus: Bus, options: RunOptions) -> Self {
        let shared = Arc::new(Shared {
            bus,
            root: Token::root(),
            paused: AtomicBool::new(false),
            stop: AtomicU8::new(0),
            wake: (Mutex::new(()), Condvar::new()),
            active: Mutex::new(Vec::new()),
            blackboard: Mutex::new(BTreeMap::new()),
            net: options.net.clone(),
            robots: options.robots.clone(),
            abandon: Mutex::new(HookSlot::default()),
            finished: AtomicBool::new(false),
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

    /// Watches the inline skill runs: one that is halted and has not
    /// returned within the grace period is abandoned and the run ended.
    fn watchdog(&self) {
        let grace = self.grace();
        while !self.shared.finished.load(Ordering::Acquire) {
            {
                // Woken at once when the run ends (and by every cancel).
                let g = self.shared.wake.0.lock().unwrap_or_else(|e| e.into_inner());
                if self.shared.finished.load(Ordering::Acquire) {
                    return;
                }
                let _ = self.shared.wake.1.wait_timeout(g, Duration::from_millis(20));
            }
            let mut late = None;
            {
                let mut w = self.shared.active.lock().unwrap_or_else(|e| e.into_inner());
                for x in w.iter_mut() {
                    if x.halted_at.is_none() && x.token.is_cancelled() {
                        x.halted_at = Some(Instant::now());
                    }
                    if x.halted_at.is_some_and(|t| t.elapsed() >= grace) {
                        // Hosted skills are killed by their own run loop.
                        let Some(skill) = skill_at(&self.mission.root, &x.path) else {
                            continue;
                        };
                        if !self
                            .registry
                            .skills
                            .get(skill)
                            .is_some_and(|e| self.registry.is_inline(e))
                        {
                            continue;
                        }
                        late = Some((
                            x.path.clone(),
                            skill.to_owned(),
                            x.attempt,
                            x.token.own_deadline_passed(),
                        ));
                        break;
                    }
                }
            }
            let Some((state, skill, attempt, timed_out)) = late else {
                continue;
            };
            if self.shared.finished.swap(true, Ordering::AcqRel) {
                return;
            }
            let why = format!(
                "abandoned: the inline skill `{skill}` did not return within {} s of its halt; its thread is left running",
                grace.as_secs_f64()
            );
            let mut e = Event::new(Kind::StateExited).state(&state);
            e.skill = Some(skill.clone());
            e.attempt = Some(attempt);
            if timed_out {
                e.outcome = Some(TIMEOUT_OUTCOME.to_owned());
            } else {
                e.halted = Some(true);
            }
            e.message = Some(why.clone());
            self.shared.bus.emit(e);
            let outcome = self.shared.stop_reason().map_or(ERROR_OUTCOME, |s| stop_outcome(s).0);
            let summary = self.finish(outcome.to_owned(), false, Some(why));
            let hook = self.shared.abandon.lock().unwrap_or_else(|e| e.into_inner()).0.take();
            if let Some(h) = hook {
                h(summary);
            }
            return;
        }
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
        let e = self.shared.bus.listened().then(|| {
            let mut e = Event::new(Kind::BlackboardSet).state(state);
            e.key = Some(key.to_owned());
            e.value = Some(value.clone());
            e
        });
        self.shared
            .blackboard
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(key.to_owned(), value);
        // (Built before the insert, which takes the value, when a sink
        // listens; a sink added in between sees the key only.)
        self.shared.bus.emit_with(|| {
            e.unwrap_or_else(|| {
                let mut e = Event::new(Kind::BlackboardSet).state(state);
                e.key = Some(key.to_owned());
                e
            })
        });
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

    fn run_machine(&self, m: &'a Machine, token: &Arc<Token>) -> Exit<'a> {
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

    fn run_state(&self, st: &'a State, parent: &Arc<Token>, next_of: &dyn Fn(&str) -> Option<String>) -> Exit<'a> {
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

    fn run_skill(&self, st: &'a State, c: &'a SkillCall, token: &Arc<Token>, attempt: u32) -> Exit<'a> {
        let Some(entry) = self.registry.skills.get(&c.skill) else {
            return Exit::Outcome(ERROR_OUTCOME.into(), Some(format!("skill `{}` is not loaded", c.skill)));
        };
        let resolved;
        let params: &[u8] = match &c.constant_json {
            Some(p) => p,
            None => {
                let bb = self.shared.blackboard.lock().unwrap_or_else(|e| e.into_inner());
                let v = c.params.resolve(&|k| bb.get(k).cloned());
                drop(bb);
                match v {
                    Ok(v) => {
                        resolved = serde_json::to_vec(&v).unwrap_or_default();
                        &resolved
                    }
                    Err(k) => {
                        return Exit::Outcome(
                            ERROR_OUTCOME.into(),
                            Some(format!("blackboard entry `{k}` has no value when {} starts", st.path)),
                        );
                    }
                }
            }
        };
        let host = SkillHost {
            shared: &self.shared,
            token,
            state: &st.path,
            decls: Mutex::new(BTreeMap::new()),
        };
        let api = HostApi {
            size: std::mem::size_of::<HostApi>(),
            ctx: &host as *const SkillHost<'_> as *mut c_void,
            cancelled: h_cancelled,
            wait: h_wait,
            time_left: h_time_left,
            paused: h_paused,
            feedback: h_feedback,
            log: h_log,
            call: h_call,
            bus_put: netcalls::put,
            bus_subscribe: netcalls::subscribe,
            bus_recv: netcalls::recv,
            bus_query: netcalls::query,
            bus_token: netcalls::token,
            bus_alive: netcalls::alive,
            bus_undeclare: netcalls::undeclare,
        };
        let call = Call {
            state: &st.path,
            params,
            seed: seed_for(self.options.seed, st.seed_key, attempt),
            attempt,
        };
        let returned = self.registry.run(entry, &call, &api, self.grace());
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

    fn run_concurrent(&self, c: &'a Concurrent, token: &Arc<Token>) -> Exit<'a> {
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
                    for (i, e) in rx {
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
                Body::Skill(_) => None,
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

/// What a running skill's host calls see.
struct SkillHost<'a> {
    shared: &'a Shared,
    token: &'a Arc<Token>,
    state: &'a str,
    /// Subscriptions and tokens the skill declared, by handle; all dropped
    /// (undeclared) when the run ends.
    decls: Mutex<BTreeMap<i64, Decl>>,
}

enum Decl {
    Sub(mission_bus::Subscription),
    Token(#[allow(dead_code)] mission_bus::Token),
}

/// The `bus_*` host calls: the skill's synchronous view of the session.
mod netcalls {
    use super::*;
    use mission_sdk::abi::{BUS_ERROR, BUS_HALTED, BUS_OK, BUS_TIMEOUT, BUS_UNAVAILABLE, wire};

    fn fail(out: *mut RBytes, message: impl std::fmt::Display) -> i32 {
        if !out.is_null() {
            // SAFETY: the plugin passes a valid, writable RBytes.
            unsafe { *out = RBytes::from_vec(message.to_string().into_bytes()) };
        }
        BUS_ERROR
    }

    fn give(out: *mut RBytes, bytes: Vec<u8>) {
        if !out.is_null() {
            // SAFETY: as in fail.
            unsafe { *out = RBytes::from_vec(bytes) };
        }
    }

    fn text(s: RStr) -> String {
        // SAFETY: the plugin keeps the string alive during the call.
        unsafe { s.to_string_lossy() }
    }

    fn timeout(seconds: f64) -> Duration {
        if seconds.is_finite() && seconds > 0.0 {
            Duration::from_secs_f64(seconds.min(3600.0))
        } else {
            Duration::ZERO
        }
    }

    fn next_handle(h: &SkillHost<'_>) -> i64 {
        h.decls
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .keys()
            .next_back()
            .map_or(1, |k| k + 1)
    }

    pub(super) unsafe extern "C" fn put(ctx: *mut c_void, key: RStr, payload: RStr, out: *mut RBytes) -> i32 {
        let h = host(ctx);
        let Some(net) = &h.shared.net else {
            return BUS_UNAVAILABLE;
        };
        let key = text(key);
        if let Some(g) = &h.shared.robots
            && let Err(m) = g.admit(&key)
        {
            return fail(out, m);
        }
        // SAFETY: the plugin keeps payload alive during the call.
        let bytes = unsafe { payload.as_bytes() }.to_vec();
        match net.put(&key, bytes) {
            Ok(()) => BUS_OK,
            Err(e) => fail(out, e),
        }
    }

    pub(super) unsafe extern "C" fn subscribe(
        ctx: *mut c_void,
        key: RStr,
        capacity: u32,
        liveliness: bool,
        out: *mut RBytes,
    ) -> i64 {
        let h = host(ctx);
        let Some(net) = &h.shared.net else {
            return i64::from(BUS_UNAVAILABLE);
        };
        let key = text(key);
        let cap = capacity.clamp(1, 65_536) as usize;
        let sub = if liveliness {
            net.watch_liveliness(&key, cap)
        } else {
            net.subscribe(&key, cap)
        };
        match sub {
            Ok(s) => {
                let id = next_handle(h);
                h.decls
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .insert(id, Decl::Sub(s));
                id
            }
            Err(e) => i64::from(fail(out, e)),
        }
    }

    pub(super) unsafe extern "C" fn recv(ctx: *mut c_void, handle: i64, seconds: f64, out: *mut RBytes) -> i32 {
        let h = host(ctx);
        let end = Instant::now() + timeout(seconds);
        loop {
            if h.token.is_cancelled() {
                return BUS_HALTED;
            }
            let left = end.saturating_duration_since(Instant::now());
            let got = {
                let decls = h.decls.lock().unwrap_or_else(|e| e.into_inner());
                let Some(Decl::Sub(sub)) = decls.get(&handle) else {
                    return fail(out, format!("no subscription with handle {handle}"));
                };
                // Wait in short slices so a halt is seen within 10 ms.
                sub.recv_timeout(left.min(Duration::from_millis(10)))
            };
            if let Some(s) = got {
                let mut b = Vec::with_capacity(s.key.len() + s.payload.len() + 9);
                wire::push(&mut b, s.put, &s.key, &s.payload);
                give(out, b);
                return BUS_OK;
            }
            if left.is_zero() {
                return BUS_TIMEOUT;
            }
        }
    }

    pub(super) unsafe extern "C" fn query(
        ctx: *mut c_void,
        key: RStr,
        payload: RStr,
        seconds: f64,
        out: *mut RBytes,
    ) -> i32 {
        let h = host(ctx);
        let Some(net) = &h.shared.net else {
            return BUS_UNAVAILABLE;
        };
        if h.token.is_cancelled() {
            return BUS_HALTED;
        }
        let key = text(key);
        let guard = h.shared.robots.as_deref();
        if let Some(g) = guard
            && let Err(m) = g.admit(&key)
        {
            return fail(out, m);
        }
        // SAFETY: the plugin keeps payload alive during the call.
        let p = unsafe { payload.as_bytes() };
        match net.query(&key, (!p.is_empty()).then_some(p), timeout(seconds)) {
            Ok(replies) => {
                if let Some(g) = guard
                    && let Err(m) = g.check_replies(&key, &replies)
                {
                    return fail(out, m);
                }
                let mut b = Vec::new();
                for r in replies {
                    wire::push(&mut b, r.ok, &r.key, &r.payload);
                }
                give(out, b);
                BUS_OK
            }
            Err(e) => fail(out, e),
        }
    }

    pub(super) unsafe extern "C" fn token(ctx: *mut c_void, key: RStr, out: *mut RBytes) -> i64 {
        let h = host(ctx);
        let Some(net) = &h.shared.net else {
            return i64::from(BUS_UNAVAILABLE);
        };
        match net.declare_token(&text(key)) {
            Ok(t) => {
                let id = next_handle(h);
                h.decls
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .insert(id, Decl::Token(t));
                id
            }
            Err(e) => i64::from(fail(out, e)),
        }
    }

    pub(super) unsafe extern "C" fn alive(ctx: *mut c_void, key: RStr, seconds: f64, out: *mut RBytes) -> i32 {
        let h = host(ctx);
        let Some(net) = &h.shared.net else {
            return BUS_UNAVAILABLE;
        };
        match net.alive(&text(key), timeout(seconds)) {
            Ok(keys) => {
                let mut b = Vec::new();
                for k in keys {
                    wire::push(&mut b, true, &k, &[]);
                }
                give(out, b);
                BUS_OK
            }
            Err(e) => fail(out, e),
        }
    }

    pub(super) unsafe extern "C" fn undeclare(ctx: *mut c_void, handle: i64) {
        host(ctx)
            .decls
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .remove(&handle);
    }
}

fn host<'a>(ctx: *mut c_void) -> &'a SkillHost<'a> {
    // SAFETY: ctx is the &SkillHost built in run_skill, alive for the call.
    unsafe { &*(ctx as *const SkillHost<'a>) }
}

unsafe extern "C" fn h_cancelled(ctx: *mut c_void) -> bool {
    host(ctx).token.is_cancelled()
}

unsafe extern "C" fn h_wait(ctx: *mut c_void, seconds: f64) -> bool {
    let h = host(ctx);
    let d = if seconds.is_finite() && seconds > 0.0 {
        Duration::from_secs_f64(seconds.min(1e9))
    } else {
        Duration::ZERO
    };
    h.shared.wait(h.token, d)
}

unsafe extern "C" fn h_time_left(ctx: *mut c_void) -> f64 {
    match host(ctx).token.nearest_deadline() {
        Some(d) => d.saturating_duration_since(Instant::now()).as_secs_f64(),
        None => f64::INFINITY,
    }
}

unsafe extern "C" fn h_paused(ctx: *mut c_void) -> bool {
    host(ctx).shared.paused.load(Ordering::Acquire)
}

unsafe extern "C" fn h_feedback(ctx: *mut c_void, json: RStr) {
    let h = host(ctx);
    // SAFETY: the plugin keeps json alive during the call.
    let bytes = unsafe { json.as_bytes() };
    h.shared.bus.emit_with(|| {
        let data = serde_json::from_slice(bytes)
            .unwrap_or_else(|_| Value::String(String::from_utf8_lossy(bytes).into_owned()));
        let mut e = Event::new(Kind::SkillFeedback).state(h.state);
        e.data = Some(data.into());
        e
    });
}

unsafe extern "C" fn h_log(ctx: *mut c_void, level: u32, message: RStr) {
    let h = host(ctx);
    // SAFETY: the plugin keeps message alive during the call.
    let m = unsafe { message.to_string_lossy() };
    let lv = match level {
        0 => "error",
        1 => "warn",
        2 => "info",
        3 => "debug",
        _ => "trace",
    };
    match level {
        0 => tracing::error!(state = h.state, "{m}"),
        1 => tracing::warn!(state = h.state, "{m}"),
        2 => tracing::info!(state = h.state, "{m}"),
        _ => tracing::debug!(state = h.state, "{m}"),
    }
    let mut e = Event::new(Kind::SkillLog).state(h.state);
    e.level = Some(lv.to_owned());
    e.message = Some(m);
    h.shared.bus.emit(e);
}

unsafe extern "C" fn h_call(ctx: *mut c_void, service: RStr, request: RStr) -> RBytes {
    let h = host(ctx);
    // SAFETY: the plugin keeps both alive during the call.
    let (service, request) = unsafe { (service.to_string_lossy(), request.as_bytes()) };
    let req: Value = serde_json::from_slice(request).unwrap_or(Value::Null);
    let reply = match service.as_str() {
        "blackboard.get" => {
            let key = req.get("key").and_then(Value::as_str).unwrap_or("");
            let bb = h.shared.blackboard.lock().unwrap_or_else(|e| e.into_inner());
            serde_json::json!({ "value": bb.get(key) })
        }
        other => serde_json::json!({ "error": format!("this host offers no service `{other}`") }),
    };
    RBytes::from_vec(serde_json::to_vec(&reply).unwrap_or_default())
}
