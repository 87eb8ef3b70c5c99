//! A run seen from the network: telemetry publication, the control and
//! state queryables (server side, [`Telemetry`]), and the client side used
//! by `mission monitor`, `mission ls` and `mission control`.
//!
//! Keys (all JSON, see docs/monitoring.md):
//!
//! | key | kind | content |
//! |---|---|---|
//! | `missions/{run}/events` | put, Block | every journal event, with its `seq` |
//! | `missions/{run}/status` | put, 10 Hz | active paths, paused, latest feedback, last seq |
//! | `missions/{run}/state` | queryable | snapshot: machine tree, active, blackboard, last seq |
//! | `missions/{run}/history` | queryable | events `?from=A&to=B` (the last [`HISTORY`]) |
//! | `missions/{run}/control` | queryable | `pause` `resume` `abort` `estop` |
//! | `missions/{run}/alive` | liveliness | present while the run lives |

use std::collections::{BTreeMap, VecDeque};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use mission_bus::{Bus as Net, BusError, Queryable, Token};
use serde::{Deserialize, Serialize};
use serde_json::Value;

use crate::engine::events::{Event, Kind, Sink};
use crate::engine::executor::ExecutorHandle;
use crate::model::mission::Mission;

/// Events kept in memory for `missions/{run}/history`.
pub const HISTORY: usize = 200_000;
/// Rate of `missions/{run}/status`.
pub const STATUS_PERIOD: Duration = Duration::from_millis(100);

/// `missions/{run}/{suffix}`.
pub fn key(run: &str, suffix: &str) -> String {
    format!("missions/{run}/{suffix}")
}

pub use crate::model::tree::structure;

#[derive(Default)]
struct Live {
    history: VecDeque<(u64, Arc<str>)>,
    last_seq: Option<u64>,
    feedback: BTreeMap<String, Value>,
    finished: Option<Finished>,
}

/// The sink that feeds the network: never blocks the executor (events go
/// into an unbounded queue that a publisher thread drains).
struct RemoteSink {
    tx: Arc<Mutex<Option<flume::Sender<Arc<str>>>>>,
    live: Arc<Mutex<Live>>,
}

impl Sink for RemoteSink {
    fn event(&mut self, e: &Event) {
        let Ok(text) = serde_json::to_string(e) else { return };
        let text: Arc<str> = text.into();
        {
            let mut l = self.live.lock().unwrap_or_else(|p| p.into_inner());
            l.last_seq = Some(e.seq);
            match e.event {
                Kind::SkillFeedback => {
                    if let (Some(s), Some(d)) = (&e.state, &e.data) {
                        l.feedback.insert(s.clone(), d.value().into_owned());
                    }
                }
                Kind::StateExited => {
                    if let Some(s) = &e.state {
                        l.feedback.remove(s);
                    }
                }
                Kind::MissionFinished => {
                    l.finished = Some(Finished {
                        outcome: e.outcome.clone().unwrap_or_default(),
                        message: e.message.clone(),
                    });
                }
                _ => {}
            }
            if l.history.len() == HISTORY {
                l.history.pop_front();
            }
            l.history.push_back((e.seq, text.clone()));
        }
        if let Some(tx) = &*self.tx.lock().unwrap_or_else(|p| p.into_inner()) {
            let _ = tx.send(text);
        }
    }
}

/// `missions/{run}/status`, published every [`STATUS_PERIOD`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Status {
    /// The run id.
    pub run: String,
    /// Paths of the states active now.
    pub active: Vec<String>,
    /// The executor is paused.
    pub paused: bool,
    /// The latest feedback of each active state that reported one, by path.
    pub feedback: BTreeMap<String, Value>,
    /// The seq of the newest event (absent before the first).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub last_seq: Option<u64>,
    /// How the run ended (absent while it runs).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finished: Option<Finished>,
}

/// The end of a run, in [`Status`] and [`Snapshot`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct Finished {
    /// The mission's outcome.
    pub outcome: String,
    /// Why, when the run says.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
}

