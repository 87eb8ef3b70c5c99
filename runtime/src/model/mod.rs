//! The mission model: a mission file read, checked and built into the
//! types the engine runs. It knows nothing of plugin loading, the
//! executor, zenoh or the simulators: the skills and worlds a mission may
//! name come in through a [`Catalog`](mission::Catalog).
//!
//! - [`yaml`]: the YAML reader, with locations.
//! - [`raw`]: the file as written (serde types with locations).
//! - [`diag`]: diagnostics rendered as `FILE:LINE:COL: error: ...`.
//! - [`schema`]: checking parameter values against skill schemas.
//! - [`mission`]: loading and building a file into a [`mission::Mission`].
//! - [`tree`]: the machine tree as the journal and the monitors show it.
//! - [`graph`]: Graphviz output; [`format_schema`]: JSON Schema output.

pub mod diag;
pub mod expr;
pub mod format_schema;
pub mod graph;
pub mod mission;
pub mod raw;
pub mod schema;
pub mod tree;
pub mod yaml;
