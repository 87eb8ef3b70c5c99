//! The messages between the runtime and a skill host process, and their
//! framing on the pipes: each frame is a little-endian `u32` length, then
//! that many bytes: a tag byte and the fields in order (integers
//! little-endian, byte strings as a `u32` length and the bytes).
//!
//! JSON (parameters, results, feedback, manifests) is carried as bytes,
//! exactly as it crosses the in-process C ABI, so a hosted skill sees
//! byte for byte what an inline one sees.

use std::io::{self, Read, Write};

/// Version of this protocol; a host started with another refuses to serve
/// (`ToRuntime::Refused`, whose frame never changes).
///
/// - 1: runs, cancel, pause, the host calls but waiting.
/// - 2: waits and the time left are asked of the runtime ([`Op::Wait`],
///   [`Op::TimeLeft`]), so they follow the mission's clock.
pub const PROTOCOL: u32 = 2;

/// Largest frame either side accepts (a skill's result or a query reply
/// can be large; a corrupt length must not allocate gigabytes).
pub const MAX_FRAME: usize = 256 << 20;

/// From the runtime to a host.
#[derive(Debug, Clone, PartialEq)]
pub enum ToHost {
    /// Run skill `index` of the loaded plugin.
    Run {
        /// Index in the plugin's manifest.
        index: u32,
        /// The run's generator seed.
        seed: u64,
        /// Attempt number.
        attempt: u32,
        /// State path.
        state: String,
        /// Parameters (JSON).
        params: Vec<u8>,
        /// Seconds to the nearest deadline (infinite when none).
        time_left: f64,
        /// Whether the mission is paused now.
        paused: bool,
    },
    /// The running skill is asked to halt.
    Cancel,
    /// The mission was paused (true) or resumed (false).
    Paused(bool),
    /// The answer to a [`ToRuntime::Call`].
    Reply {
        /// The call's id.
        id: u64,
        /// Status code or handle.
        code: i64,
        /// The call's output bytes.
        out: Vec<u8>,
    },
}

/// A host call a hosted skill makes; mirrors the entries of `HostApi`.
#[derive(Debug, Clone, PartialEq)]
pub enum Op {
    /// `HostApi::call`.
    Service {
        /// Service name.
        service: String,
        /// JSON request.
        request: Vec<u8>,
    },
    /// `HostApi::bus_put`.
    Put {
        /// Key.
        key: String,
        /// Payload.
        payload: Vec<u8>,
    },
    /// `HostApi::bus_subscribe`.
    Subscribe {
        /// Key expression.
        key: String,
        /// Queue capacity.
        capacity: u32,
        /// Liveliness instead of samples.
        liveliness: bool,
    },
    /// `HostApi::bus_recv`.
    Recv {
        /// Subscription handle.
        handle: i64,
        /// Seconds.
        timeout: f64,
    },
    /// `HostApi::bus_query`.
    Query {
        /// Key expression.
        key: String,
        /// Payload (empty: none).
        payload: Vec<u8>,
        /// Seconds.
        timeout: f64,
    },
    /// `HostApi::bus_token`.
    Token {
        /// Key.
        key: String,
    },
    /// `HostApi::bus_alive`.
    Alive {
        /// Key expression.
        key: String,
        /// Seconds.
        timeout: f64,
    },
    /// `HostApi::wait`, on the mission's clock: code 1 when the skill was
    /// asked to halt meanwhile, else 0.
    Wait {
        /// Seconds on the mission's clock.
        seconds: f64,
    },
    /// `HostApi::time_left`: the output is the seconds left (an `f64`,
    /// little-endian; infinite when there is no deadline).
    TimeLeft,
}

