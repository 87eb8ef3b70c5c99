//! The project's one door to zenoh.
//!
//! Every process (the `mission` runtime, the `sim` server, monitors, tests)
//! opens its session through [`Bus::open`], which starts from the shipped,
//! loopback-only [`DEFAULT_CONFIG`]. Everything here is synchronous: zenoh's
//! own async runtime runs behind the session, so callers (and the plugins the
//! runtime hosts) never see tokio.

use std::collections::HashSet;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Arc, Mutex};
use std::time::Duration;

use zenoh::Wait;
use zenoh::qos::CongestionControl;
use zenoh::sample::SampleKind;

pub use zenoh::config::Config;

/// The shipped configuration (JSON5, zenoh's own format): peer mode,
/// `tcp/127.0.0.1` only, multicast scouting and gossip off, timestamps on,
/// a 2 s lease.
pub const DEFAULT_CONFIG: &str = include_str!("../zenoh-default.json5");

/// Port the runtime listens on by default (zenoh's usual port, on loopback).
pub const DEFAULT_PORT: u16 = 7447;

/// Errors of the bus.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The configuration file could not be read or parsed.
    #[error("zenoh configuration {path}: {message}")]
    Config {
        /// The file, or `<default>`.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// An endpoint given on the command line is not allowed or malformed.
    #[error("endpoint `{0}`: {1}")]
    Endpoint(String, String),
    /// The session could not be opened (port taken, peer unreachable).
    #[error(
        "could not open the zenoh session ({endpoints}): {message}; is the peer running and listening there, and the port free?"
    )]
    Open {
        /// The listen and connect endpoints tried.
        endpoints: String,
        /// zenoh's message.
        message: String,
    },
    /// Any other zenoh failure.
    #[error("zenoh: {0}")]
    Zenoh(String),
}

fn zerr(e: impl std::fmt::Display) -> BusError {
    BusError::Zenoh(clean(&e.to_string()))
}

/// zenoh's messages end with the Rust source location they were raised at
/// (` at /path/file.rs:123.`): useless to a user, so cut.
fn clean(m: &str) -> String {
    let mut out = m.to_string();
    while let Some(i) = out.find(" at /") {
        let rest = &out[i..];
        let Some(rs) = rest.find(".rs:") else { break };
        let digits = rest[rs + 4..].chars().take_while(char::is_ascii_digit).count();
        let mut end = i + rs + 4 + digits;
        if out[end..].starts_with('.') {
            end += 1;
        }
        out.replace_range(i..end, "");
    }
    out
}

/// How to open a session.
#[derive(Debug, Clone, Default)]
pub struct BusOptions {
    /// A zenoh JSON5 file that replaces the shipped default entirely.
    pub config_file: Option<PathBuf>,
    /// Endpoints to listen on (replace the config's list when not empty).
    pub listen: Vec<String>,
    /// Endpoints to connect to (replace the config's list when not empty).
    pub connect: Vec<String>,
    /// Listen on nothing (a pure client such as `mission monitor`).
    pub no_listen: bool,
    /// Open at once even when no peer answers yet, and keep trying the
    /// connect endpoints in the background (a monitor started before the
    /// runs it shows).
    pub keep_trying: bool,
}

impl BusOptions {
    /// Listen on `tcp/127.0.0.1:port`.
    pub fn listen_port(port: u16) -> Self {
        Self {
            listen: vec![format!("tcp/127.0.0.1:{port}")],
            ..Self::default()
        }
    }

    /// Listen nowhere, connect to `endpoint`.
    pub fn connect_to(endpoint: impl Into<String>) -> Self {
        Self {
            connect: vec![endpoint.into()],
            no_listen: true,
            ..Self::default()
        }
    }

    /// A pure client of the network: listens nowhere and connects to
    /// `connect`; with no `connect`, to the endpoints of `config_file` when
    /// one is given (a router's address in a deployment), else to
    /// [`DEFAULT_PORT`] on loopback.
    pub fn client(connect: Option<&str>, config_file: Option<PathBuf>) -> Self {
        let connect = match (connect, &config_file) {
            (Some(c), _) => vec![c.to_string()],
            (None, Some(_)) => Vec::new(),
            (None, None) => vec![format!("tcp/127.0.0.1:{DEFAULT_PORT}")],
        };
        Self {
            config_file,
            connect,
            no_listen: true,
            ..Self::default()
        }
    }

