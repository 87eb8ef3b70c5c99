//! Run events, the bus that numbers them, and the sinks that receive them:
//! the JSON Lines journal and the live terminal trace.

use std::io::Write;
use std::path::Path;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant, SystemTime};

use serde::{Deserialize, Serialize};
use serde_json::Value;
use serde_json::value::RawValue;

/// What happened.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// The run began (carries mission, file, seed, run id).
    MissionStarted,
    /// A run whose runtime died goes on in a new process (`mission
    /// resume`): run id, message, and `data` with the seq it resumes after
    /// and the states entered again.
    MissionResumed,
    /// A state was entered (skill, attempt).
    StateEntered,
    /// A state ended (outcome, next, message); `halted` when it was stopped.
    StateExited,
    /// A skill reported progress (data).
    SkillFeedback,
    /// A skill logged a line (level, message).
    SkillLog,
    /// A blackboard entry was written (key, value).
    BlackboardSet,
    /// The executor was paused.
    Paused,
    /// The executor was resumed.
    Resumed,
    /// A control command was received (message, from).
    Command,
    /// About a robot the run drives (message; `data`: `robot`, the zenoh
    /// ids answering on its name, `refused` when its commands stop because
    /// two robots answer).
    Robot,
    /// A fault the runtime met and what it does about it (message; a
    /// journal that cannot be written: the run halts or goes on without
    /// one).
    Fault,
    /// The run ended (outcome, success).
    MissionFinished,
}

/// A field that is present is `Some`, `null` included: serde's default
/// reads a present `null` as `None`, which would drop a blackboard write
/// of `null` on its way through a journal or a monitor.
fn present<'de, D: serde::Deserializer<'de>>(d: D) -> Result<Option<Value>, D::Error> {
    Value::deserialize(d).map(Some)
}

/// One journal line. Fields that do not apply are omitted.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Event {
    /// Gapless number, from 0.
    pub seq: u64,
    /// Wall-clock time, RFC 3339.
    #[serde(with = "rfc3339")]
    #[schemars(with = "String")]
    pub time: SystemTime,
    /// Seconds since the run began (wall time).
    pub elapsed: f64,
    /// Seconds on the mission's clock when that is a robot's (a lockstep
    /// robot's time, which `timeout:` and skills' waits follow); absent
    /// when the mission's clock is wall time (then `elapsed` is it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clock: Option<f64>,
    /// What happened.
    pub event: Kind,
    /// Full state path.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub state: Option<String>,
    /// Skill name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub skill: Option<String>,
    /// Outcome.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub outcome: Option<String>,
    /// Where the transition leads (state path or `outcome:NAME`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub next: Option<String>,
    /// Explanation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    /// Attempt number (0 first).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub attempt: Option<u32>,
    /// True when the state was halted rather than ending by itself.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub halted: Option<bool>,
    /// Blackboard key.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub key: Option<String>,
    /// Blackboard value, or other payload. A `null` written to the
    /// blackboard is `Some(Value::Null)`, read back as such (not as an
    /// absent value).
    #[serde(default, skip_serializing_if = "Option::is_none", deserialize_with = "present")]
    pub value: Option<Value>,
    /// Feedback data, or another payload (a mission's description).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    #[schemars(with = "Option<Value>")]
    pub data: Option<Data>,
    /// Log level.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub level: Option<String>,
    /// Run id.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub run: Option<String>,
    /// Mission name.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mission: Option<String>,
    /// Mission file.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub file: Option<String>,
    /// Run seed.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub seed: Option<u64>,
    /// Whether the final outcome is a success.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub success: Option<bool>,
    /// Who sent a command: over zenoh, the user the control key names
    /// (`missions/RUN/control/USER`; `anonymous` on the bare key), which a
    /// router's access control can bind to the authenticated user.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub from: Option<String>,
    /// Who the command's payload says sent it: a claim nobody checked.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub claimed: Option<String>,
}

