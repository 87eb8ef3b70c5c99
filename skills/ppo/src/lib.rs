//! # ppo
//!
//! Proximal Policy Optimization (Schulman et al. 2017) as the BATA thesis
//! trains it on the rolling task (seed 001, Section 3.2.2-3.2.3,
//! Algorithm 1, eq. 3.4): the model-free side of its comparison with MPPI.
//! No runtime or zenoh dependency: training runs the `hand` crate's rapier
//! world in process, lockstep, on several environments at once; the
//! `RollObjectLearned` skill loads a checkpoint and runs it on a hand over
//! zenoh.
//!
//! - [`env`]: the rolling MDP for a learner: the 19 observations, a
//!   decision every 0.05 s, the cost of eq. (3.1).
//! - [`policy`]: the 19-32-32-2 actor and its critic on candle, input
//!   normalisation, safetensors checkpoints.
//! - [`train`]: rollouts over the cores, GAE, the clipped objective,
//!   minibatch Adam.
//!
//! Why candle: the project already builds it (PILCO's autodiff), it runs on
//! the CPU without a C++ library (libtorch would be a 2 GB download), and
//! its reverse-mode autodiff and Adam are all PPO needs.
pub mod env;
pub mod policy;
pub mod train;
