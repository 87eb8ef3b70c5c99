//! The zenoh bus as a running skill sees it: synchronous calls into the
//! host's one session (see [`crate::abi::HostApi`]'s `bus_*` entries). A
//! plugin never links zenoh or an async runtime.

use std::time::Duration;

use serde::Serialize;

use crate::abi::{self, BUS_ERROR, BUS_HALTED, BUS_OK, BUS_TIMEOUT, BUS_UNAVAILABLE, HostApi, RBytes, RStr, wire};
use crate::skill::{Context, SkillError};

/// Why a bus call did not succeed.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum BusError {
    /// The skill was asked to halt while waiting.
    Halted,
    /// The host has no zenoh session (e.g. a unit test host).
    Unavailable,
    /// The call failed.
    Failed(String),
}

impl std::fmt::Display for BusError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Self::Halted => f.write_str("halted"),
            Self::Unavailable => f.write_str("the runtime has no zenoh session"),
            Self::Failed(m) => write!(f, "zenoh: {m}"),
        }
    }
}

impl From<BusError> for SkillError {
    fn from(e: BusError) -> Self {
        match e {
            BusError::Halted => SkillError::Halted,
            other => SkillError::Failed(other.to_string()),
        }
    }
}

/// A message received from the bus.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Sample {
    /// The concrete key it was published on.
    pub key: String,
    /// Its payload (empty for liveliness changes).
    pub payload: Vec<u8>,
    /// False for a deletion; for liveliness, the token went away.
    pub put: bool,
}

/// One reply to [`Context::query`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Reply {
    /// Key of the replying queryable (empty for error replies).
    pub key: String,
    /// Payload.
    pub payload: Vec<u8>,
    /// False for an error reply (then `payload` is its message).
    pub ok: bool,
}

fn secs(d: Duration) -> f64 {
    d.as_secs_f64()
}

impl Context {
    fn bus_api(&self) -> Result<&HostApi, BusError> {
        let api = self.host_api();
        let end = std::mem::offset_of!(HostApi, bus_undeclare) + std::mem::size_of::<usize>();
        if abi::table_has(api.size, end) {
            Ok(api)
        } else {
            Err(BusError::Unavailable)
        }
    }

    fn status(code: i64, out: RBytes) -> Result<Vec<u8>, BusError> {
        // SAFETY: `out` was filled by the host (or left empty) for this call.
        let bytes = unsafe { out.into_vec() };
        match code as i32 {
            BUS_OK => Ok(bytes),
            BUS_HALTED => Err(BusError::Halted),
            BUS_UNAVAILABLE => Err(BusError::Unavailable),
            BUS_ERROR => Err(BusError::Failed(String::from_utf8_lossy(&bytes).into_owned())),
            c if c > 0 || code > 0 => Ok(bytes),
            c => Err(BusError::Failed(format!("unknown status {c}"))),
        }
    }

    /// Publishes `payload` on `key` through the runtime's session.
    pub fn publish(&self, key: &str, payload: &[u8]) -> Result<(), BusError> {
        let api = self.bus_api()?;
        let mut out = RBytes::empty();
        // SAFETY: the host's function, ctx and buffers valid for the call.
        let code = unsafe { (api.bus_put)(api.ctx, RStr::new(key.as_bytes()), RStr::new(payload), &mut out) };
        Self::status(i64::from(code), out).map(drop)
    }

    /// Publishes `value` as JSON on `key`.
    pub fn publish_json(&self, key: &str, value: &impl Serialize) -> Result<(), BusError> {
        let bytes = serde_json::to_vec(value).map_err(|e| BusError::Failed(e.to_string()))?;
        self.publish(key, &bytes)
    }