/// The reply of `missions/{run}/state`: the [`Status`] fields plus what a
/// late monitor needs to draw the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
pub struct Snapshot {
    /// The mission's name.
    pub mission: String,
    /// The machine tree ([`structure`]): `path`, `initial`, `outcomes` and
    /// `states`, each state with `name`, `path`, `transitions`, `outcomes`,
    /// and `skill`, `machine` or `concurrent` (+ `mode`), `timeout`, `retry`.
    pub machine: Value,
    /// The blackboard.
    pub blackboard: BTreeMap<String, Value>,
    /// The run as its status says it.
    #[serde(flatten)]
    pub status: Status,
}

/// The reply to an accepted control request.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ControlReply {
    /// Always true (a refusal is an error reply).
    pub ok: bool,
    /// The command accepted.
    pub command: String,
    /// The sender as journaled: the user the key names, or `anonymous`.
    pub from: String,
}

/// The messages of `missions/{run}/*` by the name docs/mission-interface.md's "Remote
/// monitoring" section gives them, with JSON Schemas generated from these
/// types. A history reply is a JSON array of [`Event`]s.
pub fn schemas() -> Vec<(&'static str, Value)> {
    macro_rules! list {
        ($($t:ty),* $(,)?) => {
            vec![$((stringify!($t), schemars::schema_for!($t).to_value())),*]
        };
    }
    list![Event, Status, Snapshot, ControlRequest, ControlReply]
}

/// A request to `missions/{run}/control`.
#[derive(Debug, Clone, Serialize, Deserialize, schemars::JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct ControlRequest {
    /// `pause`, `resume`, `abort` or `estop`.
    pub command: String,
    /// Who the sender says it is (journaled as `claimed`: nobody checks
    /// it; the key's user segment is what a router can vouch for).
    #[serde(default)]
    pub from: String,
}

/// The user a control request came from: the chunk after `control` in its
/// key (`missions/RUN/control/USER`), `anonymous` on the bare key.
pub fn control_user(run: &str, key_expr: &str) -> Result<String, String> {
    let base = key(run, "control");
    match key_expr.strip_prefix(&base) {
        Some("") => Ok(ANONYMOUS.to_string()),
        Some(rest) => match rest.strip_prefix('/') {
            Some(user) if valid_user(user) => Ok(user.to_string()),
            _ => Err(format!(
                "a control key is {base} or {base}/USER (one chunk naming the sender), not {key_expr}"
            )),
        },
        None => Err(format!("not a control key of run `{run}`: {key_expr}")),
    }
}

/// The sender journaled for a request on the bare control key.
pub const ANONYMOUS: &str = "anonymous";

/// A user name usable as one key chunk.
pub fn valid_user(user: &str) -> bool {
    !user.is_empty() && !user.contains(['/', '*', '$', '#', '?']) && user.len() <= 64
}

/// The commands `missions/{run}/control` accepts.
pub const COMMANDS: &[&str] = &["pause", "resume", "abort", "estop"];

/// Parses a control payload: JSON `{"command": ..., "from": ...}` or the
/// bare command word.
pub fn parse_control(payload: &[u8]) -> Result<ControlRequest, String> {
    let text = std::str::from_utf8(payload)
        .map_err(|_| "the request is not UTF-8".to_string())?
        .trim();
    let req = if text.starts_with('{') {
        serde_json::from_str::<ControlRequest>(text).map_err(|e| {
            format!("malformed control request ({e}); send {{\"command\": \"pause\", \"from\": \"me\"}}")
        })?
    } else {
        ControlRequest {
            command: text.to_string(),
            from: String::new(),
        }
    };
    if !COMMANDS.contains(&req.command.as_str()) {
        return Err(format!(
            "unknown command `{}`; expected one of: {}",
            req.command,
            COMMANDS.join(", ")
        ));
    }
    Ok(req)
}

