//! # hand
//!
//! The BATA two-finger tendon-driven hand of Gyawali's thesis (seed 001),
//! planar, and in-hand rolling on it with MPPI. No runtime or zenoh
//! dependency: the simulator serves [`world::HandWorld`] as a robot, and
//! the `RollObject` skill runs [`mppi::Mppi`] on a copy of it.
//!
//! - [`params`]: every number of the hand, from the thesis or chosen.
//! - [`world`]: the rapier2d hand world: fingers, tendons, springs, object.
//! - [`task`]: the rolling MDP: start pinch, goal, cost (eq. 3.1), drops.
//! - [`reduced`]: the same hand in joint coordinates, a fast rollout model.
//! - [`mppi`]: MPPI, Algorithm 2 with eq. (3.9), rollouts on rayon.
//! - [`episode`]: one closed-loop episode in process (the experiments).
pub mod episode;
pub mod mppi;
pub mod params;
pub mod reduced;
pub mod task;
pub mod world;
