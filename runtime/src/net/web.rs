//! `mission web`: the browser monitor.
//!
//! An HTTP server inside the monitor process. It follows every run visible
//! on zenoh exactly as `mission monitor` does (late join from the run's
//! history, gaps refilled from it, liveliness), or plays journal files, and
//! pushes each run's events to browsers as server-sent events. The page
//! (`runtime/web/`, embedded in the binary) draws the machine, a timeline,
//! feedback plots, the robot's path, the blackboard and the event log from
//! those events alone, so a live run and its journal look the same.
//!
//! Routes (all `GET` unless said):
//!
//! | route | answer |
//! |---|---|
//! | `/` `/app.js` `/style.css` | the page |
//! | `/api/info` | `{control, live, version}` |
//! | `/api/runs` | the runs known: id, mission, source, alive, events, outcome |
//! | `/api/runs/{run}/meta` | machine tree, feedback plots per skill, map |
//! | `/api/runs/{run}/events?from=N` | `text/event-stream` of the run's events from seq N (then `synced`, then live) |
//! | `POST /api/runs/{run}/control` | `{"command": "pause"}`: only with `--control` (404 without) |
//!
//! Security: the server binds 127.0.0.1 by default and then only answers
//! requests whose `Host` names a loopback address (a web page elsewhere
//! cannot reach it through DNS rebinding). Any other address needs
//! `--allow-remote` and an access token; every request must then carry it
//! (`?token=` or `Authorization: Bearer`). Control requests must be JSON
//! (`Content-Type: application/json`), which a cross-site form cannot send.

use std::collections::BTreeMap;
use std::io::{Read as _, Write};
use std::net::SocketAddr;
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use mission_bus::Bus as Net;
use serde_json::{Value, json};

use crate::engine::events::{Event, Kind};
use crate::net::remote;

const INDEX: &str = include_str!("../../web/index.html");
const APP: &str = include_str!("../../web/app.js");
const STYLE: &str = include_str!("../../web/style.css");

/// Browsers streaming at once (each holds a thread).
pub const MAX_STREAMS: usize = 64;
/// Finished runs kept in memory (the oldest are forgotten first).
pub const KEEP_FINISHED: usize = 32;

/// How to serve.
#[derive(Debug, Clone)]
pub struct WebOptions {
    /// Address to listen on.
    pub bind: SocketAddr,
    /// Allow an address other than 127.0.0.1 / ::1 (needs a token).
    pub allow_remote: bool,
    /// The access token (required off loopback; optional on it).
    pub token: Option<String>,
    /// Serve the control endpoint and show the buttons.
    pub control: bool,
    /// Journal files to replay.
    pub journals: Vec<PathBuf>,
    /// The session to follow live runs on (none: journals only).
    pub net: Option<Net>,
}

/// Whether `addr` is one of the two default (loopback) addresses.
pub fn is_default_bind(addr: &SocketAddr) -> bool {
    match addr.ip() {
        std::net::IpAddr::V4(ip) => ip == std::net::Ipv4Addr::LOCALHOST,
        std::net::IpAddr::V6(ip) => ip == std::net::Ipv6Addr::LOCALHOST,
    }
}

#[derive(Debug, Default)]
struct RunData {
    mission: String,
    source: &'static str,
    file: Option<String>,
    events: Vec<Arc<str>>,
    /// seq of `events[0]`.
    first_seq: u64,
    alive: bool,
    outcome: Option<String>,
    success: Option<bool>,
    described: Value,
    /// The answer of `/meta`, once the run has described itself (built
    /// once, not per request).
    meta: Option<Arc<str>>,
    started: Option<String>,
    elapsed: f64,
    finished_at: Option<Instant>,
}

impl RunData {
    fn next_seq(&self) -> u64 {
        self.first_seq + self.events.len() as u64
    }

    fn push(&mut self, e: &Event, text: Arc<str>) {
        if self.events.is_empty() {
            self.first_seq = e.seq;
        }
        self.elapsed = e.elapsed;
        match e.event {
            Kind::MissionStarted => {
                self.mission = e.mission.clone().unwrap_or_default();
                self.described = e.data.as_ref().map_or(Value::Null, |d| d.value().into_owned());
                self.started = serde_json::to_value(e)
                    .ok()
                    .and_then(|v| v["time"].as_str().map(str::to_owned));
            }
            Kind::MissionFinished => {
                self.outcome = e.outcome.clone();
                self.success = e.success;
                self.finished_at = Some(Instant::now());
            }
            _ => {}
        }
        self.events.push(text);
    }
}

