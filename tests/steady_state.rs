//! The executor's steady state allocates nothing: a chain of instant skills
//! run inline with no event sink costs the runtime no heap allocation per
//! transition (events are not built when nobody listens, the outcome is
//! borrowed from the mission, the skill's result frame is read in place).
//! Counted on the executor's thread with a counting global allocator; the
//! plugin's own allocations (another binary, its own allocator) are
//! counted by the SDK's test of the same name.

use std::fmt::Write as _;

use mission_e2e::{mission, options, registry};
use mission_runtime::engine::events::Bus;
use mission_runtime::engine::executor::Executor;
use mission_runtime::plugins::plugin::Isolation;
use mission_sdk::testing::{CountingAlloc, allocations};

#[global_allocator]
static A: CountingAlloc = CountingAlloc;

fn chain(n: usize) -> String {
    let mut y = String::from("version: 1\nname: chain\noutcomes: [ok]\nsuccess: [ok]\ninitial: s0\nstates:\n");
    for i in 0..n {
        let next = if i + 1 == n {
            "ok".to_owned()
        } else {
            format!("s{}", i + 1)
        };
        let _ = writeln!(y, "  s{i}: {{skill: Noop, transitions: {{done: {next}}}}}");
    }
    y
}

#[test]
fn a_chain_of_instant_skills_allocates_nothing_per_transition() {
    let mut reg = registry();
    assert!(reg.set_isolation(Isolation::Inline).is_empty());
    let allocations = |n: usize| {
        let m = mission(&reg, &chain(n));
        let exec = Executor::new(&m, &reg, Bus::new(Vec::new()), options(1));
        let before = allocations();
        let s = exec.run();
        let after = allocations();
        assert!(s.success, "{s:?}");
        assert_eq!(s.events, 2 * n as u64 + 2, "every event is numbered, listened or not");
        after - before
    };
    // Warm: the registry's lazily loaded library, thread-locals.
    allocations(10);
    let (short, long) = (allocations(200), allocations(2000));
    let per = (long as f64 - short as f64) / 1800.0;
    assert!(
        per < 0.01,
        "{short} allocations for 200 transitions, {long} for 2000: {per:.2} per transition"
    );
}
