//! What the runtime's benchmarks share: the example plugin from the release
//! build, and chain missions.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// Sets the allocator as the `mission` binary does
/// ([`mission_runtime::engine::memory::keep_freed_memory`]), unless
/// `BENCH_GLIBC_DEFAULT` is set (glibc's own settings, for comparison).
/// Call first, before any thread starts.
pub fn allocator_as_binary() {
    if std::env::var_os("BENCH_GLIBC_DEFAULT").is_none() {
        mission_runtime::engine::memory::keep_freed_memory();
    }
}

/// The example plugin of this build (`cargo build --release -p
/// mission-plugin-example` first).
pub fn plugin() -> PathBuf {
    let exe = std::env::current_exe().expect("bench exe");
    let dir = exe.parent().and_then(Path::parent).expect("target/release");
    let name = format!(
        "{}mission_plugin_example{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    );
    for p in [dir.join(&name), dir.join("deps").join(&name)] {
        if p.is_file() {
            return p;
        }
    }
    panic!("build the example plugin first: cargo build --release -p mission-plugin-example");
}

/// A mission of `n` states in a row, each running `skill` with `params`.
pub fn chain(skill: &str, params: &str, n: usize) -> String {
    let mut y = String::from("version: 1\nname: bench\noutcomes: [ok]\nsuccess: [ok]\ninitial: s0\nstates:\n");
    for i in 0..n {
        let next = if i + 1 == n {
            "ok".to_owned()
        } else {
            format!("s{}", i + 1)
        };
        let _ = writeln!(
            y,
            "  s{i}: {{skill: {skill}, params: {params}, transitions: {{done: {next}}}}}"
        );
    }
    y
}