/// A run published on the network. Dropping it (after [`Telemetry::finish`])
/// withdraws the run.
pub struct Telemetry {
    live: Arc<Mutex<Live>>,
    tx: Arc<Mutex<Option<flume::Sender<Arc<str>>>>>,
    publisher: Option<JoinHandle<()>>,
    status: Option<JoinHandle<()>>,
    control: Option<JoinHandle<()>>,
    stop: Arc<AtomicBool>,
    published: Arc<AtomicU64>,
    decls: Option<(Token, Vec<Queryable>)>,
}

impl std::fmt::Debug for Telemetry {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Telemetry").finish_non_exhaustive()
    }
}

fn lock(l: &Mutex<Live>) -> std::sync::MutexGuard<'_, Live> {
    l.lock().unwrap_or_else(|p| p.into_inner())
}

/// Run `run`'s status now.
fn status_now(run: &str, handle: &ExecutorHandle, live: &Mutex<Live>) -> Status {
    let l = lock(live);
    Status {
        run: run.to_string(),
        active: handle.active(),
        paused: handle.is_paused(),
        feedback: l.feedback.clone(),
        last_seq: l.last_seq,
        finished: l.finished.clone(),
    }
}

/// Most events in one reply of `missions/{run}/history`.
pub const PAGE_EVENTS: usize = 1000;
/// Most bytes in one reply of `missions/{run}/history` (an event larger
/// than this is sent alone).
pub const PAGE_BYTES: usize = 256 * 1024;

/// Events (JSON texts) as pages: JSON arrays of at most [`PAGE_EVENTS`]
/// events and [`PAGE_BYTES`] bytes; one empty array when there are none.
pub fn pages<'a>(events: impl Iterator<Item = &'a str>) -> Vec<Vec<u8>> {
    let mut out = Vec::new();
    let mut page = String::from("[");
    let mut n = 0;
    for t in events {
        if n > 0 && (n == PAGE_EVENTS || page.len() + t.len() + 2 > PAGE_BYTES) {
            page.push(']');
            out.push(std::mem::replace(&mut page, String::from("[")).into_bytes());
            n = 0;
        }
        if n > 0 {
            page.push(',');
        }
        page.push_str(t);
        n += 1;
    }
    if n > 0 || out.is_empty() {
        page.push(']');
        out.push(page.into_bytes());
    }
    out
}

fn history_range(params: &str) -> Result<(u64, u64), String> {
    let mut from = 0;
    let mut to = u64::MAX;
    for kv in params.split(['&', ';']).filter(|s| !s.is_empty()) {
        let (k, v) = kv.split_once('=').unwrap_or((kv, ""));
        let n = || v.parse::<u64>().map_err(|_| format!("`{kv}`: expected a number"));
        match k {
            "from" => from = n()?,
            "to" => to = n()?,
            _ => {}
        }
    }
    Ok((from, to))
}

/// The thread that publishes the run's events. The last event of a burst
/// leaves at once (express), flushing the batch before it; events with
/// more queued behind them share batches. A paced run then gets low
/// latency, a flat-out one the batched throughput.
fn spawn_publisher(
    net: &Net,
    run: &str,
    rx: flume::Receiver<Arc<str>>,
    published: Arc<AtomicU64>,
) -> Result<std::thread::JoinHandle<()>, BusError> {
    let batched = net.publisher(&key(run, "events"))?;
    let express = net.express_publisher(&key(run, "events"))?;
    std::thread::Builder::new()
        .name("telemetry".into())
        .spawn(move || {
            for text in rx.iter() {
                let p = if rx.is_empty() { &express } else { &batched };
                if let Err(e) = p.put(text.as_bytes().to_vec()) {
                    tracing::debug!("publishing an event: {e}");
                }
                published.fetch_add(1, Ordering::Relaxed);
            }
        })
        .map_err(|e| BusError::Zenoh(e.to_string()))
}