    /// Builds the zenoh configuration these options describe.
    pub fn config(&self) -> Result<Config, BusError> {
        let mut config = match &self.config_file {
            Some(path) => load_config(path)?,
            None => Config::from_json5(DEFAULT_CONFIG).map_err(|e| BusError::Config {
                path: "<default>".into(),
                message: e.to_string(),
            })?,
        };
        let set = |config: &mut Config, key: &str, list: &[String]| -> Result<(), BusError> {
            let json = serde_json::to_string(list).expect("strings serialise");
            config.insert_json5(key, &json).map_err(zerr)
        };
        for e in self.listen.iter().chain(&self.connect) {
            check_endpoint(e)?;
        }
        if self.no_listen && self.config_file.is_none() && !self.connect.is_empty() && !self.keep_trying {
            // A pure client (a monitor, `mission ls`): the peer it connects
            // to routes for it, so it also reaches the runs that peer is
            // connected to (a second run on the machine joins the first).
            // zenoh cannot open a client session before a peer answers, so
            // one that keeps trying stays a peer.
            config.insert_json5("mode", "\"client\"").map_err(zerr)?;
        }
        if self.no_listen {
            set(&mut config, "listen/endpoints", &[])?;
        } else if !self.listen.is_empty() {
            set(&mut config, "listen/endpoints", &self.listen)?;
        }
        if !self.connect.is_empty() {
            set(&mut config, "connect/endpoints", &self.connect)?;
        }
        if self.keep_trying {
            for (k, v) in [
                ("connect/exit_on_failure", "false"),
                ("connect/timeout_ms", "-1"),
                (
                    "connect/retry",
                    "{period_init_ms: 100, period_max_ms: 250, period_increase_factor: 2}",
                ),
            ] {
                config.insert_json5(k, v).map_err(zerr)?;
            }
        }
        Ok(config)
    }
}

/// A free TCP port on 127.0.0.1 (bound and released; another process may
/// take it before it is used, which zenoh then reports).
pub fn free_loopback_port() -> std::io::Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?.local_addr()?.port())
}

/// Reads a zenoh JSON5 configuration file.
pub fn load_config(path: &Path) -> Result<Config, BusError> {
    let err = |message: String| BusError::Config {
        path: path.display().to_string(),
        message,
    };
    let text = std::fs::read_to_string(path).map_err(|e| err(e.to_string()))?;
    Config::from_json5(&text).map_err(|e| err(format!("{e} (the file must be a zenoh JSON5 configuration)")))
}

/// Checks an endpoint is `proto/host:port` with a port; the wildcard
/// addresses are refused so a typo cannot open the robot to every network.
pub fn check_endpoint(e: &str) -> Result<(), BusError> {
    let bad = |m: &str| BusError::Endpoint(e.to_string(), m.to_string());
    let (proto, addr) = e
        .split_once('/')
        .ok_or_else(|| bad("expected PROTO/HOST:PORT, e.g. tcp/127.0.0.1:7447"))?;
    if proto.is_empty() {
        return Err(bad("missing protocol, e.g. tcp/127.0.0.1:7447"));
    }
    let addr = addr.split('#').next().unwrap_or(addr);
    let (host, port) = addr.rsplit_once(':').ok_or_else(|| bad("missing :PORT"))?;
    port.parse::<u16>()
        .map_err(|_| bad("the port must be a number from 0 to 65535"))?;
    let unspecified = host
        .trim_start_matches('[')
        .trim_end_matches(']')
        .parse::<std::net::IpAddr>()
        .is_ok_and(|ip| ip.is_unspecified());
    if unspecified {
        return Err(bad(
            "wildcard addresses are refused; name the interface address (e.g. 127.0.0.1)",
        ));
    }
    Ok(())
}