#[derive(Default)]
struct Shared {
    runs: Mutex<BTreeMap<String, RunData>>,
    changed: Condvar,
    streams: AtomicUsize,
    stop: AtomicBool,
}

impl Shared {
    fn runs(&self) -> MutexGuard<'_, BTreeMap<String, RunData>> {
        self.runs.lock().unwrap_or_else(|p| p.into_inner())
    }
}

/// A running web monitor. Dropping it stops the server.
pub struct WebServer {
    server: Arc<tiny_http::Server>,
    shared: Arc<Shared>,
    addr: SocketAddr,
    token: Option<String>,
    threads: Vec<std::thread::JoinHandle<()>>,
}

impl std::fmt::Debug for WebServer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("WebServer")
            .field("addr", &self.addr)
            .finish_non_exhaustive()
    }
}

/// Why the web monitor did not start.
#[derive(Debug, thiserror::Error)]
pub enum WebError {
    /// The options ask for something unsafe or incomplete.
    #[error("{0}")]
    Options(String),
    /// A journal to replay could not be read.
    #[error(transparent)]
    Journal(#[from] crate::engine::events::JournalError),
    /// A thread of the server could not start, or it has no address.
    #[error("{0}")]
    Start(String),
    /// The address could not be bound (taken, or not this machine's).
    #[error("cannot listen on http://{bind}: {message}")]
    Listen {
        /// The address.
        bind: std::net::SocketAddr,
        /// What the system said.
        message: String,
    },
}

impl From<String> for WebError {
    fn from(s: String) -> Self {
        Self::Start(s)
    }
}

impl WebServer {
    /// Checks the options, loads the journals, binds and starts serving.
    pub fn start(opts: WebOptions) -> Result<Self, WebError> {
        if !is_default_bind(&opts.bind) {
            if !opts.allow_remote {
                return Err(WebError::Options(format!(
                    "{} is not 127.0.0.1: listening there would show the runs (and, with --control, their controls) to other machines; pass --allow-remote (an access token is then required) or leave --http at 127.0.0.1:PORT",
                    opts.bind
                )));
            }
            if opts.token.as_deref().is_none_or(str::is_empty) {
                return Err(WebError::Options(format!(
                    "listening on {} needs an access token: pass --token TOKEN or set MISSION_WEB_TOKEN",
                    opts.bind
                )));
            }
        }
        let shared = Arc::new(Shared::default());
        for path in &opts.journals {
            let events = crate::engine::events::read_journal(path)?;
            let mut run = RunData {
                source: "journal",
                file: Some(path.display().to_string()),
                ..RunData::default()
            };
            let mut id = None;
            for e in &events {
                if id.is_none() {
                    id = e.run.clone();
                }
                let text: Arc<str> = serde_json::to_string(e)
                    .map_err(|e| WebError::Options(format!("a journal event does not encode: {e}")))?
                    .into();
                run.push(e, text);
            }
            let stem = path.file_stem().map(|s| s.to_string_lossy().into_owned());
            let id = id.or(stem).unwrap_or_else(|| "journal".to_owned());
            shared.runs().insert(id, run);
        }
        let listen_error = |e: &dyn std::fmt::Display| WebError::Listen {
            bind: opts.bind,
            message: e.to_string(),
        };
        let listener = std::net::TcpListener::bind(opts.bind).map_err(|e| listen_error(&e))?;
        no_delay(&listener);
        let server = tiny_http::Server::from_listener(listener, None).map_err(|e| listen_error(&e))?;
        let addr = server
            .server_addr()
            .to_ip()
            .ok_or_else(|| "the server has no IP address".to_owned())?;
        let server = Arc::new(server);
        let mut threads = Vec::new();
        if let Some(net) = &opts.net {
            threads.push(follow(net.clone(), shared.clone())?);
        }
        let ctx = Arc::new(Ctx {
            shared: shared.clone(),
            token: opts.token.clone().filter(|t| !t.is_empty()),
            control: opts.control,
            net: opts.net.clone(),
            loopback_only: is_default_bind(&opts.bind),
            port: addr.port(),
        });
        let (s2, c2) = (server.clone(), ctx);
        threads.push(
            std::thread::Builder::new()
                .name("web".into())
                .spawn(move || {
                    while let Ok(req) = s2.recv() {
                        let c = c2.clone();
                        let _ = std::thread::Builder::new()
                            .name("web-request".into())
                            .spawn(move || handle(&c, req));
                    }
                })
                .map_err(|e| e.to_string())?,
        );
        Ok(Self {
            server,
            shared,
            addr,
            token: opts.token.filter(|t| !t.is_empty()),
            threads,
        })
    }

