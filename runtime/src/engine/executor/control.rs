use super::*;
use crate::engine::clock::Clock;

/// A cancellation token; cancelling one cancels its descendants. Its
/// deadline is a time on the mission's [`Clock`].
#[derive(Debug)]
pub struct Token {
    pub(super) parent: Option<Arc<Token>>,
    pub(super) cancelled: AtomicBool,
    pub(super) deadline: Option<f64>,
    pub(super) clock: Clock,
}

impl Token {
    pub(super) fn root(clock: Clock) -> Arc<Self> {
        Arc::new(Self {
            parent: None,
            cancelled: AtomicBool::new(false),
            deadline: None,
            clock,
        })
    }

    pub(super) fn child(self: &Arc<Self>, deadline: Option<f64>) -> Arc<Self> {
        Arc::new(Self {
            parent: Some(Arc::clone(self)),
            cancelled: AtomicBool::new(false),
            deadline,
            clock: self.clock.clone(),
        })
    }

    /// True when this token, an ancestor, or a deadline on the way has fired.
    pub fn is_cancelled(&self) -> bool {
        let mut now = None;
        let mut t = Some(self);
        while let Some(x) = t {
            if x.cancelled.load(Ordering::Acquire)
                || x.deadline
                    .is_some_and(|d| *now.get_or_insert_with(|| self.clock.now()) >= d)
            {
                return true;
            }
            t = x.parent.as_deref();
        }
        false
    }

    pub(super) fn own_deadline_passed(&self) -> bool {
        self.deadline.is_some_and(|d| self.clock.now() >= d)
    }

    /// The nearest deadline on the way up, on the mission's clock.
    pub(super) fn nearest_deadline(&self) -> Option<f64> {
        let mut best: Option<f64> = None;
        let mut t = Some(self);
        while let Some(x) = t {
            if let Some(d) = x.deadline {
                best = Some(best.map_or(d, |b| b.min(d)));
            }
            t = x.parent.as_deref();
        }
        best
    }

    /// Seconds on the mission's clock to the nearest deadline.
    pub(super) fn time_left(&self) -> Option<f64> {
        self.nearest_deadline().map(|d| (d - self.clock.now()).max(0.0))
    }
}

/// State shared by the executor and its handles.
#[derive(Debug)]
pub(super) struct Shared {
    pub(super) bus: Bus,
    pub(super) root: Arc<Token>,
    pub(super) paused: AtomicBool,
    pub(super) stop: AtomicU8,
    pub(super) wake: (Mutex<()>, Condvar),
    pub(super) active: Mutex<Vec<Active>>,
    pub(super) blackboard: Mutex<BTreeMap<String, Value>>,
    pub(super) net: Option<Net>,
    /// Keeps skills' commands to one robot per name.
    pub(super) robots: Option<Arc<crate::engine::robots::RobotGuard>>,
    /// Called when the watchdog gives up on an inline skill.
    pub(super) abandon: Mutex<HookSlot>,
    /// Set once the run has ended (normally or abandoned).
    pub(super) finished: AtomicBool,
    /// The `while` guards of the states running now, re-checked when an
    /// entry they read is written.
    pub(super) guards: Mutex<Vec<Watch>>,
    /// How many there are (read without the lock on every write).
    pub(super) n_guards: std::sync::atomic::AtomicUsize,
    /// How long a robot's link may be down before its skill gives up.
    pub(super) link_grace: Duration,
}

/// A running state's `while` guard.
#[derive(Debug)]
pub(super) struct Watch {
    pub(super) expr: crate::model::expr::Expr,
    pub(super) token: Arc<Token>,
    /// Set (with why) when the guard stopped holding.
    pub(super) tripped: Arc<Mutex<Option<String>>>,
}

/// What to do once the watchdog has abandoned an inline skill that ignored
/// its halt: the executor thread is stuck in it, so the run cannot return.
/// The command line journals and exits; a library user decides.
pub type AbandonHook = Box<dyn FnOnce(RunSummary) + Send>;

