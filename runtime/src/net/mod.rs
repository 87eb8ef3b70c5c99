//! The network surface: what a run publishes and obeys over zenoh, and
//! the tools that watch and command it from elsewhere.
//!
//! - [`remote`]: the wire protocol (keys, status, snapshot, control
//!   request and reply), the run's telemetry and the client `mission ls`,
//!   `monitor` and `control` use.
//! - [`monitor`]: the terminal monitor; [`web`]: the web monitor.

pub mod monitor;
pub mod remote;
pub mod web;