/// The thread that puts the run's status every [`STATUS_PERIOD`].
fn spawn_status(
    net: &Net,
    run: &str,
    handle: &ExecutorHandle,
    live: &Arc<Mutex<Live>>,
    stop: &Arc<AtomicBool>,
) -> Result<std::thread::JoinHandle<()>, BusError> {
    let (n2, l2, h2, st, r2) = (net.clone(), live.clone(), handle.clone(), stop.clone(), run.to_string());
    std::thread::Builder::new()
        .name("status".into())
        .spawn(move || {
            let k = key(&r2, "status");
            while !st.load(Ordering::Acquire) {
                let msg = status_now(&r2, &h2, &l2);
                let _ = n2.put(&k, serde_json::to_vec(&msg).unwrap_or_default());
                std::thread::sleep(STATUS_PERIOD);
            }
        })
        .map_err(|e| BusError::Zenoh(e.to_string()))
}

/// `state`: the run's snapshot (machine, blackboard, status).
fn state_queryable(
    net: &Net,
    run: &str,
    mission: &Mission,
    handle: &ExecutorHandle,
    live: &Arc<Mutex<Live>>,
) -> Result<mission_bus::Queryable, BusError> {
    let tree = crate::model::tree::of(mission).clone();
    let (l3, h3, r3, name) = (live.clone(), handle.clone(), run.to_string(), mission.name.clone());
    net.queryable(&key(run, "state"), move |_| {
        let snap = Snapshot {
            mission: name.clone(),
            machine: tree.clone(),
            blackboard: h3.blackboard(),
            status: status_now(&r3, &h3, &l3),
        };
        serde_json::to_vec(&snap).map_err(|e| e.to_string())
    })
}

/// `history?from=A&to=B`: the events kept, in pages.
fn history_queryable(net: &Net, run: &str, live: &Arc<Mutex<Live>>) -> Result<mission_bus::Queryable, BusError> {
    let l4 = live.clone();
    net.queryable_pages(&key(run, "history"), move |req| {
        let (from, to) = history_range(&req.parameters)?;
        let l = lock(&l4);
        let first = l.history.front().map_or(0, |h| h.0);
        if from < first {
            return Err(format!(
                "events before seq {first} are no longer kept; read the journal"
            ));
        }
        let start = l.history.partition_point(|(s, _)| *s < from);
        Ok(pages(
            l.history
                .range(start..)
                .take_while(|(s, _)| *s <= to)
                .map(|(_, t)| &**t),
        ))
    })
}

/// `control/USER`: commands, handed to the control thread with who sent
/// them. (`control/**` also matches the bare `control`.)
fn control_queryable(
    net: &Net,
    run: &str,
    ctx: flume::Sender<(String, ControlRequest)>,
) -> Result<mission_bus::Queryable, BusError> {
    let run_id = run.to_string();
    net.queryable(&key(run, "control/**"), move |req| {
        let user = control_user(&run_id, &req.key)?;
        let c = parse_control(&req.payload)?;
        let reply = ControlReply {
            ok: true,
            command: c.command.clone(),
            from: user.clone(),
        };
        ctx.send((user, c)).map_err(|_| "the run has ended".to_string())?;
        serde_json::to_vec(&reply).map_err(|e| e.to_string())
    })
}

impl Telemetry {
    /// Publishes run `run` of `mission` on `net` and obeys its control
    /// queryable through `handle`. Returns the telemetry and the sink to add
    /// to the executor's event bus.
    pub fn start(
        net: &Net,
        run: &str,
        mission: &Mission,
        handle: ExecutorHandle,
    ) -> Result<(Self, Box<dyn Sink>), BusError> {
        let live = Arc::new(Mutex::new(Live::default()));
        let (tx, rx) = flume::unbounded::<Arc<str>>();
        let published = Arc::new(AtomicU64::new(0));
        let publisher = spawn_publisher(net, run, rx, published.clone())?;
        let stop = Arc::new(AtomicBool::new(false));
        let status = spawn_status(net, run, &handle, &live, &stop)?;
        let (ctx, crx) = flume::unbounded::<(String, ControlRequest)>();
        let queryables = vec![
            state_queryable(net, run, mission, &handle, &live)?,
            history_queryable(net, run, &live)?,
            control_queryable(net, run, ctx)?,
        ];
        // Commands run on their own thread: an e-stop talks to the network,
        // which must not happen inside zenoh's callback.
        let st2 = stop.clone();
        let control = std::thread::Builder::new()
            .name("control".into())
            .spawn(move || {
                while !st2.load(Ordering::Acquire) {
                    let Ok((user, c)) = crx.recv_timeout(Duration::from_millis(50)) else {
                        continue;
                    };
                    let claimed = Some(c.from.as_str()).filter(|f| !f.is_empty());
                    handle.obey(&c.command, &user, claimed);
                }
            })
            .map_err(|e| BusError::Zenoh(e.to_string()))?;
        let token = net.declare_token(&key(run, "alive"))?;
        let tx = Arc::new(Mutex::new(Some(tx)));
        let t = Self {
            live: live.clone(),
            tx: tx.clone(),
            publisher: Some(publisher),
            status: Some(status),
            control: Some(control),
            stop,
            published,
            decls: Some((token, queryables)),
        };
        Ok((t, Box::new(RemoteSink { tx, live })))
    }