/// An event's payload: a JSON value, or JSON text encoded once and shared
/// by every event that carries it (a mission's machine tree, which every
/// run's `mission_started` holds), or an object of such parts. It is
/// written as the JSON it stands for; read back, it is always a value.
#[derive(Debug, Clone)]
pub enum Data {
    /// A value.
    Value(Value),
    /// Encoded JSON, shared.
    Encoded(std::sync::Arc<RawValue>),
    /// An object of parts, in this order.
    Object(Vec<(&'static str, Data)>),
}

impl Data {
    /// The payload as a value (parsed when it is encoded).
    pub fn value(&self) -> std::borrow::Cow<'_, Value> {
        match self {
            Self::Value(v) => std::borrow::Cow::Borrowed(v),
            other => std::borrow::Cow::Owned(serde_json::to_value(other).unwrap_or(Value::Null)),
        }
    }
}

impl From<Value> for Data {
    fn from(v: Value) -> Self {
        Self::Value(v)
    }
}

impl PartialEq for Data {
    fn eq(&self, other: &Self) -> bool {
        self.value() == other.value()
    }
}

impl Serialize for Data {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        match self {
            Self::Value(v) => v.serialize(s),
            Self::Encoded(r) => r.serialize(s),
            Self::Object(parts) => {
                let mut m = s.serialize_map(Some(parts.len()))?;
                for (k, v) in parts {
                    m.serialize_entry(k, v)?;
                }
                m.end()
            }
        }
    }
}

impl<'de> Deserialize<'de> for Data {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        Value::deserialize(d).map(Self::Value)
    }
}

impl Event {
    /// An event of `kind` with no fields set; the bus fills seq and time.
    pub fn new(kind: Kind) -> Self {
        Self {
            seq: 0,
            time: SystemTime::UNIX_EPOCH,
            elapsed: 0.0,
            clock: None,
            event: kind,
            state: None,
            skill: None,
            outcome: None,
            next: None,
            message: None,
            attempt: None,
            halted: None,
            key: None,
            value: None,
            data: None,
            level: None,
            run: None,
            mission: None,
            file: None,
            seed: None,
            success: None,
            from: None,
            claimed: None,
        }
    }

    /// Sets the state path.
    #[must_use]
    pub fn state(mut self, s: &str) -> Self {
        self.state = Some(s.to_owned());
        self
    }
}

mod rfc3339 {
    use std::time::SystemTime;

    use serde::{Deserialize, Deserializer, Serializer};

    pub fn serialize<S: Serializer>(t: &SystemTime, s: S) -> Result<S::Ok, S::Error> {
        s.collect_str(&humantime::format_rfc3339_micros(*t))
    }

    pub fn deserialize<'de, D: Deserializer<'de>>(d: D) -> Result<SystemTime, D::Error> {
        let s = String::deserialize(d)?;
        humantime::parse_rfc3339(&s).map_err(serde::de::Error::custom)
    }
}

/// Receives every event, in seq order, while the bus is locked.
pub trait Sink: Send {
    /// Handles one event. Must not block for long.
    fn event(&mut self, e: &Event);
}

/// Numbers events and hands them to the sinks, one at a time.
///
/// With no sink nothing is built: [`Bus::emit_with`] only counts the
/// event (its seq is taken, so the numbering is the same with or without
/// listeners), and the executor's events cost an atomic increment.
pub struct Bus {
    inner: Mutex<Inner>,
    /// The next seq. Taken under `inner`'s lock when there are sinks (so
    /// they see events in seq order), by itself when there are none.
    seq: AtomicU64,
    /// Whether any sink is attached.
    listened: AtomicBool,
    start: Instant,
    wall: SystemTime,
    /// The mission's clock, when it is set ([`Bus::set_clock`]).
    clock: std::sync::OnceLock<crate::engine::clock::Clock>,
}

impl std::fmt::Debug for Bus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bus")
            .field("start", &self.start)
            .finish_non_exhaustive()
    }
}