    /// The address it listens on.
    pub fn addr(&self) -> SocketAddr {
        self.addr
    }

    /// The page's address, with the token when there is one.
    pub fn url(&self) -> String {
        match &self.token {
            Some(t) => format!("http://{}/?token={t}", self.addr),
            None => format!("http://{}/", self.addr),
        }
    }

    /// Stops serving and following.
    pub fn stop(mut self) {
        self.halt();
    }

    fn halt(&mut self) {
        self.shared.stop.store(true, Ordering::Release);
        self.shared.changed.notify_all();
        self.server.unblock();
        for t in self.threads.drain(..) {
            let _ = t.join();
        }
    }
}

impl Drop for WebServer {
    fn drop(&mut self) {
        self.halt();
    }
}

/// Sets TCP_NODELAY on the listening socket; Linux gives it to every
/// accepted connection. An event stream is many small writes: with Nagle's
/// algorithm each could wait for the browser's delayed ACK (up to 40 ms).
fn no_delay(listener: &std::net::TcpListener) {
    use std::os::fd::AsRawFd;
    let one: libc::c_int = 1;
    // SAFETY: a valid socket descriptor, and a pointer to an int of the
    // size given, for the duration of the call.
    let rc = unsafe {
        libc::setsockopt(
            listener.as_raw_fd(),
            libc::IPPROTO_TCP,
            libc::TCP_NODELAY,
            (&raw const one).cast(),
            std::mem::size_of::<libc::c_int>() as libc::socklen_t,
        )
    };
    if rc != 0 {
        tracing::debug!("TCP_NODELAY: {}", std::io::Error::last_os_error());
    }
}

// ------------------------------------------------------------- following

/// Follows every run on `net`: one subscription to all runs' events, the
/// runs' liveliness, and each run's history on first sight or after a gap.
fn follow(net: Net, shared: Arc<Shared>) -> Result<std::thread::JoinHandle<()>, String> {
    let events = net.subscribe("missions/*/events", 1 << 20).map_err(|e| e.to_string())?;
    let alive = net
        .watch_liveliness("missions/*/alive", 1024)
        .map_err(|e| e.to_string())?;
    std::thread::Builder::new()
        .name("web-follow".into())
        .spawn(move || {
            let mut dropped_seen = 0;
            while !shared.stop.load(Ordering::Acquire) {
                let mut touched = false;
                while let Some(s) = alive.try_recv() {
                    let Some(run) = run_of(&s.key, "/alive") else { continue };
                    let known = shared.runs().contains_key(run);
                    if s.put && !known {
                        // Seen before any event reached us: take its history.
                        fill(&net, &shared, run, None);
                    }
                    if let Some(r) = shared.runs().get_mut(run) {
                        r.alive = s.put;
                    }
                    touched = true;
                }
                if let Some(s) = events.recv_timeout(Duration::from_millis(50))
                    && let (Some(run), Ok(e)) = (run_of(&s.key, "/events"), serde_json::from_slice::<Event>(&s.payload))
                {
                    let next = shared.runs().get(run).map(RunData::next_seq);
                    match next {
                        Some(n) if e.seq < n => {}
                        Some(n) if e.seq == n => {
                            let text: Arc<str> = String::from_utf8_lossy(&s.payload).into();
                            if let Some(r) = shared.runs().get_mut(run) {
                                r.push(&e, text);
                            }
                        }
                        // New, or a gap: the history has everything up to here.
                        _ => fill(&net, &shared, run, Some(e.seq)),
                    }
                    touched = true;
                }
                let dropped = events.dropped();
                if dropped > dropped_seen {
                    dropped_seen = dropped;
                    let alive_runs: Vec<String> = shared
                        .runs()
                        .iter()
                        .filter(|(_, r)| r.alive)
                        .map(|(k, _)| k.clone())
                        .collect();
                    for run in alive_runs {
                        fill(&net, &shared, &run, None);
                    }
                }
                if touched {
                    forget_old(&shared);
                    shared.changed.notify_all();
                }
            }
        })
        .map_err(|e| e.to_string())
}

fn run_of<'k>(key: &'k str, suffix: &str) -> Option<&'k str> {
    key.strip_prefix("missions/")?.strip_suffix(suffix)
}

