//! # sim
//!
//! Planar simulators on rapier2d, served over zenoh as robot interface v1
//! (`docs/robot-interface.md`), so a skill cannot tell the simulator from a
//! robot driver.
//!
//! - [`physics`]: the rigid-body world with a differential-drive robot.
//! - [`hand`]: the two-finger hand world (seed 001), served as robot `hand`.
//! - [`rope`]: the rope world (seed 002), served as robot `arm`.
//! - [`worlds`]: the built-in worlds, by name.
//! - [`scenario`]: scenario files (the NAMO offices), YAML.
//! - [`serve`]: the zenoh server, lockstep or real time.
//! - [`render`]: the world (and paths over it) as SVG.

pub mod hand;
pub mod offices;
pub mod physics;
pub mod render;
pub mod rope;
pub mod scenario;
pub mod serve;
pub mod worlds;

pub use physics::Sim;
pub use serve::Server;