struct Inner {
    sinks: Vec<Box<dyn Sink>>,
}

impl Bus {
    /// A bus with these sinks.
    pub fn new(sinks: Vec<Box<dyn Sink>>) -> Self {
        Self::continuing(sinks, 0, Duration::ZERO)
    }

    /// A bus whose first event gets `seq` and whose `elapsed` goes on from
    /// `elapsed` (a resumed run).
    pub fn continuing(sinks: Vec<Box<dyn Sink>>, seq: u64, elapsed: Duration) -> Self {
        let now = Instant::now();
        let start = now.checked_sub(elapsed).unwrap_or(now);
        Self {
            listened: AtomicBool::new(!sinks.is_empty()),
            inner: Mutex::new(Inner { sinks }),
            seq: AtomicU64::new(seq),
            start,
            wall: SystemTime::now() - now.duration_since(start),
            clock: std::sync::OnceLock::new(),
        }
    }

    /// Stamps every later event with the time on `clock` too (as `clock`,
    /// when it is a robot's); the first clock set stays.
    pub fn set_clock(&self, clock: crate::engine::clock::Clock) {
        let _ = self.clock.set(clock);
    }

    /// Adds a sink.
    pub fn add(&self, sink: Box<dyn Sink>) {
        let mut g = self.lock();
        g.sinks.push(sink);
        self.listened.store(true, Ordering::Release);
    }

    fn lock(&self) -> std::sync::MutexGuard<'_, Inner> {
        self.inner.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// True when a sink is attached (an event built now would be seen).
    pub fn listened(&self) -> bool {
        self.listened.load(Ordering::Acquire)
    }

    /// Numbers, stamps and delivers an event; returns its seq. When this
    /// returns, every sink has handled it (the journal has buffered it, and
    /// written it through if it is one the journal does not hold back).
    pub fn emit(&self, e: Event) -> u64 {
        self.emit_with(|| e)
    }

    /// As [`Bus::emit`], with the event built by `build` only when a sink
    /// will see it; without sinks the event is only numbered.
    pub fn emit_with(&self, build: impl FnOnce() -> Event) -> u64 {
        if !self.listened() {
            return self.seq.fetch_add(1, Ordering::AcqRel);
        }
        let mut e = build();
        let mut g = self.lock();
        let elapsed = self.start.elapsed();
        e.seq = self.seq.fetch_add(1, Ordering::AcqRel);
        e.time = self.wall + elapsed;
        e.elapsed = round6(elapsed);
        e.clock = self
            .clock
            .get()
            .filter(|c| c.is_robot())
            .map(|c| (c.now() * 1e6).round() / 1e6);
        for s in &mut g.sinks {
            s.event(&e);
        }
        e.seq
    }

    /// The seq the next event will get.
    pub fn next_seq(&self) -> u64 {
        self.seq.load(Ordering::Acquire)
    }
}

fn round6(d: Duration) -> f64 {
    (d.as_secs_f64() * 1e6).round() / 1e6
}

/// Collects events in memory (tests, benches, `mission replay`).
#[derive(Debug, Default, Clone)]
pub struct Memory(pub std::sync::Arc<Mutex<Vec<Event>>>);

impl Memory {
    /// A copy of the events so far.
    pub fn events(&self) -> Vec<Event> {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }
}

impl Sink for Memory {
    fn event(&mut self, e: &Event) {
        self.0.lock().unwrap_or_else(|e| e.into_inner()).push(e.clone());
    }
}

/// The live, human-readable trace.
#[derive(Debug)]
pub struct Trace<W: Write + Send> {
    out: W,
    /// Print every feedback sample as JSON, and log lines and blackboard
    /// writes; otherwise feedback is a formatted summary, at most one line
    /// per state every [`FEEDBACK_EVERY`], plus the last one when the state
    /// ends.
    pub verbose: bool,
    /// Per state: when its feedback was last printed, and the newest sample
    /// not printed since.
    feedback: std::collections::HashMap<String, (Instant, Option<Event>)>,
}

