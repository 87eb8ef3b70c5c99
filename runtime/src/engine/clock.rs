//! The mission's clock: the time `timeout:`, skills' waits and their
//! deadlines are measured in.
//!
//! It is the robot's clock when the run drives a lockstep robot (the
//! embedded simulator, or a `sim serve --clock lockstep` world), and wall
//! time otherwise. A lockstep robot's time only moves when someone asks it
//! to step, so on that clock a wait *is* stepping: a skill that sleeps (or
//! the executor waiting for a state's deadline) advances the robot, period
//! by period, to the time it waits for. Its time is fed by what the robot
//! publishes (`robots/{robot}/clock`) and by every step reply a skill's
//! host call carries back, so a deadline fires at the first host call after
//! the robot's time has passed it, whatever the wall clock says.
//!
//! Network timeouts (a bus call's, a robot's 2 s lease) and the halt grace
//! stay wall time: they are about processes and links, not the mission.

use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use mission_bus::Bus as Net;
use serde_json::{Value, json};

/// How many periods one step request of a waiting clock asks for at most
/// (between two requests, cancellation is looked at).
const MAX_STEP_PERIODS: u32 = 20;

/// How long a lockstep robot may take to answer a step.
const STEP_TIMEOUT: Duration = Duration::from_secs(2);

/// The mission's clock; clones share it. Times are seconds on it: wall
/// seconds since the clock was made, or the robot's own time.
#[derive(Clone)]
pub struct Clock(Arc<Inner>);

struct Inner {
    /// When the clock was made (wall time's origin).
    start: Instant,
    robot: Option<Robot>,
}

/// A lockstep robot's time.
struct Robot {
    net: Net,
    name: String,
    step_key: String,
    period: f64,
    /// The newest robot time seen (f64 bits).
    t: AtomicU64,
    /// Set when the robot stopped answering steps: its last time and when
    /// that was; from then on the clock goes on in wall time.
    lost: Mutex<Option<(f64, Instant)>>,
    /// Whether `lost` is set (read without its lock on every `now`).
    gone: std::sync::atomic::AtomicBool,
    /// The times waiters wait for: a step goes no further than the nearest.
    targets: Mutex<Vec<f64>>,
    /// One step request at a time.
    stepping: Mutex<()>,
    _published: Option<mission_bus::CallbackSubscription>,
}

impl std::fmt::Debug for Clock {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.0.robot {
            Some(r) => write!(f, "Clock(robot {} at {} s)", r.name, r.time()),
            None => f.write_str("Clock(wall)"),
        }
    }
}

impl Default for Clock {
    fn default() -> Self {
        Self::wall()
    }
}

/// How a waiter passes time on the clock (see [`Clock::pass`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Pass {
    /// Block (on whatever wakes the waiter) for up to this long in wall
    /// time, then look again.
    Park(Duration),
    /// The clock moved (a lockstep robot stepped); look again at once.
    Moved,
}

impl Clock {
    /// Wall time, from now.
    pub fn wall() -> Self {
        Self(Arc::new(Inner {
            start: Instant::now(),
            robot: None,
        }))
    }

