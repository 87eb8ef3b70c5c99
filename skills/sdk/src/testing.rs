//! Run a skill in-process, without the runtime, for a plugin's unit tests.
//!
//! ```
//! use mission_sdk::testing::TestHost;
//! # use mission_sdk::{Context, NoResults, Outcome, Skill, SkillError};
//! # pub struct Nop;
//! # impl Skill for Nop {
//! #     const NAME: &'static str = "Nop";
//! #     const OUTCOMES: &'static [&'static str] = &["done"];
//! #     type Params = serde_json::Value;
//! #     type Results = NoResults;
//! #     fn run(_: serde_json::Value, _: &mut Context) -> Result<Outcome<NoResults>, SkillError> {
//! #         Ok(Outcome::new("done"))
//! #     }
//! # }
//! let host = TestHost::new();
//! let result = host.run::<Nop>(serde_json::json!({}), 7);
//! assert_eq!(result.outcome, "done");
//! ```

use std::ffi::c_void;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Condvar, Mutex};
use std::time::{Duration, Instant};

use crate::abi::{HostApi, RBytes, RStr, RunArgs, no_bus};
use crate::export::{Runner, dispatch, run_skill};
use crate::manifest::RunResult;
use crate::skill::Skill;

/// A minimal in-process host: records feedback and logs, and can be
/// cancelled from another thread.
#[derive(Debug, Default)]
pub struct TestHost {
    cancel: Arc<(Mutex<bool>, Condvar)>,
    paused: AtomicBool,
    deadline: Mutex<Option<Instant>>,
    feedback: Mutex<Vec<serde_json::Value>>,
    logs: Mutex<Vec<(u32, String)>>,
}

impl TestHost {
    /// A host that never cancels.
    pub fn new() -> Self {
        Self::default()
    }