/// How often the default trace prints a state's feedback.
pub const FEEDBACK_EVERY: Duration = Duration::from_secs(1);

impl<W: Write + Send> Trace<W> {
    /// A trace to `out`.
    pub fn new(out: W, verbose: bool) -> Self {
        Self {
            out,
            verbose,
            feedback: std::collections::HashMap::new(),
        }
    }

    fn line(&mut self, line: &str) {
        let _ = writeln!(self.out, "{line}");
        let _ = self.out.flush();
    }
}

impl<W: Write + Send> Sink for Trace<W> {
    fn event(&mut self, e: &Event) {
        if !self.verbose {
            let state = e.state.clone().unwrap_or_default();
            match e.event {
                Kind::SkillFeedback => {
                    let now = Instant::now();
                    let due = self
                        .feedback
                        .get(&state)
                        .is_none_or(|(at, _)| now.duration_since(*at) >= FEEDBACK_EVERY);
                    if due {
                        self.feedback.insert(state, (now, None));
                        self.line(&summary_line(e));
                    } else if let Some(slot) = self.feedback.get_mut(&state) {
                        slot.1 = Some(e.clone());
                    }
                    return;
                }
                Kind::StateExited => {
                    if let Some((_, Some(last))) = self.feedback.remove(&state) {
                        self.line(&summary_line(&last));
                    }
                }
                _ => {}
            }
        }
        if let Some(line) = format_event(e, self.verbose) {
            self.line(&line);
        }
    }
}

/// A feedback event as one readable line: `[t]    state: x=1.2 y=-0.35`.
pub fn summary_line(e: &Event) -> String {
    let data = e.data.as_ref().map(|d| summarize(&d.value())).unwrap_or_default();
    format!("[{:>8.3}]    {}: {data}", e.elapsed, e.state.as_deref().unwrap_or(""))
}

/// A JSON value as `key=value` pairs (nested keys joined with `.`, numbers
/// to 3 decimals, long arrays counted).
pub fn summarize(v: &Value) -> String {
    fn num(x: f64) -> String {
        if x.fract() == 0.0 && x.abs() < 1e15 {
            format!("{x:.0}")
        } else {
            let s = format!("{x:.3}");
            s.trim_end_matches('0').trim_end_matches('.').to_owned()
        }
    }
    fn scalar(v: &Value) -> String {
        match v {
            Value::Number(n) => n.as_f64().map_or_else(|| n.to_string(), num),
            Value::String(s) => s.clone(),
            Value::Array(a) if a.len() <= 6 && a.iter().all(|x| !x.is_object() && !x.is_array()) => {
                format!("[{}]", a.iter().map(scalar).collect::<Vec<_>>().join(", "))
            }
            Value::Array(a) => format!("[{} values]", a.len()),
            Value::Object(_) => "{..}".to_owned(),
            other => other.to_string(),
        }
    }
    fn walk(prefix: &str, v: &Value, out: &mut Vec<String>) {
        match v {
            Value::Object(m) => {
                for (k, x) in m {
                    let key = if prefix.is_empty() {
                        k.clone()
                    } else {
                        format!("{prefix}.{k}")
                    };
                    walk(&key, x, out);
                }
            }
            _ if prefix.is_empty() => out.push(scalar(v)),
            _ => out.push(format!("{prefix}={}", scalar(v))),
        }
    }
    let mut out = Vec::new();
    walk("", v, &mut out);
    out.join(" ")
}