/// Fetches `run`'s events it has not got yet (up to `to`) from the run's
/// history queryable.
fn fill(net: &Net, shared: &Shared, run: &str, to: Option<u64>) {
    let from = shared.runs().get(run).map_or(0, RunData::next_seq);
    match remote::history(net, run, from, to, Duration::from_secs(3)) {
        Ok(evs) => {
            let mut runs = shared.runs();
            let r = runs.entry(run.to_owned()).or_insert_with(|| RunData {
                source: "live",
                alive: true,
                ..RunData::default()
            });
            for e in &evs {
                if (e.seq == r.next_seq() || r.events.is_empty())
                    && let Ok(text) = serde_json::to_string(e)
                {
                    r.push(e, text.into());
                }
            }
        }
        Err(e) => tracing::debug!("history of {run}: {e}"),
    }
}

fn forget_old(shared: &Shared) {
    let mut runs = shared.runs();
    let mut done: Vec<(Instant, String)> = runs
        .iter()
        .filter(|(_, r)| r.source == "live" && !r.alive)
        .filter_map(|(k, r)| r.finished_at.map(|t| (t, k.clone())))
        .collect();
    if done.len() > KEEP_FINISHED {
        done.sort();
        for (_, k) in done.iter().take(done.len() - KEEP_FINISHED) {
            runs.remove(k);
        }
    }
}

// ------------------------------------------------------------- serving

struct Ctx {
    shared: Arc<Shared>,
    token: Option<String>,
    control: bool,
    net: Option<Net>,
    loopback_only: bool,
    port: u16,
}

fn header<'r>(req: &'r tiny_http::Request, name: &str) -> Option<&'r str> {
    req.headers()
        .iter()
        .find(|h| h.field.as_str().as_str().eq_ignore_ascii_case(name))
        .map(|h| h.value.as_str())
}

fn query<'u>(url: &'u str, name: &str) -> Option<&'u str> {
    let q = url.split_once('?')?.1;
    q.split('&').find_map(|kv| {
        let (k, v) = kv.split_once('=').unwrap_or((kv, ""));
        (k == name).then_some(v)
    })
}

/// Compares without stopping at the first difference.
fn same(a: &str, b: &str) -> bool {
    a.len() == b.len() && a.bytes().zip(b.bytes()).fold(0u8, |d, (x, y)| d | (x ^ y)) == 0
}

fn reply(req: tiny_http::Request, status: u16, kind: &str, body: impl Into<Vec<u8>>) {
    let mut r = tiny_http::Response::from_data(body.into()).with_status_code(status);
    for (k, v) in [
        ("Content-Type", kind),
        ("Cache-Control", "no-store"),
        ("X-Content-Type-Options", "nosniff"),
        (
            "Content-Security-Policy",
            "default-src 'self'; style-src 'self'; img-src 'self' data:; frame-ancestors 'none'",
        ),
    ] {
        if let Ok(h) = tiny_http::Header::from_bytes(k, v) {
            r.add_header(h);
        }
    }
    let _ = req.respond(r);
}

fn error(req: tiny_http::Request, status: u16, message: &str) {
    reply(req, status, "application/json", json!({"error": message}).to_string());
}