    /// Serves `events` (a resumed run's journal so far) from the history
    /// queryable, as if they had been published by this process.
    pub fn preload(&self, events: &[Event]) {
        let mut l = lock(&self.live);
        for e in events.iter().rev().take(HISTORY).rev() {
            if let Ok(text) = serde_json::to_string(e) {
                l.history.push_back((e.seq, text.into()));
                l.last_seq = Some(e.seq);
            }
        }
    }

    /// Once the executor has finished: waits until every event is handed to
    /// zenoh, keeps the run queryable for `linger` so monitors can fetch the
    /// last events, then withdraws it. Returns the events published.
    pub fn finish(mut self, linger: Duration) -> u64 {
        self.tx.lock().unwrap_or_else(|p| p.into_inner()).take();
        if let Some(p) = self.publisher.take() {
            let _ = p.join();
        }
        let end = Instant::now() + linger;
        while Instant::now() < end {
            std::thread::sleep(Duration::from_millis(20));
        }
        self.stop.store(true, Ordering::Release);
        if let Some(s) = self.status.take() {
            let _ = s.join();
        }
        self.decls = None;
        if let Some(c) = self.control.take() {
            let _ = c.join();
        }
        let _ = &self.live;
        self.published.load(Ordering::Relaxed)
    }
}

// ---------------------------------------------------------------- clients

/// The runs visible on the network (their liveliness tokens).
pub fn list_runs(net: &Net, timeout: Duration) -> Result<Vec<String>, BusError> {
    Ok(net
        .alive("missions/*/alive", timeout)?
        .into_iter()
        .filter_map(|k| k.strip_prefix("missions/")?.strip_suffix("/alive").map(str::to_string))
        .collect())
}

/// Why a request to a run got no usable answer.
#[derive(Debug, thiserror::Error)]
pub enum RemoteError {
    /// The session could not ask.
    #[error(transparent)]
    Bus(#[from] BusError),
    /// No reply came.
    #[error("run `{run}` did not answer{what}")]
    NoAnswer {
        /// The run.
        run: String,
        /// What was asked ("" for its snapshot).
        what: &'static str,
    },
    /// The run answered with an error.
    #[error("{0}")]
    Refused(String),
    /// The reply is not what the protocol says.
    #[error("the {what} of `{run}` does not parse: {message}")]
    Parse {
        /// The run.
        run: String,
        /// What was asked.
        what: &'static str,
        /// What is wrong with it.
        message: String,
    },
    /// No run answered a command: where it was sent and which runs are visible.
    #[error(
        "no run `{run}` answered on {key} via {endpoints}; runs visible: {visible} (behind a router, its access control may deny this user that key)"
    )]
    NoRun {
        /// The run.
        run: String,
        /// The key the command went to.
        key: String,
        /// Where the session is connected.
        endpoints: String,
        /// The runs it can see (`none`).
        visible: String,
    },
    /// A user name that cannot be a key chunk.
    #[error("`{0}` cannot name a sender: a user is one key chunk, no / * $ # ?")]
    BadUser(String),
}