/// A message received from the bus.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Sample {
    /// The concrete key it was published on.
    pub key: String,
    /// Its payload.
    pub payload: Vec<u8>,
    /// False for a deletion (for liveliness: the token went away).
    pub put: bool,
}

/// One reply to a query.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reply {
    /// Key of the replying queryable (empty for an error reply).
    pub key: String,
    /// Payload of the reply.
    pub payload: Vec<u8>,
    /// False when the queryable answered with an error.
    pub ok: bool,
    /// The zenoh id of the session that answered, when zenoh says (two
    /// replies from two ids on one robot's key are two robots).
    pub from: Option<String>,
}

/// The zenoh session of this process.
#[derive(Clone)]
pub struct Bus {
    session: zenoh::Session,
    endpoints: String,
    user: Option<String>,
}

impl std::fmt::Debug for Bus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bus").field("zid", &self.zid()).finish()
    }
}

impl Bus {
    /// Opens a session from `options`.
    pub fn open(options: &BusOptions) -> Result<Self, BusError> {
        let config = options.config()?;
        let endpoints = describe_endpoints(&config);
        let user = config
            .get_json("transport/auth/usrpwd/user")
            .ok()
            .and_then(|j| serde_json::from_str::<Option<String>>(&j).ok().flatten());
        let session = zenoh::open(config).wait().map_err(|e| BusError::Open {
            endpoints: endpoints.clone(),
            message: match &user {
                // A router that refuses the user/password closes the link
                // during the handshake: zenoh then only says it could not
                // connect.
                Some(u) => format!(
                    "{} (if the router runs there, it may have refused user `{u}`: check the password)",
                    clean(&e.to_string())
                ),
                None => clean(&e.to_string()),
            },
        })?;
        Ok(Self {
            session,
            endpoints,
            user,
        })
    }

    /// The user this session authenticates as (its configuration's
    /// `transport.auth.usrpwd.user`), if any.
    pub fn user(&self) -> Option<String> {
        self.user.clone()
    }

    /// This session's zenoh id.
    pub fn zid(&self) -> String {
        self.session.zid().to_string()
    }

    /// The listen and connect endpoints the session was opened with.
    pub fn endpoints(&self) -> &str {
        &self.endpoints
    }

    /// Publishes `payload` on `key` (reliable, blocking when the network is
    /// congested, so nothing is dropped).
    pub fn put(&self, key: &str, payload: impl Into<Vec<u8>>) -> Result<(), BusError> {
        self.session
            .put(key, payload.into())
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(zerr)
    }

    /// Declares a publisher on `key`, reliable and in Block mode.
    pub fn publisher(&self, key: &str) -> Result<Publisher, BusError> {
        self.publisher_with(key, false)
    }

    /// [`Bus::publisher`], express: each message leaves at once instead of
    /// waiting (up to zenoh's 1 ms batching limit) for others to share its
    /// batch, flushing what was batched before it on the same link, so
    /// order holds between an express and a batched publisher on one key.
    pub fn express_publisher(&self, key: &str) -> Result<Publisher, BusError> {
        self.publisher_with(key, true)
    }

    fn publisher_with(&self, key: &str, express: bool) -> Result<Publisher, BusError> {
        let p = self
            .session
            .declare_publisher(key.to_string())
            .congestion_control(CongestionControl::Block)
            .express(express)
            .wait()
            .map_err(zerr)?;
        Ok(Publisher { inner: p })
    }

    /// Subscribes to `key` into a bounded queue of `capacity` samples. When
    /// the reader falls behind, new samples are dropped and counted
    /// ([`Subscription::dropped`]); the network is never held up.
    pub fn subscribe(&self, key: &str, capacity: usize) -> Result<Subscription, BusError> {
        let (feed, parts) = Subscription::queue(capacity);
        let keep = self.subscribe_with(key, feed)?;
        Ok(parts.with(keep))
    }

