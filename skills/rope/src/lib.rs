//! The rope world of seed 002 (Sections III-B and IV): a 1 m rope lying on a
//! table, seen from above, whose end `p_0` a gripper moves through a rigid 0.5 m
//! handle (Fig. 5).
//!
//! - [`params`]: every number of the rope, the handle, the gripper and the camera,
//!   in one place, with what the seed gives and what is chosen here.
//! - [`world`]: the physics on rapier2d, the action of eq. (14) executed as a smooth,
//!   bounded-speed motion inside the working area, the control points and the
//!   state of eq. (13).

pub mod params;
pub mod world;

pub use params::RopeParams;
pub use world::{Action, Motion, Plan, RopeWorld, state_of};