/// From a host to the runtime.
#[derive(Debug, Clone, PartialEq)]
pub enum ToRuntime {
    /// The plugin loaded; its manifest (JSON).
    Hello(Vec<u8>),
    /// The plugin did not load, and why.
    Refused(String),
    /// `HostApi::feedback`.
    Feedback(Vec<u8>),
    /// `HostApi::log`.
    Log {
        /// Level (0 error .. 4 trace).
        level: u32,
        /// Text.
        message: Vec<u8>,
    },
    /// A host call that needs an answer.
    Call {
        /// Id the reply carries.
        id: u64,
        /// What is asked.
        op: Op,
    },
    /// `HostApi::bus_undeclare` (no answer).
    Undeclare(i64),
    /// The skill returned this result frame (`mission_sdk::manifest::Reply`).
    Done(Vec<u8>),
}

/// Builds one frame.
#[derive(Debug, Default)]
struct Enc(Vec<u8>);

impl Enc {
    fn new(tag: u8) -> Self {
        let mut v = Vec::with_capacity(64);
        v.extend_from_slice(&[0, 0, 0, 0, tag]);
        Self(v)
    }
    fn u8(mut self, x: u8) -> Self {
        self.0.push(x);
        self
    }
    fn u32(mut self, x: u32) -> Self {
        self.0.extend_from_slice(&x.to_le_bytes());
        self
    }
    fn u64(mut self, x: u64) -> Self {
        self.0.extend_from_slice(&x.to_le_bytes());
        self
    }
    fn i64(mut self, x: i64) -> Self {
        self.0.extend_from_slice(&x.to_le_bytes());
        self
    }
    fn f64(self, x: f64) -> Self {
        self.u64(x.to_bits())
    }
    fn bool(mut self, x: bool) -> Self {
        self.0.push(u8::from(x));
        self
    }
    fn bytes(mut self, b: &[u8]) -> Self {
        self.0.extend_from_slice(&(b.len() as u32).to_le_bytes());
        self.0.extend_from_slice(b);
        self
    }
    fn done(mut self) -> Vec<u8> {
        let n = (self.0.len() - 4) as u32;
        self.0[..4].copy_from_slice(&n.to_le_bytes());
        self.0
    }
}

/// Reads the fields of one frame.
struct Dec<'a>(&'a [u8]);

impl Dec<'_> {
    fn take(&mut self, n: usize) -> io::Result<&[u8]> {
        if self.0.len() < n {
            return Err(bad("frame ends early"));
        }
        let (h, t) = self.0.split_at(n);
        self.0 = t;
        Ok(h)
    }
    fn u8(&mut self) -> io::Result<u8> {
        Ok(self.take(1)?[0])
    }
    fn u32(&mut self) -> io::Result<u32> {
        let b = self.take(4)?;
        Ok(u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
    }
    fn u64(&mut self) -> io::Result<u64> {
        let b = self.take(8)?;
        let mut a = [0u8; 8];
        a.copy_from_slice(b);
        Ok(u64::from_le_bytes(a))
    }
    fn i64(&mut self) -> io::Result<i64> {
        Ok(self.u64()? as i64)
    }
    fn f64(&mut self) -> io::Result<f64> {
        Ok(f64::from_bits(self.u64()?))
    }
    fn bool(&mut self) -> io::Result<bool> {
        Ok(self.u8()? != 0)
    }
    fn bytes(&mut self) -> io::Result<Vec<u8>> {
        let n = self.u32()? as usize;
        Ok(self.take(n)?.to_vec())
    }
    fn string(&mut self) -> io::Result<String> {
        String::from_utf8(self.bytes()?).map_err(|_| bad("a string is not UTF-8"))
    }
}

fn bad(what: &str) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, format!("skill host protocol: {what}"))
}

impl ToHost {
    /// The frame of this message.
    pub fn encode(&self) -> Vec<u8> {
        match self {
            ToHost::Run {
                index,
                seed,
                attempt,
                state,
                params,
                time_left,
                paused,
            } => Enc::new(1)
                .u32(*index)
                .u64(*seed)
                .u32(*attempt)
                .bytes(state.as_bytes())
                .bytes(params)
                .f64(*time_left)
                .bool(*paused),
            ToHost::Cancel => Enc::new(2),
            ToHost::Paused(p) => Enc::new(3).bool(*p),
            ToHost::Reply { id, code, out } => Enc::new(4).u64(*id).i64(*code).bytes(out),
        }
        .done()
    }

