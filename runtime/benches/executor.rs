//! The executor's own overhead (criterion):
//! - `transitions/noop_chain`: a mission whose 1000 states each run the
//!   example plugin's `Noop` skill (returns at once) across the plugin
//!   boundary; reported per transition. Events go to no sink, so this is
//!   the executor plus the plugin call, not disk I/O.
//! - `transitions/noop_chain_journal`: the same with the JSON Lines journal
//!   written (to /dev/null), flushed per event as in a real run.
//! - `plugin_call/noop`: one call across the plugin boundary alone.
//! - `journal_sync/{never,state,event}`: a 100-`Noop` chain journaled to
//!   a file on the temp directory's disk under each `--journal-sync`
//!   policy.
//! - `load/N`: parsing and validating a chain of N `Noop` states
//!   (`load_str` with the registry: YAML, structure, skills, parameters).
//!
//! Each is measured with the skills inline (in the bench process: the
//! fastest path) and hosted (in a skill host process, the default
//! isolation: every call crosses two pipes).
//!
//! The bench sets the allocator as the `mission` binary does
//! ([`mission_runtime::engine::memory::keep_freed_memory`]); `BENCH_GLIBC_DEFAULT=1`
//! leaves glibc's defaults, for comparison.
//!
//! Run: `cargo build --release -p mission-plugin-example`, then
//! `cargo bench -p mission-runtime --bench executor` (it loads the plugin
//! from the release build output and says so if it is missing; the host
//! is the `mission` binary cargo builds for the bench).

#[path = "common.rs"]
mod common;

use common::{chain, plugin};
use std::path::Path;

use std::fmt::Write as _;

use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use mission_runtime::engine::events::{Bus, Sink};
use mission_runtime::engine::executor::{Executor, RunOptions};
use mission_runtime::engine::journal::{Journal, JournalSync};
use mission_runtime::model::mission::load_str;
use mission_runtime::plugins::plugin::{Call, Isolation, Registry, Search};

const STATES: usize = 1000;

fn opts() -> RunOptions {
    RunOptions {
        seed: 1,
        run_id: "bench".into(),
        overrides: Vec::new(),
        net: None,
        halt_grace: None,
        resume: None,
        world: None,
        map: None,
        robots: None,
        clock: None,
        link_grace: None,
    }
}

fn bench(c: &mut Criterion) {
    common::allocator_as_binary();
    // SAFETY: set before any thread of this process reads the environment.
    unsafe {
        std::env::set_var(
            mission_runtime::plugins::hosting::client::HOST_ENV,
            env!("CARGO_BIN_EXE_mission"),
        )
    };
    let mut reg = Registry::load(&Search {
        paths: vec![plugin()],
        workspace: false,
    });
    assert!(reg.problems.is_empty(), "{:?}", reg.problems);
    let mut g = c.benchmark_group("load");
    g.sample_size(10);
    for n in [1000usize, 10_000] {
        let text = chain("Noop", "{}", n);
        g.bench_function(format!("{n}"), |b| {
            b.iter(|| load_str(Path::new("bench.yaml"), &text, Some(&reg)).expect("valid"))
        });
    }
    g.finish();
    let m = load_str(Path::new("bench.yaml"), &chain("Noop", "{}", STATES), Some(&reg))
        .expect("valid")
        .mission;
    for isolation in [Isolation::Inline, Isolation::Process] {
        assert!(reg.set_isolation(isolation).is_empty());
        let tag = if isolation == Isolation::Inline { "" } else { "_hosted" };
        let reg = &reg;
        let mut g = c.benchmark_group("transitions");
        g.throughput(Throughput::Elements(STATES as u64));
        g.bench_function(format!("noop_chain{tag}"), |b| {
            b.iter(|| {
                let exec = Executor::new(&m, reg, Bus::new(Vec::new()), opts());
                assert!(exec.run().success);
            });
        });
        g.bench_function(format!("noop_chain_journal{tag}"), |b| {
            b.iter(|| {
                let j = Journal::create(Path::new("/dev/null")).expect("journal");
                let exec = Executor::new(&m, reg, Bus::new(vec![Box::new(j) as Box<dyn Sink>]), opts());
                assert!(exec.run().success);
            });
        });
        g.finish();
        plugin_call(c, reg, tag);
    }
    // The language's benches run inline, as `transitions/noop_chain` does.
    assert!(reg.set_isolation(Isolation::Inline).is_empty());
    language(c, &reg);
    journal_sync(c, &reg);
}