    /// Calls `f` for every sample on `key`, on zenoh's own thread: `f` must
    /// return quickly.
    pub fn subscribe_with(
        &self,
        key: &str,
        f: impl Fn(Sample) + Send + Sync + 'static,
    ) -> Result<CallbackSubscription, BusError> {
        let sub = self
            .session
            .declare_subscriber(key.to_string())
            .callback(move |s: zenoh::sample::Sample| f(sample(&s)))
            .wait()
            .map_err(zerr)?;
        Ok(CallbackSubscription { _sub: sub })
    }

    /// Keeps only the newest sample on `key` (a status that is published
    /// often and read now and then): a reader always sees the latest
    /// state, never a backlog.
    pub fn latest(&self, key: &str) -> Result<Latest, BusError> {
        let slot = Arc::new(std::sync::Mutex::new(None));
        let s2 = slot.clone();
        let keep = self.subscribe_with(key, move |s| {
            *s2.lock().unwrap_or_else(|e| e.into_inner()) = Some(s);
        })?;
        Ok(Latest { slot, _keep: keep })
    }

    /// Watches liveliness tokens matching `key`: a `put` sample when one
    /// appears (including those alive now), a deletion when one goes away.
    pub fn watch_liveliness(&self, key: &str, capacity: usize) -> Result<Subscription, BusError> {
        let (feed, parts) = Subscription::queue(capacity);
        let sub = self
            .session
            .liveliness()
            .declare_subscriber(key.to_string())
            .history(true)
            .callback(move |s: zenoh::sample::Sample| feed(sample(&s)))
            .wait()
            .map_err(zerr)?;
        Ok(parts.with(CallbackSubscription { _sub: sub }))
    }

    /// Declares a liveliness token on `key`, alive until dropped.
    pub fn declare_token(&self, key: &str) -> Result<Token, BusError> {
        let t = self
            .session
            .liveliness()
            .declare_token(key.to_string())
            .wait()
            .map_err(zerr)?;
        Ok(Token { _token: t })
    }

    /// The keys of the liveliness tokens alive now that match `key`.
    pub fn alive(&self, key: &str, timeout: Duration) -> Result<Vec<String>, BusError> {
        let replies = self
            .session
            .liveliness()
            .get(key.to_string())
            .timeout(timeout)
            .wait()
            .map_err(zerr)?;
        let mut keys = HashSet::new();
        while let Ok(r) = replies.recv() {
            if let Ok(s) = r.result() {
                keys.insert(s.key_expr().as_str().to_string());
            }
        }
        let mut keys: Vec<String> = keys.into_iter().collect();
        keys.sort();
        Ok(keys)
    }

    /// Queries `key` with an optional payload and collects every reply
    /// that arrives within `timeout`.
    pub fn query(&self, key: &str, payload: Option<&[u8]>, timeout: Duration) -> Result<Vec<Reply>, BusError> {
        // Every reply counts (a paged answer is several replies on one key,
        // which the default consolidation would cut to the last).
        let mut get = self
            .session
            .get(key.to_string())
            .consolidation(zenoh::query::ConsolidationMode::None)
            .timeout(timeout);
        if let Some(p) = payload {
            get = get.payload(p.to_vec());
        }
        let replies = get.wait().map_err(zerr)?;
        let mut out = Vec::new();
        while let Ok(r) = replies.recv() {
            let from = r.replier_id().map(|id| id.zid().to_string());
            out.push(match r.result() {
                Ok(s) => Reply {
                    key: s.key_expr().as_str().to_string(),
                    payload: s.payload().to_bytes().into_owned(),
                    ok: true,
                    from,
                },
                Err(e) => Reply {
                    key: String::new(),
                    payload: e.payload().to_bytes().into_owned(),
                    ok: false,
                    from,
                },
            });
        }
        Ok(out)
    }