    fn decode(b: &[u8]) -> io::Result<Self> {
        let mut d = Dec(b);
        Ok(match d.u8()? {
            1 => ToHost::Run {
                index: d.u32()?,
                seed: d.u64()?,
                attempt: d.u32()?,
                state: d.string()?,
                params: d.bytes()?,
                time_left: d.f64()?,
                paused: d.bool()?,
            },
            2 => ToHost::Cancel,
            3 => ToHost::Paused(d.bool()?),
            4 => ToHost::Reply {
                id: d.u64()?,
                code: d.i64()?,
                out: d.bytes()?,
            },
            t => return Err(bad(&format!("unknown message tag {t}"))),
        })
    }
}

impl ToRuntime {
    /// The frame of this message.
    pub fn encode(&self) -> Vec<u8> {
        match self {
            ToRuntime::Hello(m) => Enc::new(1).bytes(m),
            ToRuntime::Refused(r) => Enc::new(2).bytes(r.as_bytes()),
            ToRuntime::Feedback(j) => Enc::new(3).bytes(j),
            ToRuntime::Log { level, message } => Enc::new(4).u32(*level).bytes(message),
            ToRuntime::Call { id, op } => {
                let e = Enc::new(5).u64(*id);
                match op {
                    Op::Service { service, request } => e.u8(1).bytes(service.as_bytes()).bytes(request),
                    Op::Put { key, payload } => e.u8(2).bytes(key.as_bytes()).bytes(payload),
                    Op::Subscribe {
                        key,
                        capacity,
                        liveliness,
                    } => e.u8(3).bytes(key.as_bytes()).u32(*capacity).bool(*liveliness),
                    Op::Recv { handle, timeout } => e.u8(4).i64(*handle).f64(*timeout),
                    Op::Query { key, payload, timeout } => e.u8(5).bytes(key.as_bytes()).bytes(payload).f64(*timeout),
                    Op::Token { key } => e.u8(6).bytes(key.as_bytes()),
                    Op::Alive { key, timeout } => e.u8(7).bytes(key.as_bytes()).f64(*timeout),
                    Op::Wait { seconds } => e.u8(8).f64(*seconds),
                    Op::TimeLeft => e.u8(9),
                }
            }
            ToRuntime::Undeclare(h) => Enc::new(6).i64(*h),
            ToRuntime::Done(r) => Enc::new(7).bytes(r),
        }
        .done()
    }

    fn decode(b: &[u8]) -> io::Result<Self> {
        let mut d = Dec(b);
        Ok(match d.u8()? {
            1 => ToRuntime::Hello(d.bytes()?),
            2 => ToRuntime::Refused(d.string()?),
            3 => ToRuntime::Feedback(d.bytes()?),
            4 => ToRuntime::Log {
                level: d.u32()?,
                message: d.bytes()?,
            },
            5 => {
                let id = d.u64()?;
                let op = match d.u8()? {
                    1 => Op::Service {
                        service: d.string()?,
                        request: d.bytes()?,
                    },
                    2 => Op::Put {
                        key: d.string()?,
                        payload: d.bytes()?,
                    },
                    3 => Op::Subscribe {
                        key: d.string()?,
                        capacity: d.u32()?,
                        liveliness: d.bool()?,
                    },
                    4 => Op::Recv {
                        handle: d.i64()?,
                        timeout: d.f64()?,
                    },
                    5 => Op::Query {
                        key: d.string()?,
                        payload: d.bytes()?,
                        timeout: d.f64()?,
                    },
                    6 => Op::Token { key: d.string()? },
                    7 => Op::Alive {
                        key: d.string()?,
                        timeout: d.f64()?,
                    },
                    8 => Op::Wait { seconds: d.f64()? },
                    9 => Op::TimeLeft,
                    t => return Err(bad(&format!("unknown call {t}"))),
                };
                ToRuntime::Call { id, op }
            }
            6 => ToRuntime::Undeclare(d.i64()?),
            7 => ToRuntime::Done(d.bytes()?),
            t => return Err(bad(&format!("unknown message tag {t}"))),
        })
    }
}

