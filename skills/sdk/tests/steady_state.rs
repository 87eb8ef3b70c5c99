//! A plugin's side of a skill call allocates nothing in the steady state
//! when the skill has no parameters, results or message: the empty
//! parameters are read without parsing, the generator is seeded only when
//! drawn from, and the result frame reuses the buffer the host freed last.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::ffi::c_void;

use mission_sdk::abi::{HostApi, RBytes, RStr, RunArgs, no_bus};
use mission_sdk::export::{Runner, dispatch, run_skill};
use mission_sdk::manifest::Reply;
use mission_sdk::{Context, NoParams, NoResults, Outcome, Skill, SkillError};

struct Counting;

thread_local! {
    static ALLOCS: Cell<u64> = const { Cell::new(0) };
}

// SAFETY: defers to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: the caller's contract, passed on.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        // SAFETY: as above.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        let _ = ALLOCS.try_with(|c| c.set(c.get() + 1));
        // SAFETY: as above.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static A: Counting = Counting;

struct Instant;

impl Skill for Instant {
    const NAME: &'static str = "Instant";
    const OUTCOMES: &'static [&'static str] = &["done"];
    type Params = NoParams;
    type Results = NoResults;

    fn run(_: NoParams, ctx: &mut Context) -> Result<Outcome<NoResults>, SkillError> {
        ctx.check()?;
        Ok(Outcome::new("done"))
    }
}

unsafe extern "C" fn never(_: *mut c_void) -> bool {
    false
}
unsafe extern "C" fn no_wait(_: *mut c_void, _: f64) -> bool {
    false
}
unsafe extern "C" fn inf(_: *mut c_void) -> f64 {
    f64::INFINITY
}
unsafe extern "C" fn ignore(_: *mut c_void, _: RStr) {}
unsafe extern "C" fn ignore_log(_: *mut c_void, _: u32, _: RStr) {}
unsafe extern "C" fn no_call(_: *mut c_void, _: RStr, _: RStr) -> RBytes {
    RBytes::empty()
}

#[test]
fn an_instant_skill_call_allocates_nothing_in_the_plugin() {
    let host = HostApi {
        size: std::mem::size_of::<HostApi>(),
        ctx: std::ptr::null_mut(),
        cancelled: never,
        wait: no_wait,
        time_left: inf,
        paused: never,
        feedback: ignore,
        log: ignore_log,
        call: no_call,
        bus_put: no_bus::put,
        bus_subscribe: no_bus::subscribe,
        bus_recv: no_bus::recv,
        bus_query: no_bus::query,
        bus_token: no_bus::token,
        bus_alive: no_bus::alive,
        bus_undeclare: no_bus::undeclare,
    };
    let runners: [Runner; 1] = [run_skill::<Instant>];
    let call = |params: &[u8]| {
        let args = RunArgs {
            size: std::mem::size_of::<RunArgs>(),
            seed: 7,
            attempt: 0,
            state: RStr::new(b"m/s0"),
            params: RStr::new(params),
        };
        // SAFETY: args and host outlive the call.
        let bytes = unsafe { dispatch(&runners, 0, &args, &host) };
        // SAFETY: the frame is read while it lives, then freed once.
        let outcome = unsafe { Reply::parse(bytes.as_slice()).map(|r| r.outcome == "done") };
        // SAFETY: as above.
        unsafe { bytes.free() };
        assert_eq!(outcome, Ok(true));
    };
    for params in [&b"{}"[..], b""] {
        call(params); // warm: the panic hook, the spare buffer
        let before = ALLOCS.with(Cell::get);
        for _ in 0..1000 {
            call(params);
        }
        let n = ALLOCS.with(Cell::get) - before;
        assert_eq!(n, 0, "{n} allocations in 1000 calls with params {params:?}");
    }
    // Parameters that are not empty are still read as JSON, and checked.
    let args = RunArgs {
        size: std::mem::size_of::<RunArgs>(),
        seed: 7,
        attempt: 0,
        state: RStr::new(b"m/s0"),
        params: RStr::new(br#"{"speed": 1}"#),
    };
    // SAFETY: as above.
    let bytes = unsafe { dispatch(&runners, 0, &args, &host) };
    // SAFETY: as above.
    let r = unsafe { Reply::parse(bytes.as_slice()).map(|r| r.to_result()) }.expect("a frame");
    // SAFETY: as above.
    unsafe { bytes.free() };
    assert_eq!(r.outcome, "error");
    assert!(r.message.unwrap_or_default().contains("unknown field `speed`"));
}