    /// Answers queries on `key` with `handler`: each `Ok` page is one
    /// reply, in order (an answer too big for one reply is sent in pages),
    /// `Err(text)` an error reply. Runs on zenoh's thread; keep it short.
    pub fn queryable_pages(
        &self,
        key: &str,
        handler: impl Fn(Request) -> Result<Vec<Vec<u8>>, String> + Send + Sync + 'static,
    ) -> Result<Queryable, BusError> {
        let q = self
            .session
            .declare_queryable(key.to_string())
            .callback(move |query: zenoh::query::Query| {
                let request = Request {
                    key: query.key_expr().as_str().to_string(),
                    parameters: query.parameters().as_str().to_string(),
                    payload: query.payload().map(|p| p.to_bytes().into_owned()).unwrap_or_default(),
                };
                let result = match handler(request) {
                    Ok(pages) => pages
                        .into_iter()
                        .try_for_each(|p| query.reply(query.key_expr().clone(), p).wait()),
                    Err(text) => query.reply_err(short(&text)).wait(),
                };
                if let Err(e) = result {
                    tracing::debug!("could not reply to a query on {}: {e}", query.key_expr());
                }
            })
            .wait()
            .map_err(zerr)?;
        Ok(Queryable { _q: q })
    }

    /// Answers queries on `key` with `handler`: `Ok(bytes)` is a reply,
    /// `Err(text)` an error reply. Runs on zenoh's thread; keep it short.
    pub fn queryable(
        &self,
        key: &str,
        handler: impl Fn(Request) -> Result<Vec<u8>, String> + Send + Sync + 'static,
    ) -> Result<Queryable, BusError> {
        self.queryable_pages(key, move |req| handler(req).map(|bytes| vec![bytes]))
    }

    /// Closes the session (also done when the last clone is dropped).
    pub fn close(&self) {
        if let Err(e) = self.session.close().wait() {
            tracing::debug!("closing the zenoh session: {e}");
        }
    }
}

/// The longest error reply a queryable sends, in bytes: an error message
/// that quotes a bad request (a serde error does) is cut, so a 1 MiB
/// request cannot get a 1 MiB answer.
pub const MAX_ERROR_REPLY: usize = 512;

/// `text` cut to [`MAX_ERROR_REPLY`] bytes (at a character boundary),
/// saying that it was cut.
pub fn short(text: &str) -> String {
    if text.len() <= MAX_ERROR_REPLY {
        return text.to_string();
    }
    const MORE: &str = "... (cut)";
    let mut end = MAX_ERROR_REPLY - MORE.len();
    while !text.is_char_boundary(end) {
        end -= 1;
    }
    format!("{}{MORE}", &text[..end])
}

fn sample(s: &zenoh::sample::Sample) -> Sample {
    Sample {
        key: s.key_expr().as_str().to_string(),
        payload: s.payload().to_bytes().into_owned(),
        put: s.kind() == SampleKind::Put,
    }
}

fn describe_endpoints(config: &Config) -> String {
    let get = |k: &str| config.get_json(k).unwrap_or_else(|_| "[]".into());
    format!(
        "listen {}, connect {}",
        get("listen/endpoints"),
        get("connect/endpoints")
    )
}

/// A query received by a [`Bus::queryable`] handler.
#[derive(Debug, Clone)]
pub struct Request {
    /// The concrete key queried.
    pub key: String,
    /// The selector's parameters (after `?`).
    pub parameters: String,
    /// The query's payload (empty when none).
    pub payload: Vec<u8>,
}

/// A declared publisher.
#[derive(Debug)]
pub struct Publisher {
    inner: zenoh::pubsub::Publisher<'static>,
}

impl Publisher {
    /// Publishes `payload`; blocks while the network is congested.
    pub fn put(&self, payload: impl Into<Vec<u8>>) -> Result<(), BusError> {
        self.inner.put(payload.into()).wait().map_err(zerr)
    }
}

/// The newest sample of a subscription (see [`Bus::latest`]).
pub struct Latest {
    slot: Arc<std::sync::Mutex<Option<Sample>>>,
    _keep: CallbackSubscription,
}

impl std::fmt::Debug for Latest {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Latest").finish_non_exhaustive()
    }
}

impl Latest {
    /// The newest sample that arrived since the last call, if any.
    pub fn take(&self) -> Option<Sample> {
        self.slot.lock().unwrap_or_else(|e| e.into_inner()).take()
    }
}

/// Samples of a subscription, queued for a reader.
pub struct Subscription {
    rx: flume::Receiver<Sample>,
    dropped: Arc<AtomicU64>,
    _keep: CallbackSubscription,
}