/// Reads one frame's body; `Ok(None)` at a clean end of stream.
fn read_frame(r: &mut impl Read) -> io::Result<Option<Vec<u8>>> {
    let mut len = [0u8; 4];
    match r.read_exact(&mut len) {
        Ok(()) => {}
        Err(e) if e.kind() == io::ErrorKind::UnexpectedEof => return Ok(None),
        Err(e) => return Err(e),
    }
    let n = u32::from_le_bytes(len) as usize;
    if n == 0 || n > MAX_FRAME {
        return Err(bad(&format!("frame of {n} bytes")));
    }
    let mut body = vec![0u8; n];
    r.read_exact(&mut body)?;
    Ok(Some(body))
}

/// Reads the next message for a host; `Ok(None)` when the runtime closed
/// the pipe.
pub fn read_to_host(r: &mut impl Read) -> io::Result<Option<ToHost>> {
    read_frame(r)?.map(|b| ToHost::decode(&b)).transpose()
}

/// Reads the next message for the runtime; `Ok(None)` when the host closed
/// the pipe (it exited or died).
pub fn read_to_runtime(r: &mut impl Read) -> io::Result<Option<ToRuntime>> {
    read_frame(r)?.map(|b| ToRuntime::decode(&b)).transpose()
}

/// Writes one frame and flushes it.
pub fn send(w: &mut impl Write, frame: &[u8]) -> io::Result<()> {
    w.write_all(frame)?;
    w.flush()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_message_round_trips() {
        let to_host = [
            ToHost::Run {
                index: 3,
                seed: u64::MAX,
                attempt: 2,
                state: "m/a/b".into(),
                params: b"{\"x\":1}".to_vec(),
                time_left: f64::INFINITY,
                paused: true,
            },
            ToHost::Cancel,
            ToHost::Paused(false),
            ToHost::Reply {
                id: 9,
                code: -2,
                out: vec![0, 1, 2],
            },
        ];
        for m in to_host {
            let f = m.encode();
            assert_eq!(read_to_host(&mut f.as_slice()).unwrap(), Some(m));
        }
        let ops = [
            Op::Service {
                service: "blackboard.get".into(),
                request: b"{}".to_vec(),
            },
            Op::Put {
                key: "k".into(),
                payload: vec![7; 100],
            },
            Op::Subscribe {
                key: "robots/*/alive".into(),
                capacity: 8,
                liveliness: true,
            },
            Op::Recv {
                handle: 4,
                timeout: 0.5,
            },
            Op::Query {
                key: "q".into(),
                payload: vec![],
                timeout: 1.0,
            },
            Op::Token { key: "t".into() },
            Op::Alive {
                key: "a/**".into(),
                timeout: 0.2,
            },
            Op::Wait { seconds: 1.5 },
            Op::TimeLeft,
        ];
        let mut to_rt: Vec<ToRuntime> = ops.into_iter().map(|op| ToRuntime::Call { id: 5, op }).collect();
        to_rt.extend([
            ToRuntime::Hello(b"{}".to_vec()),
            ToRuntime::Refused("no".into()),
            ToRuntime::Feedback(b"1".to_vec()),
            ToRuntime::Log {
                level: 2,
                message: b"hi".to_vec(),
            },
            ToRuntime::Undeclare(3),
            ToRuntime::Done(mission_sdk::manifest::Reply::outcome("done").encode()),
        ]);
        for m in to_rt {
            let f = m.encode();
            assert_eq!(read_to_runtime(&mut f.as_slice()).unwrap(), Some(m));
        }
    }

    #[test]
    fn a_corrupt_stream_is_an_error_not_a_panic() {
        assert!(read_to_runtime(&mut [1u8, 0, 0, 0, 99].as_slice()).is_err());
        assert!(read_to_runtime(&mut [255u8, 255, 255, 255].as_slice()).is_err());
        assert!(read_to_runtime(&mut [3u8, 0, 0, 0, 3, 9].as_slice()).is_err());
        assert_eq!(read_to_runtime(&mut [].as_slice()).unwrap(), None);
    }
}
