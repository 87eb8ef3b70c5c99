//! Hundreds of runs leave nothing behind: the runtime library run again
//! and again in one process keeps its descriptors, memfds, threads and
//! child processes, and its memory stays bounded; a `mission sweep` leaves
//! no process of its own running once it has ended.
//!
//! The short versions run in the suite; `MISSION_SOAK_RUNS=500 cargo test
//! --release -p mission-e2e --test soak -- --nocapture` is the documented
//! longer run (docs/running.md, "Hours and hundreds").

use std::path::Path;

use mission_runtime::plugins::plugin::Isolation;

/// What this process holds now.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Census {
    fds: usize,
    memfds: usize,
    threads: usize,
    children: usize,
    rss_kib: u64,
}

fn census() -> Census {
    let fds: Vec<_> = std::fs::read_dir("/proc/self/fd")
        .expect("/proc")
        .filter_map(Result::ok)
        .collect();
    let memfds = fds
        .iter()
        .filter(|e| std::fs::read_link(e.path()).is_ok_and(|l| l.to_string_lossy().starts_with("/memfd:")))
        .count();
    let status = std::fs::read_to_string("/proc/self/status").expect("status");
    let field = |name: &str| {
        status
            .lines()
            .find_map(|l| l.strip_prefix(name))
            .and_then(|v| v.split_whitespace().next())
            .and_then(|v| v.parse::<u64>().ok())
            .unwrap_or(0)
    };
    let me = std::process::id().to_string();
    let children = std::fs::read_dir("/proc")
        .expect("/proc")
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().chars().all(|c| c.is_ascii_digit()))
        .filter(|e| {
            std::fs::read_to_string(e.path().join("stat")).is_ok_and(|s| {
                // pid (comm) state ppid ...: the comm may hold spaces.
                s.rsplit_once(')')
                    .and_then(|(_, rest)| rest.split_whitespace().nth(1))
                    .is_some_and(|ppid| ppid == me)
            })
        })
        .count();
    Census {
        fds: fds.len(),
        memfds,
        threads: field("Threads:") as usize,
        children,
        rss_kib: field("VmRSS:"),
    }
}

fn runs() -> usize {
    std::env::var("MISSION_SOAK_RUNS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(40)
}

/// A mission of skills in host processes (the default isolation): every
/// run starts and ends host calls, pipes and a memfd copy of the plugin.
#[test]
fn hundreds_of_runs_in_one_process_leave_nothing_behind() {
    let mut reg = mission_e2e::registry();
    assert!(reg.set_isolation(Isolation::Process).is_empty());
    let m = mission_e2e::mission(
        &reg,
        "version: 1\nname: soak\nblackboard: {n: 0}\noutcomes: [ok]\nsuccess: [ok]\ninitial: a\nstates:\n  \
         a: {skill: Noop, transitions: {done: b}}\n  \
         b: {set: {n: \"n + 1\"}, transitions: {done: c}}\n  \
         c: {skill: Random, params: {min: 0.0, max: 1.0, threshold: 0.5}, transitions: {low: ok, high: ok}}\n",
    );
    // Warm up: the host processes, the allocator's pools, lazy statics.
    for seed in 0..5 {
        assert!(mission_e2e::run(&reg, &m, seed).0.success);
    }
    let before = census();
    let n = runs();
    let mut peak = before.rss_kib;
    for seed in 0..n as u64 {
        assert!(mission_e2e::run(&reg, &m, seed).0.success);
        if seed % 10 == 0 {
            peak = peak.max(census().rss_kib);
        }
    }
    let after = census();
    eprintln!("{n} runs: before {before:?}, after {after:?}, peak RSS {peak} KiB");
    assert_eq!(
        (after.fds, after.memfds, after.children),
        (before.fds, before.memfds, before.children),
        "descriptors, memfds and child processes after {n} runs"
    );
    assert!(after.threads <= before.threads + 2, "threads {before:?} -> {after:?}");
    assert!(
        after.rss_kib <= before.rss_kib + 32 * 1024,
        "memory grew from {} to {} KiB over {n} runs",
        before.rss_kib,
        after.rss_kib
    );
}

/// No process of a sweep (its runs, their skill hosts) is left once it has
/// ended: every process that carries the sweep's mark in its environment
/// is gone, reparented orphans included.
#[test]
fn a_sweep_leaves_no_process_behind() {
    let dir = tempfile::tempdir().unwrap();
    let mark = format!("MISSION_SOAK_MARK={}", std::process::id());
    let seeds = format!("0..{}", (runs() / 2).max(1));
    let out = mission_e2e::mission_cmd()
        .args([
            "sweep",
            "missions/examples/patrol.yaml",
            "--seeds",
            &seeds,
            "--jobs",
            "2",
            "--out",
        ])
        .arg(dir.path())
        .env("MISSION_SOAK_MARK", std::process::id().to_string())
        .output()
        .expect("mission sweep");
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    assert!(Path::new(&dir.path().join("report.md")).is_file());
    let left: Vec<String> = std::fs::read_dir("/proc")
        .unwrap()
        .filter_map(Result::ok)
        .filter(|e| e.file_name().to_string_lossy().chars().all(|c| c.is_ascii_digit()))
        .filter(|e| {
            std::fs::read(e.path().join("environ"))
                .is_ok_and(|env| env.split(|b| *b == 0).any(|v| v == mark.as_bytes()))
        })
        .map(|e| e.file_name().to_string_lossy().to_string())
        .collect();
    assert!(left.is_empty(), "processes of the sweep still running: {left:?}");
}