/// Why a request may not be answered (the status and the message), if
/// it may not: a Host header other than the loopback address (DNS
/// rebinding), or a missing or wrong access token.
fn refusal(ctx: &Ctx, req: &tiny_http::Request, url: &str) -> Option<(u16, &'static str)> {
    if ctx.loopback_only {
        let host = header(req, "Host").unwrap_or("");
        let ok = [
            format!("127.0.0.1:{}", ctx.port),
            format!("localhost:{}", ctx.port),
            format!("[::1]:{}", ctx.port),
        ]
        .iter()
        .any(|h| h == host);
        if !ok {
            return Some((421, "this monitor answers only to its loopback address"));
        }
    }
    if let Some(t) = &ctx.token {
        let given = query(url, "token")
            .map(str::to_owned)
            .or_else(|| header(req, "Authorization").and_then(|a| a.strip_prefix("Bearer ").map(str::to_owned)));
        if !given.is_some_and(|g| same(&g, t)) {
            return Some((
                401,
                "an access token is required: open the address `mission web` printed (it ends with ?token=...)",
            ));
        }
    }
    None
}

fn handle(ctx: &Ctx, req: tiny_http::Request) {
    let url = req.url().to_owned();
    let path = url.split('?').next().unwrap_or("/").to_owned();
    if let Some((status, message)) = refusal(ctx, &req, &url) {
        return error(req, status, message);
    }
    let method = req.method().clone();
    let parts: Vec<&str> = path.trim_matches('/').split('/').collect();
    match (&method, parts.as_slice()) {
        (tiny_http::Method::Get, [""]) => reply(req, 200, "text/html; charset=utf-8", INDEX),
        (tiny_http::Method::Get, ["app.js"]) => reply(req, 200, "text/javascript; charset=utf-8", APP),
        (tiny_http::Method::Get, ["style.css"]) => reply(req, 200, "text/css; charset=utf-8", STYLE),
        (tiny_http::Method::Get, ["api", "info"]) => {
            let body = json!({
                "control": ctx.control,
                "live": ctx.net.is_some(),
                "version": env!("CARGO_PKG_VERSION"),
            });
            reply(req, 200, "application/json", body.to_string())
        }
        (tiny_http::Method::Get, ["api", "runs"]) => {
            let list: Vec<Value> = ctx
                .shared
                .runs()
                .iter()
                .map(|(id, r)| {
                    json!({
                        "run": id, "mission": r.mission, "source": r.source, "file": r.file,
                        "alive": r.alive, "events": r.events.len(), "outcome": r.outcome,
                        "success": r.success, "started": r.started, "elapsed": r.elapsed,
                    })
                })
                .collect();
            reply(req, 200, "application/json", Value::Array(list).to_string())
        }
        (tiny_http::Method::Get, ["api", "runs", run, "meta"]) => {
            let known = ctx
                .shared
                .runs()
                .get(*run)
                .map(|r| (r.meta.clone(), r.described.clone(), r.source));
            match known {
                Some((Some(cached), _, _)) => reply(req, 200, "application/json", cached.as_bytes()),
                Some((None, d, source)) => {
                    let body: Arc<str> = meta(&d, source, ctx.net.as_ref()).to_string().into();
                    if !d.is_null()
                        && let Some(r) = ctx.shared.runs().get_mut(*run)
                    {
                        r.meta = Some(body.clone());
                    }
                    reply(req, 200, "application/json", body.as_bytes())
                }
                None => error(req, 404, &format!("no run `{run}` is known to this monitor")),
            }
        }
        (tiny_http::Method::Get, ["api", "runs", run, "events"]) => {
            let run = (*run).to_owned();
            let from = header(&req, "Last-Event-ID")
                .and_then(|s| s.parse::<u64>().ok())
                .map(|s| s + 1)
                .or_else(|| query(&url, "from").and_then(|s| s.parse().ok()))
                .unwrap_or(0);
            if !ctx.shared.runs().contains_key(&run) {
                return error(req, 404, &format!("no run `{run}` is known to this monitor"));
            }
            if ctx.shared.streams.fetch_add(1, Ordering::AcqRel) >= MAX_STREAMS {
                ctx.shared.streams.fetch_sub(1, Ordering::AcqRel);
                return error(req, 503, "too many browsers are streaming from this monitor");
            }
            stream(&ctx.shared, &run, from, req.into_writer());
            ctx.shared.streams.fetch_sub(1, Ordering::AcqRel);
        }
        (tiny_http::Method::Post, ["api", "runs", run, "control"]) if ctx.control => {
            let run = (*run).to_owned();
            command(ctx, &run, req);
        }
        _ => error(req, 404, &format!("no such page: {path}")),
    }
}