/// A leaf state running now: what `active` reports and the halt watchdog
/// looks after.
#[derive(Debug)]
pub(super) struct Active {
    pub(super) path: Arc<str>,
    pub(super) attempt: u32,
    pub(super) token: Arc<Token>,
    /// When the watchdog first saw its token cancelled.
    pub(super) halted_at: Option<Instant>,
}

/// Holds the [`AbandonHook`].
#[derive(Default)]
pub(super) struct HookSlot(pub(super) Option<AbandonHook>);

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
    /// The mission clock's time (s).
    pub(super) fn now(&self) -> f64 {
        self.root.clock.now()
    }

    pub(super) fn notify(&self) {
        let _g = self.wake.0.lock().unwrap_or_else(|e| e.into_inner());
        self.wake.1.notify_all();
    }

    pub(super) fn cancel(&self, t: &Token) {
        t.cancelled.store(true, Ordering::Release);
        self.notify();
    }

    /// Blocks for `d` on the mission's clock (a lockstep robot is stepped
    /// meanwhile) or until `t` is cancelled; true when cancelled.
    pub(super) fn wait(&self, t: &Token, d: Duration) -> bool {
        let clock = &t.clock;
        let end = clock.now() + d.as_secs_f64().min(86_400.0 * 365.0);
        let mut g = self.wake.0.lock().unwrap_or_else(|e| e.into_inner());
        loop {
            if t.is_cancelled() {
                return true;
            }
            if clock.now() >= end {
                return false;
            }
            let until = t.nearest_deadline().map_or(end, |dl| dl.min(end));
            let hold = self.paused.load(Ordering::Acquire);
            let pass = if clock.is_robot() && !hold {
                // Stepping a robot is done without the lock (cancels go on
                // meanwhile); the loop looks at the token again at once.
                drop(g);
                let p = clock.pass(until, hold);
                g = self.wake.0.lock().unwrap_or_else(|e| e.into_inner());
                p
            } else {
                clock.pass(until, hold)
            };
            if let crate::engine::clock::Pass::Park(step) = pass
                && !step.is_zero()
            {
                g = self.wake.1.wait_timeout(g, step).unwrap_or_else(|e| e.into_inner()).0;
            }
        }
    }

    /// Blocks while paused; false when cancelled meanwhile.
    pub(super) fn wait_unpaused(&self, t: &Token) -> bool {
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

    pub(super) fn stop_reason(&self) -> Option<Stop> {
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
pub struct ExecutorHandle(pub(super) Arc<Shared>);

impl ExecutorHandle {
    pub(super) fn command(&self, what: &str, from: &str, claimed: Option<&str>) -> Event {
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

    pub(super) fn estop_robots(&self, mut e: Event, from: &str) -> Vec<String> {
        let mut robots = Vec::new();
        if let Some(net) = &self.0.net {
            let stop = serde_json::json!({ "from": from }).to_string();
            // Robots in this process (the embedded simulator) answer at
            // once; remote ones within the timeout.
            let keys = net
                .alive(
                    &robot_interface::key("*", robot_interface::ALIVE),
                    Duration::from_millis(200),
                )
                .unwrap_or_default();
            for k in keys {
                let Some((name, robot_interface::ALIVE)) = robot_interface::split_key(&k) else {
                    continue;
                };
                if let Err(e) = net.put(&robot_interface::key(name, robot_interface::CMD_ESTOP), stop.clone()) {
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

    /// Says a fault the runtime met (a [`Kind::Fault`] event to every sink
    /// that still works: the trace, monitors); with `halt`, then halts the
    /// run as an abort from `from` does (skills halted, robots stopped).
    pub fn fault(&self, message: &str, from: &str, halt: bool) {
        let mut e = Event::new(Kind::Fault);
        e.level = Some("error".to_owned());
        e.message = Some(message.to_owned());
        self.0.bus.emit(e);
        if halt {
            self.abort(from);
        }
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

impl<'a> Executor<'a> {
    /// Watches the inline skill runs: one that is halted and has not
    /// returned within the grace period is abandoned and the run ended.
    pub(super) fn watchdog(&self) {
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
}
