//! # mission-runtime
//!
//! Runs missions written as YAML hierarchical state machines whose leaf
//! states run skills from plugins loaded at run time.
//!
//! ## Layers
//!
//! Each layer uses only the layers above it in this list (a test,
//! `runtime/tests/layers.rs`, checks every `use crate::` line):
//!
//! 1. [`model`]: the mission file read, checked and built; diagnostics,
//!    parameter schemas, DOT and JSON Schema output.
//! 2. [`plugins`]: plugin search, handshake and registry; skill calls,
//!    inline and hosted.
//! 3. [`engine`]: the executor and its run control, events with journal
//!    and trace as observers, the robot guard.
//! 4. [`net`]: the wire protocol, telemetry, the remote client and the
//!    terminal and web monitors.
//! 5. [`cli`]: the `mission` command, one file per command, and the
//!    embedded simulator (feature `embedded-sim`).
//!
//! A program embedding the engine needs the items re-exported here:
//!
//! ```no_run
//! use std::path::Path;
//! use mission_runtime::{Bus, Executor, Registry, RunOptions, Search, load_file};
//!
//! let reg = Registry::load(&Search::default());
//! let loaded = load_file(Path::new("missions/room.yaml"), Some(&reg)).expect("a valid mission");
//! let events = Bus::new(Vec::new());
//! let summary = Executor::new(&loaded.mission, &reg, events, RunOptions::default()).run();
//! println!("{}", summary.outcome);
//! ```

pub mod cli;
pub mod engine;
pub mod model;
pub mod net;
pub mod plugins;

pub use engine::events::{Bus, Event, JournalError, Kind, Memory, Sink, read_journal};
pub use engine::executor::{Executor, ExecutorHandle, RunOptions, RunSummary, Stop};
pub use engine::journal::Journal;
pub use engine::robots::{RobotError, RobotGuard};
pub use model::diag::{Report, Severity};
pub use model::mission::{Catalog, Loaded, Mission, load_file, load_str};
pub use plugins::plugin::{Isolation, Registry, Search};
