//! What the experiments share with the end-to-end tests (`tests/`, a
//! dev-dependency there): a NAMO journal read back ([`namo`]: Fig. 7's
//! statistics, Fig. 6's key frames), a headless browser on the web monitor
//! ([`browser`]), and where the workspace and its `mission` binary are.
//!
//! The experiments themselves are this crate's binaries (`src/bin/`):
//! `namo-fig7`, `namo-sweep`, `hand-ch4` and `web-bench`.

pub mod browser;
pub mod namo;

use std::path::{Path, PathBuf};
use std::process::Command;

/// The workspace root.
pub fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("workspace root")
        .to_path_buf()
}

/// The build directory of the running executable (`target/debug` or
/// `target/release`).
pub fn target_dir() -> PathBuf {
    let exe = std::env::current_exe().expect("the running executable");
    let dir = exe.parent().expect("the exe's directory");
    // Tests live in `target/debug/deps`, binaries in `target/debug`.
    if dir.ends_with("deps") {
        dir.parent().expect("profile dir").to_path_buf()
    } else {
        dir.to_path_buf()
    }
}

/// The `mission` binary of the same build.
pub fn mission_bin() -> PathBuf {
    let p = target_dir().join(format!("mission{}", std::env::consts::EXE_SUFFIX));
    assert!(p.is_file(), "{} is not built", p.display());
    p
}

/// A free TCP port on 127.0.0.1.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .and_then(|l| l.local_addr())
        .map(|a| a.port())
        .expect("a free port")
}

/// A `mission` command that never triggers the cargo auto-build.
pub fn mission_cmd() -> Command {
    let mut c = Command::new(mission_bin());
    c.env("MISSION_NO_BUILD", "1")
        .env_remove("MISSION_PLUGIN_PATH")
        .current_dir(root());
    c
}
