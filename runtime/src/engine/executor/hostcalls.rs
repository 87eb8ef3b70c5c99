//! The table of calls a running skill makes back into the runtime:
//! cancellation, waiting, feedback, logs, the blackboard service, and the
//! `bus_*` calls through which it reaches robots (each guarded by the
//! robot guard).

use super::*;

/// Runs `f` with the host table of one skill run of `state`: its calls see
/// `shared` and `token`; what the skill declared on the bus is undeclared
/// when `f` returns.
#[inline(always)]
pub(super) fn with_host_api<R>(
    shared: &Shared,
    token: &Arc<Token>,
    state: &str,
    feedback: &[(String, String)],
    f: impl FnOnce(&HostApi) -> R,
) -> R {
    let host = SkillHost {
        shared,
        token,
        state,
        feedback,
        decls: Mutex::new(Decls::default()),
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
    f(&api)
}

/// What a running skill's host calls see.
struct SkillHost<'a> {
    shared: &'a Shared,
    token: &'a Arc<Token>,
    state: &'a str,
    /// Feedback field -> blackboard entry (`feedback:` of the state).
    feedback: &'a [(String, String)],
    /// Subscriptions and tokens the skill declared, by handle; all dropped
    /// (undeclared) when the run ends.
    decls: Mutex<Decls>,
}

enum Decl {
    Sub(mission_bus::Subscription),
    Token(#[allow(dead_code)] mission_bus::Token),
}

/// What one skill run declared, by handle (from 1, never reused within the
/// run). A run declares a few at most: a list, searched.
#[derive(Default)]
struct Decls {
    last: i64,
    items: Vec<(i64, Decl)>,
}

impl Decls {
    fn add(&mut self, d: Decl) -> i64 {
        self.last += 1;
        self.items.push((self.last, d));
        self.last
    }

    fn get(&self, handle: &i64) -> Option<&Decl> {
        self.items.iter().find(|(h, _)| h == handle).map(|(_, d)| d)
    }

    fn remove(&mut self, handle: i64) {
        self.items.retain(|(h, _)| *h != handle);
    }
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
            Ok(s) => h.decls.lock().unwrap_or_else(|e| e.into_inner()).add(Decl::Sub(s)),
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
                // A lockstep robot's step reply moves the mission's clock
                // before the skill sees it.
                if let Some(r) = replies.iter().find(|r| r.ok) {
                    h.token.clock.observe_reply(&key, &r.payload);
                }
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
            Ok(t) => h.decls.lock().unwrap_or_else(|e| e.into_inner()).add(Decl::Token(t)),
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
        host(ctx).decls.lock().unwrap_or_else(|e| e.into_inner()).remove(handle);
    }
}

fn host<'a>(ctx: *mut c_void) -> &'a SkillHost<'a> {
    // SAFETY: ctx is the &SkillHost built in with_host_api, alive for the call.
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
    host(ctx).token.time_left().unwrap_or(f64::INFINITY)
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
    // Fields the state maps to the blackboard, written after the feedback
    // is journaled (a guard reading them is re-checked by the write).
    if !h.feedback.is_empty()
        && let Ok(Value::Object(mut fields)) = serde_json::from_slice::<Value>(bytes)
    {
        for (field, key) in h.feedback {
            if let Some(v) = fields.remove(field) {
                h.shared.set(h.state, key, v);
            }
        }
    }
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
        "clock.now" => serde_json::json!({
            "now": h.token.clock.now(),
            "source": if h.token.clock.is_robot() { "robot" } else { "wall" },
        }),
        "link.grace" => serde_json::json!({ "seconds": h.shared.link_grace.as_secs_f64() }),
        "blackboard.get" => {
            let key = req.get("key").and_then(Value::as_str).unwrap_or("");
            let bb = h.shared.blackboard.lock().unwrap_or_else(|e| e.into_inner());
            serde_json::json!({ "value": bb.get(key) })
        }
        other => serde_json::json!({ "error": format!("this host offers no service `{other}`") }),
    };
    RBytes::from_vec(serde_json::to_vec(&reply).unwrap_or_default())
}