impl std::fmt::Debug for Subscription {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Subscription").field("queued", &self.rx.len()).finish()
    }
}

impl Subscription {
    /// A bounded queue: the function that feeds it (dropping and counting
    /// when full) and the reading side, still without its declaration.
    fn queue(capacity: usize) -> (impl Fn(Sample) + Send + Sync + 'static, QueueParts) {
        let (tx, rx) = flume::bounded(capacity.max(1));
        let dropped = Arc::new(AtomicU64::new(0));
        let d = dropped.clone();
        let feed = move |s: Sample| {
            if tx.try_send(s).is_err() {
                d.fetch_add(1, Ordering::Relaxed);
            }
        };
        (feed, QueueParts { rx, dropped })
    }

    /// Waits up to `timeout` for the next sample.
    pub fn recv_timeout(&self, timeout: Duration) -> Option<Sample> {
        self.rx.recv_timeout(timeout).ok()
    }

    /// The next sample if one is queued.
    pub fn try_recv(&self) -> Option<Sample> {
        self.rx.try_recv().ok()
    }

    /// Samples dropped so far because the queue was full.
    pub fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }
}

/// A queue not yet tied to its declaration.
struct QueueParts {
    rx: flume::Receiver<Sample>,
    dropped: Arc<AtomicU64>,
}

impl QueueParts {
    fn with(self, keep: CallbackSubscription) -> Subscription {
        Subscription {
            rx: self.rx,
            dropped: self.dropped,
            _keep: keep,
        }
    }
}

/// A subscription that calls a function; undeclared when dropped.
pub struct CallbackSubscription {
    _sub: zenoh::pubsub::Subscriber<()>,
}

impl std::fmt::Debug for CallbackSubscription {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("CallbackSubscription")
    }
}

/// A liveliness token; the token disappears when this is dropped.
pub struct Token {
    _token: zenoh::liveliness::LivelinessToken,
}

impl std::fmt::Debug for Token {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Token")
    }
}

/// A declared queryable; undeclared when dropped.
pub struct Queryable {
    _q: zenoh::query::Queryable<()>,
}

impl std::fmt::Debug for Queryable {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Queryable")
    }
}

/// Counts messages that did not parse, per key, and logs the first one per
/// key, so a misbehaving peer is visible without flooding the log.
#[derive(Debug, Default)]
pub struct BadMessages {
    inner: Mutex<std::collections::BTreeMap<String, u64>>,
}

impl BadMessages {
    /// Records a message on `key` that failed to parse with `error`.
    pub fn record(&self, key: &str, error: impl std::fmt::Display) {
        let mut g = self.inner.lock().unwrap_or_else(|p| p.into_inner());
        let n = g.entry(key.to_string()).or_insert(0);
        *n += 1;
        if *n == 1 {
            tracing::warn!(
                "ignoring a message on {key} that does not parse: {error} (further ones on this key are only counted)"
            );
        }
    }

    /// Messages that did not parse so far.
    pub fn count(&self) -> u64 {
        self.inner.lock().unwrap_or_else(|p| p.into_inner()).values().sum()
    }

    /// Messages that did not parse so far, per key.
    pub fn by_key(&self) -> std::collections::BTreeMap<String, u64> {
        self.inner.lock().unwrap_or_else(|p| p.into_inner()).clone()
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn source_locations_are_cut_from_zenoh_messages() {
        let m = "Can not create a new TCP listener bound to tcp/127.0.0.1:1: [127.0.0.1:1: Address already in use (os error 98) at /root/.cargo/registry/src/x/zenoh-link-commons-1.10.2/src/tcp.rs:61.]";
        assert_eq!(
            super::clean(m),
            "Can not create a new TCP listener bound to tcp/127.0.0.1:1: [127.0.0.1:1: Address already in use (os error 98)]"
        );
        assert_eq!(super::clean("Timeout! at /a/b/orchestrator.rs:388."), "Timeout!");
        assert_eq!(super::clean("plain"), "plain");
    }
}
