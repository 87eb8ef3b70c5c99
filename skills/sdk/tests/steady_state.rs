//! A plugin's side of a skill call allocates nothing in the steady state
//! when the skill has no parameters, results or message: the empty
//! parameters are read without parsing, the generator is seeded only when
//! drawn from, and the result frame reuses the buffer the host freed last.

use mission_sdk::abi::{RStr, RunArgs};
use mission_sdk::export::{Runner, dispatch, run_skill};
use mission_sdk::manifest::Reply;
use mission_sdk::testing::{CountingAlloc, allocations, null_host};
use mission_sdk::{Context, NoParams, NoResults, Outcome, Skill, SkillError};

#[global_allocator]
static A: CountingAlloc = CountingAlloc;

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

#[test]
fn an_instant_skill_call_allocates_nothing_in_the_plugin() {
    let host = null_host();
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
        let before = allocations();
        for _ in 0..1000 {
            call(params);
        }
        let n = allocations() - before;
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