    /// The clock of lockstep robot `robot` on `net`: asks its `info` (which
    /// must say `"clock": "lockstep"`) and its `state` for the time now,
    /// and follows its published `clock` from then on.
    pub fn lockstep(net: &Net, robot: &str) -> Result<Self, String> {
        let ask = |what: &str| -> Result<Value, String> {
            let key = robot_interface::key(robot, what);
            let replies = net.query(&key, None, STEP_TIMEOUT).map_err(|e| e.to_string())?;
            let r = replies
                .into_iter()
                .find(|r| r.ok)
                .ok_or_else(|| format!("robot `{robot}` did not answer {key}"))?;
            serde_json::from_slice(&r.payload).map_err(|e| format!("{key}: {e}"))
        };
        let info = ask(robot_interface::INFO)?;
        if info.get("clock").and_then(Value::as_str) != Some("lockstep") {
            return Err(format!("robot `{robot}` does not run in lockstep"));
        }
        let period = info
            .get("period")
            .and_then(Value::as_f64)
            .filter(|p| p.is_finite() && *p > 0.0)
            .ok_or_else(|| format!("robot `{robot}`'s info has no period"))?;
        let t = ask(robot_interface::STATE)?
            .get("t")
            .and_then(Value::as_f64)
            .filter(|t| t.is_finite())
            .ok_or_else(|| format!("robot `{robot}`'s state has no time `t`"))?;
        let clock = Self(Arc::new_cyclic(|weak: &std::sync::Weak<Inner>| {
            let w = weak.clone();
            let published = net
                .subscribe_with(&robot_interface::key(robot, robot_interface::CLOCK), move |s| {
                    if let (Some(inner), Some(t)) = (w.upgrade(), time_of(&s.payload))
                        && let Some(r) = &inner.robot
                    {
                        r.observe(t);
                    }
                })
                .map_err(|e| tracing::debug!("the robot's clock is not followed: {e}"))
                .ok();
            Inner {
                start: Instant::now(),
                robot: Some(Robot {
                    net: net.clone(),
                    name: robot.to_owned(),
                    step_key: robot_interface::key(robot, robot_interface::STEP),
                    period,
                    t: AtomicU64::new(t.to_bits()),
                    lost: Mutex::new(None),
                    gone: std::sync::atomic::AtomicBool::new(false),
                    targets: Mutex::new(Vec::new()),
                    stepping: Mutex::new(()),
                    _published: published,
                }),
            }
        }));
        Ok(clock)
    }

    /// The time now, in seconds on this clock.
    pub fn now(&self) -> f64 {
        match &self.0.robot {
            Some(r) => r.time(),
            None => self.0.start.elapsed().as_secs_f64(),
        }
    }

    /// True when this is a robot's clock (not wall time).
    pub fn is_robot(&self) -> bool {
        self.0.robot.is_some()
    }

    /// What the journal says about the clock: `{"source": "wall"}`, or
    /// `{"source": "robot", "robot": NAME, "period": S}`.
    pub fn describe(&self) -> Value {
        match &self.0.robot {
            Some(r) => json!({"source": "robot", "robot": r.name, "period": r.period}),
            None => json!({"source": "wall"}),
        }
    }

    /// Notes a reply to a query on `key`: a lockstep robot's step reply
    /// (its state) carries its time.
    pub fn observe_reply(&self, key: &str, payload: &[u8]) {
        if let Some(r) = &self.0.robot
            && key == r.step_key
            && let Some(t) = time_of(payload)
        {
            r.observe(t);
        }
    }

    /// Lets time pass towards `until` (seconds on this clock), one slice:
    /// on wall time, says how long to park; on a lockstep robot, steps it
    /// (unless `hold`, while the mission is paused: then parks) no further
    /// than `until` or the nearest time another waiter waits for. Returns
    /// at once with `Park(ZERO)` when `until` has come.
    pub fn pass(&self, until: f64, hold: bool) -> Pass {
        let now = self.now();
        if now >= until {
            return Pass::Park(Duration::ZERO);
        }
        let Some(r) = &self.0.robot else {
            return Pass::Park(Duration::from_secs_f64((until - now).min(3600.0)).max(Duration::from_micros(100)));
        };
        if hold || r.gone.load(Ordering::Acquire) {
            let left = Duration::from_secs_f64((until - now).min(3600.0));
            return Pass::Park(left.clamp(Duration::from_micros(100), Duration::from_millis(20)));
        }
        r.targets.lock().unwrap_or_else(|e| e.into_inner()).push(until);
        let moved = r.step_towards(until);
        let mut targets = r.targets.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(i) = targets.iter().position(|t| *t == until) {
            targets.swap_remove(i);
        }
        if moved { Pass::Moved } else { Pass::Park(Duration::ZERO) }
    }
}

impl Robot {
    fn time(&self) -> f64 {
        if self.gone.load(Ordering::Acquire)
            && let Some((t, at)) = *self.lost.lock().unwrap_or_else(|e| e.into_inner())
        {
            return t + at.elapsed().as_secs_f64();
        }
        f64::from_bits(self.t.load(Ordering::Acquire))
    }

    /// Keeps the newest time seen (a late sample never moves it back).
    fn observe(&self, t: f64) {
        if t.is_finite() {
            self.t.fetch_max_f64(t);
        }
    }