fn command(ctx: &Ctx, run: &str, mut req: tiny_http::Request) {
    let json_body = header(&req, "Content-Type").is_some_and(|c| c.starts_with("application/json"));
    if !json_body {
        return error(req, 415, "send the command as JSON: {\"command\": \"pause\"}");
    }
    let mut body = String::new();
    if req.as_reader().take(4096).read_to_string(&mut body).is_err() {
        return error(req, 400, "the request body is not UTF-8");
    }
    let command = match serde_json::from_str::<Value>(&body) {
        Ok(v) => v["command"].as_str().map(str::to_owned),
        Err(_) => None,
    };
    let Some(command) = command.filter(|c| remote::COMMANDS.contains(&c.as_str())) else {
        return error(
            req,
            400,
            &format!(
                "expected {{\"command\": ...}} with one of: {}",
                remote::COMMANDS.join(", ")
            ),
        );
    };
    let Some(net) = &ctx.net else {
        return error(req, 409, "a replayed journal cannot be commanded");
    };
    let browser = req.remote_addr().map_or_else(|| "?".to_owned(), ToString::to_string);
    let from = format!("web monitor {} (browser {browser})", net.zid());
    match remote::control_as(net, run, &command, net.user().as_deref(), &from, Duration::from_secs(3)) {
        Ok(v) => reply(req, 200, "application/json", v.to_string()),
        Err(e) => error(req, 502, &e.to_string()),
    }
}

/// Streams `run`'s events from seq `from` as server-sent events: the
/// backlog, a `synced` event, then each new event as it arrives, until the
/// browser goes away or the server stops.
fn stream(shared: &Shared, run: &str, from: u64, mut w: Box<dyn Write + Send>) {
    let head = "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-store\r\nX-Accel-Buffering: no\r\nConnection: close\r\n\r\nretry: 1000\n\n";
    if w.write_all(head.as_bytes()).and_then(|()| w.flush()).is_err() {
        return;
    }
    let mut next = from;
    let mut synced = false;
    let mut quiet_since = Instant::now();
    while !shared.stop.load(Ordering::Acquire) {
        let mut out = String::new();
        {
            let mut runs = shared.runs();
            let Some(r) = runs.get(run) else { return };
            if r.next_seq() <= next && synced {
                let (g, _) = shared
                    .changed
                    .wait_timeout(runs, Duration::from_secs(5))
                    .unwrap_or_else(|p| p.into_inner());
                runs = g;
            }
            let Some(r) = runs.get(run) else { return };
            let start = next.saturating_sub(r.first_seq) as usize;
            for (i, text) in r.events.iter().enumerate().skip(start).take(20_000) {
                let seq = r.first_seq + i as u64;
                out.push_str(&format!("id: {seq}\ndata: {text}\n\n"));
                next = seq + 1;
            }
            if !synced && next >= r.next_seq() {
                synced = true;
                out.push_str(&format!(
                    "event: synced\ndata: {}\n\n",
                    json!({"next": next, "alive": r.alive})
                ));
            }
        }
        if out.is_empty() {
            if quiet_since.elapsed() < Duration::from_secs(5) {
                continue;
            }
            out.push_str(": keep-alive\n\n");
        }
        quiet_since = Instant::now();
        if w.write_all(out.as_bytes()).and_then(|()| w.flush()).is_err() {
            return;
        }
    }
}

/// What the page needs besides the events: the machine, the plots each
/// skill's declared feedback allows, the world map.
fn meta(described: &Value, source: &str, net: Option<&Net>) -> Value {
    let plots: BTreeMap<String, Value> = described["feedback"]
        .as_object()
        .into_iter()
        .flatten()
        .map(|(skill, schema)| (skill.clone(), Value::Array(plots(schema))))
        .collect();
    // The map the run journaled with its simulated world, else one served.
    let map = Some(described["map"].clone()).filter(|m| m.is_object()).or_else(|| {
        if source == "live" {
            net.and_then(network_map)
        } else {
            None
        }
    });
    json!({ "machine": described["machine"], "plots": plots, "map": map })
}

/// The first map a robot (or map server) on the network gives.
fn network_map(net: &Net) -> Option<Value> {
    let replies = net
        .query(
            &robot_interface::key("*", robot_interface::MAP),
            None,
            Duration::from_millis(500),
        )
        .ok()?;
    replies
        .into_iter()
        .filter(|r| r.ok)
        .find_map(|r| serde_json::from_slice(&r.payload).ok())
}