/// One trace line for an event (`None` for events the trace omits).
pub fn format_event(e: &Event, verbose: bool) -> Option<String> {
    let t = format!("[{:>8.3}]", e.elapsed);
    let state = e.state.as_deref().unwrap_or("");
    let msg = e.message.as_deref().map(|m| format!("  ({m})")).unwrap_or_default();
    Some(match e.event {
        Kind::MissionStarted => format!(
            "{t} mission {} started (run {}, seed {}, file {})",
            e.mission.as_deref().unwrap_or("?"),
            e.run.as_deref().unwrap_or("?"),
            e.seed.unwrap_or(0),
            e.file.as_deref().unwrap_or("?")
        ),
        Kind::MissionResumed => format!("{t} mission {} resumed{msg}", e.run.as_deref().unwrap_or("?")),
        Kind::StateEntered => {
            let skill = e.skill.as_deref().map(|s| format!("  [{s}]")).unwrap_or_default();
            let attempt = match e.attempt {
                Some(a) if a > 0 => format!("  (retry {a})"),
                _ => String::new(),
            };
            format!("{t} -> {state}{skill}{attempt}")
        }
        Kind::StateExited => {
            let outcome = e.outcome.as_deref().unwrap_or("?");
            if e.halted == Some(true) {
                format!("{t} <- {state}  halted{msg}")
            } else {
                let next = e.next.as_deref().map(|n| format!("  => {n}")).unwrap_or_default();
                format!("{t} <- {state}  {outcome}{next}{msg}")
            }
        }
        Kind::SkillFeedback => {
            format!(
                "{t}    {state}: {}",
                e.data.as_ref().map(|d| d.value().to_string()).unwrap_or_default()
            )
        }
        Kind::SkillLog => {
            if !verbose {
                return None;
            }
            format!(
                "{t}    {state} {}: {}",
                e.level.as_deref().unwrap_or("info"),
                e.message.as_deref().unwrap_or("")
            )
        }
        Kind::BlackboardSet => {
            if !verbose {
                return None;
            }
            format!(
                "{t}    blackboard {} = {}",
                e.key.as_deref().unwrap_or("?"),
                e.value.as_ref().map(Value::to_string).unwrap_or_default()
            )
        }
        Kind::Robot => format!(
            "{t} robot {}: {}",
            e.level.as_deref().unwrap_or("info"),
            e.message.as_deref().unwrap_or("")
        ),
        Kind::Fault => format!("{t} FAULT: {}", e.message.as_deref().unwrap_or("")),
        Kind::Paused => format!("{t} paused{msg}"),
        Kind::Resumed => format!("{t} resumed{msg}"),
        Kind::Command => format!(
            "{t} command {} from {}{}",
            e.message.as_deref().unwrap_or("?"),
            e.from.as_deref().unwrap_or("?"),
            e.claimed
                .as_deref()
                .map(|c| format!(" (claims: {c})"))
                .unwrap_or_default()
        ),
        Kind::MissionFinished => format!(
            "{t} mission finished: {} ({}){msg}",
            e.outcome.as_deref().unwrap_or("?"),
            if e.success == Some(true) { "success" } else { "failure" }
        ),
    })
}

/// Why a journal could not be read back.
#[derive(Debug, thiserror::Error)]
pub enum JournalError {
    /// The file could not be read.
    #[error("{}: cannot read journal: {source}", path.display())]
    Read {
        /// The journal.
        path: std::path::PathBuf,
        /// What the system said.
        source: std::io::Error,
    },
    /// A line is not an event.
    #[error("{}:{line}:{column}: error: not a journal event: {message}", path.display())]
    Line {
        /// The journal.
        path: std::path::PathBuf,
        /// The line (from 1).
        line: usize,
        /// The column (from 1).
        column: usize,
        /// What is wrong with it.
        message: String,
    },
}

