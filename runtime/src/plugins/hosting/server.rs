//! The skill host process: `mission skill-host PROTOCOL FILE SHOWN`. It loads one
//! plugin, says hello with its manifest (or why it refused it), then runs
//! the skills the runtime asks for, one at a time, forwarding every host
//! call over its pipes. It ends by itself when the runtime closes its pipe
//! (the runtime exited or died).

use std::ffi::c_void;
use std::fs::File;
use std::io::{BufReader, Write};
use std::os::fd::FromRawFd;
use std::path::Path;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Mutex, OnceLock};

use mission_sdk::abi::{BUS_ERROR, HostApi, RBytes, RStr, RunArgs};

use super::wire::{self, Op, ToHost, ToRuntime};
use crate::plugins::library::open_as as load_plugin_as;

/// Where a waiting host call's answer (code, bytes) is delivered.
type Waiters = std::collections::HashMap<u64, flume::Sender<(i64, Vec<u8>)>>;

/// Everything the proxy host calls share (one run at a time per process).
struct Proxy {
    out: Mutex<File>,
    pending: Mutex<Waiters>,
    next: AtomicU64,
    cancelled: AtomicBool,
    paused: AtomicBool,
}

static PROXY: OnceLock<Proxy> = OnceLock::new();

fn proxy() -> &'static Proxy {
    PROXY.get().expect("the proxy is set before any skill runs")
}

impl Proxy {
    fn send(&self, m: &ToRuntime) {
        let f = m.encode();
        let mut out = self.out.lock().unwrap_or_else(|e| e.into_inner());
        if wire::send(&mut *out, &f).is_err() {
            // The runtime is gone: nothing left to serve.
            // SAFETY: _exit ends the process without running destructors
            // that a skill thread might be using.
            unsafe { libc::_exit(0) };
        }
    }

    fn call(&self, op: Op) -> (i64, Vec<u8>) {
        let id = self.next.fetch_add(1, Ordering::Relaxed);
        let (tx, rx) = flume::bounded(1);
        self.pending.lock().unwrap_or_else(|e| e.into_inner()).insert(id, tx);
        self.send(&ToRuntime::Call { id, op });
        rx.recv()
            .unwrap_or((i64::from(BUS_ERROR), b"the runtime went away".to_vec()))
    }

    /// Asked to halt: the runtime says so (also when a deadline on the
    /// mission's clock passed), within its poll.
    fn is_cancelled(&self) -> bool {
        self.cancelled.load(Ordering::Acquire)
    }
}

/// Makes the proxy the skills' calls go through, writing to the original
/// stdout; fd 1 becomes stderr so a skill's println! cannot corrupt the
/// pipe.
fn install_proxy() {
    // SAFETY: plain descriptor calls on this process's own fds.
    let proto = unsafe {
        let fd = libc::dup(1);
        if fd < 0 || libc::dup2(2, 1) < 0 {
            libc::_exit(3);
        }
        File::from_raw_fd(fd)
    };
    let _ = PROXY.set(Proxy {
        out: Mutex::new(proto),
        pending: Mutex::new(std::collections::HashMap::new()),
        next: AtomicU64::new(1),
        cancelled: AtomicBool::new(false),
        paused: AtomicBool::new(false),
    });
}

/// The thread that reads the runtime's messages: runs go to the returned
/// channel, cancellation, pause and replies to the proxy at once.
fn spawn_reader(p: &'static Proxy) -> flume::Receiver<ToHost> {
    let (runs_tx, runs) = flume::unbounded::<ToHost>();
    std::thread::Builder::new()
        .name("skill-host reader".into())
        .spawn(move || {
            let mut input = BufReader::new(std::io::stdin().lock());
            loop {
                match wire::read_to_host(&mut input) {
                    Ok(Some(m @ ToHost::Run { .. })) => {
                        let _ = runs_tx.send(m);
                    }
                    Ok(Some(ToHost::Cancel)) => {
                        p.cancelled.store(true, Ordering::Release);
                    }
                    Ok(Some(ToHost::Paused(b))) => p.paused.store(b, Ordering::Release),
                    Ok(Some(ToHost::Reply { id, code, out })) => {
                        if let Some(tx) = p.pending.lock().unwrap_or_else(|e| e.into_inner()).remove(&id) {
                            let _ = tx.send((code, out));
                        }
                    }
                    // The runtime closed the pipe or sent garbage: end, even
                    // if a skill is still running.
                    Ok(None) | Err(_) => {
                        let _ = std::io::stderr().flush();
                        // SAFETY: see Proxy::send.
                        unsafe { libc::_exit(0) }
                    }
                }
            }
        })
        .unwrap_or_else(|_| {
            // SAFETY: see Proxy::send.
            unsafe { libc::_exit(3) }
        });
    runs
}