    /// One step request towards `until`; false when the robot did not
    /// step (then the clock goes on in wall time from the robot's last).
    fn step_towards(&self, until: f64) -> bool {
        let _one = self.stepping.lock().unwrap_or_else(|e| e.into_inner());
        let now = self.time();
        let nearest = self
            .targets
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .iter()
            .copied()
            .fold(until, f64::min);
        if now >= nearest {
            return true;
        }
        let periods = periods_to(now, nearest, self.period);
        let req = json!({ "periods": periods }).to_string();
        let reply = self.net.query(&self.step_key, Some(req.as_bytes()), STEP_TIMEOUT);
        match reply.map(|rs| rs.into_iter().find(|r| r.ok)) {
            Ok(Some(r)) if time_of(&r.payload).is_some() => {
                self.observe(time_of(&r.payload).unwrap_or(now));
                true
            }
            other => {
                let why = match other {
                    Err(e) => e.to_string(),
                    _ => "no good reply".to_owned(),
                };
                tracing::warn!(
                    "robot `{}` did not step ({why}); the mission clock goes on in wall time",
                    self.name
                );
                *self.lost.lock().unwrap_or_else(|e| e.into_inner()) = Some((now, Instant::now()));
                self.gone.store(true, Ordering::Release);
                false
            }
        }
    }
}

/// The periods of `period` seconds from `now` that reach `until` (at
/// least 1, at most [`MAX_STEP_PERIODS`]).
fn periods_to(now: f64, until: f64, period: f64) -> u32 {
    let n = ((until - now) / period - 1e-9).ceil();
    if n.is_finite() {
        (n.max(1.0) as u64).min(u64::from(MAX_STEP_PERIODS)) as u32
    } else {
        1
    }
}

/// The robot time `t` of a state or clock message.
fn time_of(payload: &[u8]) -> Option<f64> {
    #[derive(serde::Deserialize)]
    struct T {
        t: f64,
    }
    serde_json::from_slice::<T>(payload)
        .ok()
        .map(|x| x.t)
        .filter(|t| t.is_finite())
}

/// `fetch_max` for an `f64` kept as bits (robot times are not negative,
/// but the comparison is on the values, not the bits).
trait FetchMaxF64 {
    fn fetch_max_f64(&self, v: f64);
}

impl FetchMaxF64 for AtomicU64 {
    fn fetch_max_f64(&self, v: f64) {
        let _ = self.fetch_update(Ordering::AcqRel, Ordering::Acquire, |bits| {
            (v > f64::from_bits(bits)).then_some(v.to_bits())
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_reach_the_time_waited_for_and_no_further_than_a_chunk() {
        assert_eq!(periods_to(0.0, 0.05, 0.05), 1);
        assert_eq!(periods_to(0.0, 0.051, 0.05), 2);
        assert_eq!(periods_to(0.0, 0.3, 0.05), 6);
        assert_eq!(periods_to(1.0, 1.0000001, 0.05), 1);
        assert_eq!(periods_to(0.0, 100.0, 0.05), MAX_STEP_PERIODS);
    }

    #[test]
    fn the_time_of_a_state_or_clock_message_is_its_t() {
        assert_eq!(time_of(br#"{"t": 1.5, "period": 0.05}"#), Some(1.5));
        assert_eq!(time_of(br#"{"seq": 3, "t": 0.15, "pose": {"x": 1}}"#), Some(0.15));
        assert_eq!(time_of(br#"{"seq": 3}"#), None);
        assert_eq!(time_of(b"garbage"), None);
    }

    #[test]
    fn a_wall_clock_parks_for_the_time_left_and_a_late_robot_time_never_moves_back() {
        let c = Clock::wall();
        assert!(!c.is_robot());
        assert_eq!(c.describe()["source"], "wall");
        match c.pass(c.now() + 0.5, false) {
            Pass::Park(d) => assert!(
                d > Duration::from_millis(400) && d <= Duration::from_millis(500),
                "{d:?}"
            ),
            Pass::Moved => panic!("wall time does not move by itself"),
        }
        assert_eq!(c.pass(c.now() - 1.0, false), Pass::Park(Duration::ZERO));
        let a = AtomicU64::new(2.0f64.to_bits());
        a.fetch_max_f64(1.0);
        assert_eq!(f64::from_bits(a.load(Ordering::Acquire)), 2.0);
        a.fetch_max_f64(3.0);
        assert_eq!(f64::from_bits(a.load(Ordering::Acquire)), 3.0);
    }
}
