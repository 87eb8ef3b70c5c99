//! The engine: runs a checked mission.
//!
//! - [`clock`]: the mission's clock (the lockstep robot's, or wall time)
//!   that timeouts and skills' waits run on.
//! - [`executor`]: the hierarchical executor, its run control (tokens,
//!   pause, stop, the [`executor::ExecutorHandle`]), resume and the table
//!   of calls a skill makes back into the runtime.
//! - [`events`]: the events of a run, numbered on one bus, with the
//!   journal and the trace as observers.
//! - [`robots`]: which robot a run drives; one robot per name.
//! - [`memory`]: the allocator kept from handing memory back.

pub mod clock;
pub mod events;
pub mod executor;
pub mod journal;
pub mod memory;
pub mod robots;