/// Fetches the snapshot of `run`.
pub fn snapshot(net: &Net, run: &str, timeout: Duration) -> Result<Value, RemoteError> {
    let replies = net.query(&key(run, "state"), None, timeout)?;
    let r = replies.into_iter().next().ok_or_else(|| RemoteError::NoAnswer {
        run: run.to_owned(),
        what: "",
    })?;
    if !r.ok {
        return Err(RemoteError::Refused(String::from_utf8_lossy(&r.payload).into_owned()));
    }
    serde_json::from_slice(&r.payload).map_err(|e| RemoteError::Parse {
        run: run.to_owned(),
        what: "snapshot",
        message: e.to_string(),
    })
}

/// Fetches events `from..=to` of `run`.
pub fn history(net: &Net, run: &str, from: u64, to: Option<u64>, timeout: Duration) -> Result<Vec<Event>, RemoteError> {
    let sel = match to {
        Some(t) => format!("{}?from={from};to={t}", key(run, "history")),
        None => format!("{}?from={from}", key(run, "history")),
    };
    let replies = net.query(&sel, None, timeout)?;
    if replies.is_empty() {
        return Err(RemoteError::NoAnswer {
            run: run.to_owned(),
            what: " its history",
        });
    }
    // The answer comes in pages; put them in seq order whatever order
    // they arrived in.
    let mut events: Vec<Event> = Vec::new();
    for r in replies {
        if !r.ok {
            return Err(RemoteError::Refused(String::from_utf8_lossy(&r.payload).into_owned()));
        }
        let page: Vec<Event> = serde_json::from_slice(&r.payload).map_err(|e| RemoteError::Parse {
            run: run.to_owned(),
            what: "history",
            message: e.to_string(),
        })?;
        events.extend(page);
    }
    events.sort_by_key(|e| e.seq);
    events.dedup_by_key(|e| e.seq);
    Ok(events)
}

/// Sends `command` to `run` as `user`, else as the session's user (its
/// zenoh configuration's user/password user), else anonymously, claiming
/// the session's zenoh id. A run that does not answer, or answers with an
/// error, is an `Err` naming what to do.
pub fn control(
    net: &Net,
    run: &str,
    command: &str,
    user: Option<&str>,
    timeout: Duration,
) -> Result<Value, RemoteError> {
    let user = user.map(str::to_owned).or_else(|| net.user());
    control_as(net, run, command, user.as_deref(), &net.zid(), timeout)
}

/// [`control`] on the key of `user` (`missions/RUN/control/USER`, the bare
/// key when `None`), claiming to be `claimed` (journaled beside it).
pub fn control_as(
    net: &Net,
    run: &str,
    command: &str,
    user: Option<&str>,
    claimed: &str,
    timeout: Duration,
) -> Result<Value, RemoteError> {
    let req = ControlRequest {
        command: command.to_string(),
        from: claimed.to_string(),
    };
    let k = match user {
        Some(u) if valid_user(u) => format!("{}/{u}", key(run, "control")),
        Some(u) => return Err(RemoteError::BadUser(u.to_owned())),
        None => key(run, "control"),
    };
    let body = serde_json::to_vec(&req).unwrap_or_default();
    let replies = net.query(&k, Some(&body), timeout)?;
    let Some(r) = replies.into_iter().next() else {
        let runs = list_runs(net, Duration::from_millis(500)).unwrap_or_default();
        return Err(RemoteError::NoRun {
            run: run.to_owned(),
            key: k,
            endpoints: net.endpoints().to_string(),
            visible: if runs.is_empty() {
                "none".to_string()
            } else {
                runs.join(", ")
            },
        });
    };
    if !r.ok {
        return Err(RemoteError::Refused(format!(
            "run `{run}` refused: {}",
            String::from_utf8_lossy(&r.payload)
        )));
    }
    serde_json::from_slice(&r.payload).map_err(|e| RemoteError::Parse {
        run: run.to_owned(),
        what: "reply to a command",
        message: e.to_string(),
    })
}