/// The plots a feedback schema allows: one per numeric field (`path`, its
/// dotted key; `lines`, 1 for a number or the length of a fixed-size array
/// of numbers), plus the fields the map draws: `pose` (a field `base` or
/// `pose` of three numbers: x m, y m, heading rad) and `route` (a field
/// `path` of `[x, y]` pairs).
pub fn plots(schema: &Value) -> Vec<Value> {
    let c = crate::model::schema::Checker::new(schema);
    let mut out = Vec::new();
    fn walk(c: &crate::model::schema::Checker<'_>, schema: &Value, prefix: &str, out: &mut Vec<Value>) {
        for (name, s) in c.properties(schema) {
            let s = c.resolve(&s).clone();
            let path = if prefix.is_empty() {
                name.clone()
            } else {
                format!("{prefix}.{name}")
            };
            let types = c.types(&s).unwrap_or_default();
            let has = |t: &str| types.iter().any(|x| x == t);
            let doc = s["description"].as_str().unwrap_or("").to_owned();
            if has("number") || has("integer") {
                out.push(json!({"path": path, "lines": 1, "description": doc}));
            } else if has("object") {
                walk(c, &s, &path, out);
            } else if has("array") {
                let items = c.resolve(&s["items"]).clone();
                let item_types = c.types(&items).unwrap_or_default();
                let numeric = item_types.iter().any(|t| t == "number" || t == "integer");
                let n = s["maxItems"].as_u64().filter(|n| Some(*n) == s["minItems"].as_u64());
                match n {
                    Some(n) if numeric && (1..=8).contains(&n) => {
                        let role = (n == 3 && (name == "base" || name == "pose")).then_some("pose");
                        out.push(json!({"path": path, "lines": n, "description": doc, "role": role}));
                    }
                    _ if name == "path" && item_types.iter().any(|t| t == "array") => {
                        out.push(json!({"path": path, "lines": 0, "description": doc, "role": "route"}));
                    }
                    _ => {}
                }
            }
        }
    }
    walk(&c, schema, "", &mut out);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plots_follow_the_declared_feedback() {
        let schema = json!({
            "type": "object",
            "properties": {
                "base": {"type": ["array", "null"], "items": {"type": "number"}, "minItems": 3, "maxItems": 3, "description": "pose"},
                "path": {"type": "array", "items": {"type": "array", "items": {"type": "number"}, "minItems": 2, "maxItems": 2}},
                "max_force": {"type": "number", "description": "N"},
                "label": {"type": "string"},
                "arm": {"$ref": "#/$defs/Arm"},
            },
            "$defs": {"Arm": {"type": "object", "properties": {"q": {"type": "integer"}}}}
        });
        let p = plots(&schema);
        let by = |k: &str| p.iter().find(|v| v["path"] == k).cloned();
        assert_eq!(by("base").unwrap()["role"], "pose");
        assert_eq!(by("base").unwrap()["lines"], 3);
        assert_eq!(by("path").unwrap()["role"], "route");
        assert_eq!(by("max_force").unwrap()["lines"], 1);
        assert_eq!(by("arm.q").unwrap()["lines"], 1);
        assert!(by("label").is_none(), "{p:?}");
    }

    #[test]
    fn other_addresses_need_the_flag_and_a_token() {
        let opts = |bind: &str, allow: bool, token: Option<&str>| WebOptions {
            bind: bind.parse().unwrap(),
            allow_remote: allow,
            token: token.map(str::to_owned),
            control: false,
            journals: Vec::new(),
            net: None,
        };
        let e = WebServer::start(opts("127.0.0.2:0", false, None))
            .unwrap_err()
            .to_string();
        assert!(e.contains("--allow-remote"), "{e}");
        let e = WebServer::start(opts("127.0.0.2:0", true, None))
            .unwrap_err()
            .to_string();
        assert!(e.contains("--token"), "{e}");
        let s = WebServer::start(opts("127.0.0.2:0", true, Some("s3cret"))).expect("serves");
        assert!(s.url().ends_with("/?token=s3cret"), "{}", s.url());
        s.stop();
    }
}