/// Reads a journal back.
pub fn read_journal(path: &Path) -> Result<Vec<Event>, JournalError> {
    let text = std::fs::read_to_string(path).map_err(|source| JournalError::Read {
        path: path.to_owned(),
        source,
    })?;
    let mut out = Vec::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let e: Event = serde_json::from_str(line).map_err(|err| JournalError::Line {
            path: path.to_owned(),
            line: i + 1,
            column: err.column().max(1),
            message: err.to_string(),
        })?;
        out.push(e);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A blackboard write of `null` reads back as that write (a monitor's
    /// record of it equalled the journal's only without the value).
    #[test]
    fn a_null_value_survives_a_round_trip() {
        let mut e = Event::new(Kind::BlackboardSet);
        e.key = Some("action".into());
        e.value = Some(Value::Null);
        let line = serde_json::to_string(&e).unwrap();
        assert!(line.contains("\"value\":null"), "{line}");
        let back: Event = serde_json::from_str(&line).unwrap();
        assert_eq!(back.value, Some(Value::Null));
        e.value = None;
        let back: Event = serde_json::from_str(&serde_json::to_string(&e).unwrap()).unwrap();
        assert_eq!(back.value, None);
    }

    /// With no sink an event is numbered, not built; once a sink listens it
    /// is built and delivered with the next seq.
    #[test]
    fn events_are_built_only_when_a_sink_listens() {
        let bus = Bus::new(Vec::new());
        let built = std::cell::Cell::new(0);
        let make = || {
            built.set(built.get() + 1);
            Event::new(Kind::Paused)
        };
        assert_eq!((bus.emit_with(make), bus.emit_with(make)), (0, 1));
        assert_eq!(built.get(), 0);
        let mem = Memory::default();
        bus.add(Box::new(mem.clone()));
        assert_eq!(bus.emit_with(make), 2);
        assert_eq!(built.get(), 1);
        assert_eq!(mem.events().iter().map(|e| e.seq).collect::<Vec<_>>(), [2]);
        assert_eq!(bus.next_seq(), 3);
    }

    /// A shared, encoded payload is written as the JSON it stands for and
    /// reads back as that value.
    #[test]
    fn encoded_data_is_written_verbatim_and_read_back_as_a_value() {
        let tree = serde_json::value::to_raw_value(&serde_json::json!({"states": [1, 2]})).unwrap();
        let mut e = Event::new(Kind::MissionStarted);
        e.data = Some(Data::Object(vec![
            ("machine", Data::Encoded(tree.into())),
            ("feedback", Data::Value(serde_json::json!({}))),
        ]));
        let line = serde_json::to_string(&e).unwrap();
        assert!(
            line.contains(r#""data":{"machine":{"states":[1,2]},"feedback":{}}"#),
            "{line}"
        );
        let back: Event = serde_json::from_str(&line).unwrap();
        assert_eq!(back.data, e.data);
        assert_eq!(back.data.unwrap().value()["machine"]["states"][1], 2);
    }

    fn feedback(state: &str, x: f64) -> Event {
        let mut e = Event::new(Kind::SkillFeedback).state(state);
        e.data = Some(serde_json::json!({"x": x, "pose": {"heading": 0.123456}, "label": "go"}).into());
        e
    }

    /// The trace printed every feedback sample as raw JSON (30 lines a
    /// second while a robot drives): by default it is one formatted line
    /// per state per second, and the last value when the state ends.
    #[test]
    fn the_default_trace_throttles_and_formats_feedback() {
        let mut t = Trace::new(Vec::new(), false);
        for i in 0..30 {
            t.event(&feedback("m/drive", f64::from(i) * 0.1));
        }
        let mut exit = Event::new(Kind::StateExited).state("m/drive");
        exit.outcome = Some("done".into());
        t.event(&exit);
        let text = String::from_utf8(t.out.clone()).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines.len(), 3, "{text}");
        assert!(lines[0].ends_with("m/drive: label=go pose.heading=0.123 x=0"), "{text}");
        assert!(
            lines[1].ends_with("m/drive: label=go pose.heading=0.123 x=2.9"),
            "{text}"
        );
        assert!(lines[2].contains("<- m/drive  done"), "{text}");

        let mut v = Trace::new(Vec::new(), true);
        for i in 0..30 {
            v.event(&feedback("m/drive", f64::from(i)));
        }
        let text = String::from_utf8(v.out).unwrap();
        assert_eq!(text.lines().count(), 30, "-v prints every sample");
        assert!(
            text.contains(r#"{"label":"go","pose":{"heading":0.123456},"x":29.0}"#),
            "{text}"
        );
    }
}