/// Runs the host for a runtime speaking protocol `protocol`; never returns.
pub fn serve(protocol: &str, file: &Path, shown: &Path) -> ! {
    install_proxy();
    let p = proxy();
    if protocol != wire::PROTOCOL.to_string() {
        p.send(&ToRuntime::Refused(format!(
            "the skill host speaks protocol {}, the runtime {protocol}: set {} to the runtime's own `mission` binary",
            wire::PROTOCOL,
            super::client::HOST_ENV
        )));
        // SAFETY: see Proxy::send.
        unsafe { libc::_exit(0) }
    }
    let plugin = match load_plugin_as(file, shown) {
        Ok(pl) => pl,
        Err(e) => {
            p.send(&ToRuntime::Refused(e.to_string()));
            // SAFETY: see Proxy::send.
            unsafe { libc::_exit(0) }
        }
    };
    p.send(&ToRuntime::Hello(
        serde_json::to_vec(&plugin.manifest).unwrap_or_default(),
    ));
    let runs = spawn_reader(p);
    let api = HostApi {
        size: std::mem::size_of::<HostApi>(),
        ctx: std::ptr::null_mut(),
        cancelled: x_cancelled,
        wait: x_wait,
        time_left: x_time_left,
        paused: x_paused,
        feedback: x_feedback,
        log: x_log,
        call: x_call,
        bus_put: x_put,
        bus_subscribe: x_subscribe,
        bus_recv: x_recv,
        bus_query: x_query,
        bus_token: x_token,
        bus_alive: x_alive,
        bus_undeclare: x_undeclare,
    };
    while let Ok(ToHost::Run {
        index,
        seed,
        attempt,
        state,
        params,
        time_left: _,
        paused,
    }) = runs.recv()
    {
        p.cancelled.store(false, Ordering::Release);
        p.paused.store(paused, Ordering::Release);
        let args = RunArgs {
            size: std::mem::size_of::<RunArgs>(),
            seed,
            attempt,
            state: RStr::new(state.as_bytes()),
            params: RStr::new(&params),
        };
        let result = plugin.run_index(index, &args, &api);
        p.send(&ToRuntime::Done(result.frame_bytes().to_vec()));
    }
    // SAFETY: see Proxy::send.
    unsafe { libc::_exit(0) }
}

fn text(s: RStr) -> String {
    // SAFETY: the plugin keeps its strings alive during the call.
    unsafe { s.to_string_lossy() }
}

fn bytes(s: RStr) -> Vec<u8> {
    // SAFETY: as in text.
    unsafe { s.as_bytes() }.to_vec()
}

fn give(out: *mut RBytes, b: Vec<u8>) {
    if !out.is_null() && !b.is_empty() {
        // SAFETY: the plugin passes a valid, writable RBytes.
        unsafe { *out = RBytes::from_vec(b) };
    }
}

unsafe extern "C" fn x_cancelled(_: *mut c_void) -> bool {
    proxy().is_cancelled()
}

/// Waits on the mission's clock: the runtime waits (stepping a lockstep
/// robot) and answers when the time has come or the skill is halted.
unsafe extern "C" fn x_wait(_: *mut c_void, seconds: f64) -> bool {
    let p = proxy();
    if p.is_cancelled() {
        return true;
    }
    let (code, _) = p.call(Op::Wait { seconds });
    code != 0 || p.is_cancelled()
}

unsafe extern "C" fn x_time_left(_: *mut c_void) -> f64 {
    let (_, out) = proxy().call(Op::TimeLeft);
    out.get(..8)
        .and_then(|b| <[u8; 8]>::try_from(b).ok())
        .map_or(f64::INFINITY, f64::from_le_bytes)
}

unsafe extern "C" fn x_paused(_: *mut c_void) -> bool {
    proxy().paused.load(Ordering::Acquire)
}

unsafe extern "C" fn x_feedback(_: *mut c_void, json: RStr) {
    proxy().send(&ToRuntime::Feedback(bytes(json)));
}

unsafe extern "C" fn x_log(_: *mut c_void, level: u32, message: RStr) {
    proxy().send(&ToRuntime::Log {
        level,
        message: bytes(message),
    });
}

unsafe extern "C" fn x_call(_: *mut c_void, service: RStr, request: RStr) -> RBytes {
    let (_, out) = proxy().call(Op::Service {
        service: text(service),
        request: bytes(request),
    });
    RBytes::from_vec(out)
}

fn status(code: i64, out: Vec<u8>, dst: *mut RBytes) -> i32 {
    give(dst, out);
    i32::try_from(code).unwrap_or(BUS_ERROR)
}

unsafe extern "C" fn x_put(_: *mut c_void, key: RStr, payload: RStr, out: *mut RBytes) -> i32 {
    let (c, o) = proxy().call(Op::Put {
        key: text(key),
        payload: bytes(payload),
    });
    status(c, o, out)
}

unsafe extern "C" fn x_subscribe(_: *mut c_void, key: RStr, capacity: u32, liveliness: bool, out: *mut RBytes) -> i64 {
    let (c, o) = proxy().call(Op::Subscribe {
        key: text(key),
        capacity,
        liveliness,
    });
    give(out, o);
    c
}

unsafe extern "C" fn x_recv(_: *mut c_void, handle: i64, timeout: f64, out: *mut RBytes) -> i32 {
    let (c, o) = proxy().call(Op::Recv { handle, timeout });
    status(c, o, out)
}

unsafe extern "C" fn x_query(_: *mut c_void, key: RStr, payload: RStr, timeout: f64, out: *mut RBytes) -> i32 {
    let (c, o) = proxy().call(Op::Query {
        key: text(key),
        payload: bytes(payload),
        timeout,
    });
    status(c, o, out)
}

unsafe extern "C" fn x_token(_: *mut c_void, key: RStr, out: *mut RBytes) -> i64 {
    let (c, o) = proxy().call(Op::Token { key: text(key) });
    give(out, o);
    c
}

unsafe extern "C" fn x_alive(_: *mut c_void, key: RStr, timeout: f64, out: *mut RBytes) -> i32 {
    let (c, o) = proxy().call(Op::Alive {
        key: text(key),
        timeout,
    });
    status(c, o, out)
}

unsafe extern "C" fn x_undeclare(_: *mut c_void, handle: i64) {
    proxy().send(&ToRuntime::Undeclare(handle));
}
