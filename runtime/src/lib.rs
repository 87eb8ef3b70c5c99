//! # mission-runtime
//!
//! Runs missions written as YAML hierarchical state machines whose leaf
//! states run skills from plugins loaded at run time.
//!
//! ## Layout
//!
//! - [`raw`]: the mission file as written (serde types with locations).
//! - [`mission`]: loading and checking a file into a [`mission::Mission`].
//! - [`schema`]: checking parameter values against skill schemas.
//! - [`diag`]: diagnostics rendered as `FILE:LINE:COL: error: ...`.
//! - [`plugin`]: finding, handshaking and calling plugins.
//! - [`hosting`]: out-of-process skill hosts (the default isolation).
//! - [`executor`]: the hierarchical executor and its control handle.
//! - [`robots`]: which robot a run drives; one robot per name.
//! - [`events`]: events, the numbering bus, journal and trace sinks.
//! - [`memory`]: the allocator kept from handing memory back.
//! - [`graph`]: Graphviz output; [`format_schema`]: JSON Schema output.
//! - [`cli`]: the `mission` command.

pub mod call;
pub mod cli;
pub mod diag;
pub mod embedded;
pub mod events;
pub mod executor;
pub mod format_schema;
pub mod graph;
pub mod hosting;
pub mod library;
pub mod memory;
pub mod mission;
pub mod monitor;
pub mod plugin;
pub mod raw;
pub mod remote;
pub mod robots;
pub mod schema;
pub mod sweep;
pub mod tree;
pub mod web;
pub mod yaml;