/// `--journal-sync`: a 100-`Noop` chain journaled to a file in the temp
/// directory (its disk), with each policy; reported per transition.
fn journal_sync(c: &mut Criterion, reg: &Registry) {
    const N: usize = 100;
    let m = load_str(Path::new("bench.yaml"), &chain("Noop", "{}", N), Some(reg))
        .expect("valid")
        .mission;
    let path = std::env::temp_dir().join(format!("mission-bench-journal-{}.jsonl", std::process::id()));
    let mut g = c.benchmark_group("journal_sync");
    g.sample_size(10);
    g.throughput(Throughput::Elements(N as u64));
    for (name, sync) in [
        ("never", JournalSync::Never),
        ("state", JournalSync::State),
        ("event", JournalSync::Event),
    ] {
        g.bench_function(name, |b| {
            b.iter(|| {
                let j = Journal::create(&path).expect("journal").with_sync(sync);
                let exec = Executor::new(&m, reg, Bus::new(vec![Box::new(j) as Box<dyn Sink>]), opts());
                assert!(exec.run().success);
            });
        });
    }
    g.finish();
    let _ = std::fs::remove_file(&path);
}

/// The mission language's costs: a typical guard evaluated alone, and a
/// chain of assignments with and without a `while` guard re-checked on
/// every write.
fn language(c: &mut Criterion, reg: &Registry) {
    let guard = mission_runtime::model::expr::Expr::parse("battery >= 0.2 && pose.x < 3.0").expect("parses");
    let mut board = std::collections::BTreeMap::new();
    board.insert("battery".to_owned(), serde_json::json!(0.8));
    board.insert(
        "pose".to_owned(),
        serde_json::json!({"x": 1.5, "y": -0.5, "theta": 0.1}),
    );
    for i in 0..8 {
        board.insert(format!("other{i}"), serde_json::json!([1, 2, 3]));
    }
    c.bench_function("language/guard_eval", |b| {
        b.iter(|| assert!(guard.eval_bool(std::hint::black_box(&board), 0.0).expect("evaluates")))
    });
    let scalar = mission_runtime::model::expr::Expr::parse("battery >= 0.2").expect("parses");
    c.bench_function("language/guard_scalar", |b| {
        b.iter(|| assert!(scalar.eval_bool(std::hint::black_box(&board), 0.0).expect("evaluates")))
    });
    let mut g = c.benchmark_group("transitions");
    g.throughput(Throughput::Elements(STATES as u64));
    // The plain chain under a guard that reads an entry no state writes:
    // what a guard costs the steps that do not touch what it watches.
    for (name, text) in [
        (
            "noop_chain_guarded",
            machine_chain("skill: Noop", STATES, Some("battery >= 0.2")),
        ),
        ("set_chain", machine_chain("set: {n: \"n + 1\"}", STATES, None)),
        (
            "set_chain_guarded",
            machine_chain("set: {n: \"n + 1\"}", STATES, Some("n >= 0")),
        ),
    ] {
        let m = load_str(Path::new("bench.yaml"), &text, Some(reg))
            .expect("valid")
            .mission;
        g.bench_function(name, |b| {
            b.iter(|| {
                let exec = Executor::new(&m, reg, Bus::new(Vec::new()), opts());
                assert!(exec.run().success);
            });
        });
    }
    g.finish();
}

fn plugin_call(c: &mut Criterion, reg: &Registry, tag: &str) {
    let entry = reg.skills.get("Noop").expect("Noop").clone();
    let sh = mission_sdk::testing::null_host();
    c.bench_function(&format!("plugin_call/noop{tag}"), |b| {
        b.iter(|| {
            let r = reg.run(
                &entry,
                &Call {
                    state: "bench/s0",
                    params: b"{}",
                    seed: 1,
                    attempt: 0,
                },
                &sh,
                std::time::Duration::from_secs(2),
            );
            assert_eq!(r.reply().outcome, "done");
        });
    });
}

/// A mission of `n` states in a row each doing `step` (`skill: Noop`,
/// `set: {...}`) inside one machine, guarded by `guard` (`while:`,
/// re-checked on every write of an entry it reads) when given.
fn machine_chain(step: &str, n: usize, guard: Option<&str>) -> String {
    let mut y = String::from(
        "version: 1\nname: bench\nblackboard: {n: 0, battery: 1.0}\noutcomes: [ok]\nsuccess: [ok]\ninitial: m\nstates:\n  m:\n",
    );
    if let Some(g) = guard {
        let _ = writeln!(y, "    while: \"{g}\"");
    }
    y.push_str("    machine:\n      outcomes: [done]\n      initial: s0\n      states:\n");
    for i in 0..n {
        let next = if i + 1 == n {
            "done".to_owned()
        } else {
            format!("s{}", i + 1)
        };
        let _ = writeln!(y, "        s{i}: {{{step}, transitions: {{done: {next}}}}}");
    }
    let tail = if guard.is_some() {
        "{done: ok, while_false: ok}"
    } else {
        "{done: ok}"
    };
    let _ = writeln!(y, "    transitions: {tail}");
    y
}

criterion_group!(benches, bench);
criterion_main!(benches);