    /// A handle that asks the running skill to halt when called.
    pub fn canceller(&self) -> impl Fn() + Send + Sync + 'static {
        let c = Arc::clone(&self.cancel);
        move || {
            *c.0.lock().unwrap_or_else(|e| e.into_inner()) = true;
            c.1.notify_all();
        }
    }

    /// Gives the next runs a deadline `after` from now.
    pub fn set_deadline(&self, after: Duration) {
        *self.deadline.lock().unwrap_or_else(|e| e.into_inner()) = Some(Instant::now() + after);
    }

    /// Sets whether the mission appears paused.
    pub fn set_paused(&self, paused: bool) {
        self.paused.store(paused, Ordering::SeqCst);
    }

    /// Feedback values reported so far.
    pub fn feedback(&self) -> Vec<serde_json::Value> {
        self.feedback.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    /// Log lines reported so far, with their level.
    pub fn logs(&self) -> Vec<(u32, String)> {
        self.logs.lock().unwrap_or_else(|e| e.into_inner()).clone()
    }

    fn is_cancelled(&self) -> bool {
        self.deadline_passed() || *self.cancel.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    fn deadline_passed(&self) -> bool {
        self.deadline
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .is_some_and(|d| Instant::now() >= d)
    }

    /// Runs `S` with `params` (a JSON object) through the same guarded
    /// path a plugin uses, panics included.
    pub fn run<S: Skill>(&self, params: serde_json::Value, seed: u64) -> RunResult {
        let params = serde_json::to_vec(&params).unwrap_or_default();
        let state = b"test";
        let args = RunArgs {
            size: std::mem::size_of::<RunArgs>(),
            seed,
            attempt: 0,
            state: RStr::new(state),
            params: RStr::new(&params),
        };
        // Its own lifecycle, feedback and log calls; no services, no bus.
        let api = HostApi {
            ctx: self as *const Self as *mut c_void,
            cancelled: t_cancelled,
            wait: t_wait,
            time_left: t_time_left,
            paused: t_paused,
            feedback: t_feedback,
            log: t_log,
            call: t_call,
            ..null_host()
        };
        let runners: [Runner; 1] = [run_skill::<S>];
        // SAFETY: args and api live until dispatch returns.
        let bytes = unsafe { dispatch(&runners, 0, &args, &api) };
        // SAFETY: built by dispatch, freed once here by its own `free`.
        let bytes = unsafe { bytes.into_vec() };
        RunResult::decode(&bytes).unwrap_or_else(RunResult::error)
    }
}

fn host<'a>(ctx: *mut c_void) -> &'a TestHost {
    // SAFETY: ctx is the &TestHost passed in run(), alive during the run.
    unsafe { &*(ctx as *const TestHost) }
}

unsafe extern "C" fn t_cancelled(ctx: *mut c_void) -> bool {
    host(ctx).is_cancelled()
}

unsafe extern "C" fn t_wait(ctx: *mut c_void, seconds: f64) -> bool {
    let h = host(ctx);
    let end = Instant::now() + Duration::from_secs_f64(seconds.clamp(0.0, 1e9));
    let mut g = h.cancel.0.lock().unwrap_or_else(|e| e.into_inner());
    loop {
        if *g || h.deadline_passed() {
            return true;
        }
        let now = Instant::now();
        if now >= end {
            return false;
        }
        let step = (end - now).min(Duration::from_millis(10));
        g = h.cancel.1.wait_timeout(g, step).unwrap_or_else(|e| e.into_inner()).0;
    }
}

unsafe extern "C" fn t_time_left(ctx: *mut c_void) -> f64 {
    match *host(ctx).deadline.lock().unwrap_or_else(|e| e.into_inner()) {
        Some(d) => d.saturating_duration_since(Instant::now()).as_secs_f64(),
        None => f64::INFINITY,
    }
}

unsafe extern "C" fn t_paused(ctx: *mut c_void) -> bool {
    host(ctx).paused.load(Ordering::SeqCst)
}

unsafe extern "C" fn t_feedback(ctx: *mut c_void, json: RStr) {
    // SAFETY: the plugin keeps json alive during the call.
    let v = serde_json::from_slice(unsafe { json.as_bytes() }).unwrap_or(serde_json::Value::Null);
    host(ctx).feedback.lock().unwrap_or_else(|e| e.into_inner()).push(v);
}

unsafe extern "C" fn t_log(ctx: *mut c_void, level: u32, message: RStr) {
    // SAFETY: the plugin keeps message alive during the call.
    let m = unsafe { message.to_string_lossy() };
    host(ctx)
        .logs
        .lock()
        .unwrap_or_else(|e| e.into_inner())
        .push((level, m));
}

unsafe extern "C" fn t_call(_ctx: *mut c_void, service: RStr, _request: RStr) -> RBytes {
    // SAFETY: the plugin keeps service alive during the call.
    let s = unsafe { service.to_string_lossy() };
    let reply = serde_json::json!({"error": format!("the test host offers no service `{s}`")});
    RBytes::from_vec(serde_json::to_vec(&reply).unwrap_or_default())
}

/// A host table whose calls do nothing: never cancelled or paused, no
/// deadline, feedback and logs dropped, no services, no bus. For
/// benchmarks and tests that call a plugin's entry directly.
pub fn null_host() -> HostApi {
    unsafe extern "C" fn never(_: *mut c_void) -> bool {
        false
    }
    unsafe extern "C" fn no_wait(_: *mut c_void, _: f64) -> bool {
        false
    }
    unsafe extern "C" fn forever(_: *mut c_void) -> f64 {
        f64::INFINITY
    }
    unsafe extern "C" fn drop_json(_: *mut c_void, _: RStr) {}
    unsafe extern "C" fn drop_log(_: *mut c_void, _: u32, _: RStr) {}
    unsafe extern "C" fn no_call(_: *mut c_void, _: RStr, _: RStr) -> RBytes {
        RBytes::empty()
    }
    HostApi {
        size: std::mem::size_of::<HostApi>(),
        ctx: std::ptr::null_mut(),
        cancelled: never,
        wait: no_wait,
        time_left: forever,
        paused: never,
        feedback: drop_json,
        log: drop_log,
        call: no_call,
        bus_put: no_bus::put,
        bus_subscribe: no_bus::subscribe,
        bus_recv: no_bus::recv,
        bus_query: no_bus::query,
        bus_token: no_bus::token,
        bus_alive: no_bus::alive,
        bus_undeclare: no_bus::undeclare,
    }
}

thread_local! {
    static ALLOCATIONS: std::cell::Cell<u64> = const { std::cell::Cell::new(0) };
}

/// A global allocator that counts allocations (and reallocations) per
/// thread, for tests that a path allocates nothing: install it with
/// `#[global_allocator] static A: CountingAlloc = CountingAlloc;` in a
/// test binary and read [`allocations`] before and after.
#[derive(Debug, Clone, Copy, Default)]
pub struct CountingAlloc;

/// Allocations this thread has made through [`CountingAlloc`].
pub fn allocations() -> u64 {
    ALLOCATIONS.try_with(std::cell::Cell::get).unwrap_or(0)
}

fn count() {
    let _ = ALLOCATIONS.try_with(|c| c.set(c.get() + 1));
}

// SAFETY: defers to the system allocator; only counts.
unsafe impl std::alloc::GlobalAlloc for CountingAlloc {
    unsafe fn alloc(&self, l: std::alloc::Layout) -> *mut u8 {
        count();
        // SAFETY: the caller's contract, passed on.
        unsafe { std::alloc::System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: std::alloc::Layout) {
        // SAFETY: as above.
        unsafe { std::alloc::System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: std::alloc::Layout, n: usize) -> *mut u8 {
        count();
        // SAFETY: as above.
        unsafe { std::alloc::System.realloc(p, l, n) }
    }
}