    fn declare(&self, key: &str, capacity: usize, liveliness: bool) -> Result<Subscriber<'_>, BusError> {
        let api = self.bus_api()?;
        let mut out = RBytes::empty();
        let cap = u32::try_from(capacity).unwrap_or(u32::MAX);
        // SAFETY: as in publish.
        let h = unsafe { (api.bus_subscribe)(api.ctx, RStr::new(key.as_bytes()), cap, liveliness, &mut out) };
        Self::status(h, out)?;
        Ok(Subscriber { ctx: self, handle: h })
    }

    /// Subscribes to `key` (wildcards allowed) into a queue of at most
    /// `capacity` samples; when the skill falls behind, new samples are
    /// dropped rather than slowing the network.
    pub fn subscribe(&self, key: &str, capacity: usize) -> Result<Subscriber<'_>, BusError> {
        self.declare(key, capacity, false)
    }

    /// Watches the liveliness tokens matching `key`: a `put` sample for
    /// each token alive now or appearing later, a deletion when one goes.
    pub fn watch_liveliness(&self, key: &str) -> Result<Subscriber<'_>, BusError> {
        self.declare(key, 64, true)
    }

    /// Queries `key` and returns the replies that arrive within `timeout`.
    pub fn query(&self, key: &str, payload: &[u8], timeout: Duration) -> Result<Vec<Reply>, BusError> {
        let api = self.bus_api()?;
        let mut out = RBytes::empty();
        // SAFETY: as in publish.
        let code = unsafe {
            (api.bus_query)(
                api.ctx,
                RStr::new(key.as_bytes()),
                RStr::new(payload),
                secs(timeout),
                &mut out,
            )
        };
        let bytes = Self::status(i64::from(code), out)?;
        let frames = wire::parse(&bytes).ok_or_else(|| BusError::Failed("badly framed replies".into()))?;
        Ok(frames
            .into_iter()
            .map(|f| Reply {
                key: f.key,
                payload: f.payload,
                ok: f.flag,
            })
            .collect())
    }

    /// Declares a liveliness token on `key`, alive until the returned value
    /// is dropped or the skill ends.
    pub fn declare_token(&self, key: &str) -> Result<LivelinessToken<'_>, BusError> {
        let api = self.bus_api()?;
        let mut out = RBytes::empty();
        // SAFETY: as in publish.
        let h = unsafe { (api.bus_token)(api.ctx, RStr::new(key.as_bytes()), &mut out) };
        Self::status(h, out)?;
        Ok(LivelinessToken { ctx: self, handle: h })
    }

    /// The keys of the liveliness tokens alive now that match `key`.
    pub fn alive(&self, key: &str, timeout: Duration) -> Result<Vec<String>, BusError> {
        let api = self.bus_api()?;
        let mut out = RBytes::empty();
        // SAFETY: as in publish.
        let code = unsafe { (api.bus_alive)(api.ctx, RStr::new(key.as_bytes()), secs(timeout), &mut out) };
        let bytes = Self::status(i64::from(code), out)?;
        let frames = wire::parse(&bytes).ok_or_else(|| BusError::Failed("badly framed keys".into()))?;
        Ok(frames.into_iter().map(|f| f.key).collect())
    }

    fn undeclare(&self, handle: i64) {
        if let Ok(api) = self.bus_api() {
            // SAFETY: as in publish.
            unsafe { (api.bus_undeclare)(api.ctx, handle) }
        }
    }
}

/// A subscription (or liveliness watch) of a running skill; undeclared
/// when dropped.
#[derive(Debug)]
pub struct Subscriber<'c> {
    ctx: &'c Context,
    handle: i64,
}

impl Subscriber<'_> {
    /// Waits up to `timeout` for the next sample: `Ok(None)` on timeout,
    /// `Err(BusError::Halted)` as soon as the skill is asked to halt.
    pub fn recv(&self, timeout: Duration) -> Result<Option<Sample>, BusError> {
        let api = self.ctx.bus_api()?;
        let mut out = RBytes::empty();
        // SAFETY: as in Context::publish.
        let code = unsafe { (api.bus_recv)(api.ctx, self.handle, secs(timeout), &mut out) };
        if code == BUS_TIMEOUT {
            // SAFETY: the host may have left an empty buffer.
            unsafe { out.free() };
            return Ok(None);
        }
        let bytes = Context::status(i64::from(code), out)?;
        let mut frames = wire::parse(&bytes).ok_or_else(|| BusError::Failed("badly framed sample".into()))?;
        let f = frames.pop().ok_or_else(|| BusError::Failed("empty sample".into()))?;
        Ok(Some(Sample {
            key: f.key,
            payload: f.payload,
            put: f.flag,
        }))
    }

    /// The next queued sample, without waiting.
    pub fn try_recv(&self) -> Result<Option<Sample>, BusError> {
        self.recv(Duration::ZERO)
    }
}

impl Drop for Subscriber<'_> {
    fn drop(&mut self) {
        self.ctx.undeclare(self.handle);
    }
}

/// A liveliness token of a running skill; gone when dropped.
#[derive(Debug)]
pub struct LivelinessToken<'c> {
    ctx: &'c Context,
    handle: i64,
}

impl Drop for LivelinessToken<'_> {
    fn drop(&mut self) {
        self.ctx.undeclare(self.handle);
    }
}
