//! PILCO (probabilistic inference for learning control, Deisenroth & Rasmussen):
//! Gaussian-process dynamics, moment matching through a policy's closed loop, and
//! analytic (reverse-mode autodiff) policy search. This is the learning engine behind
//! the `ManipulateRope` skill (seed `002`, Section III-A, eqs. 1-9); it has no runtime
//! or zenoh dependency.
//!
//! - [`gp`]: GP regression with ARD kernels, hyper-parameters by the marginal
//!   likelihood, FITC for large data sets.
//! - [`moments`]: moment matching (eqs. 6-7), sine squashing, trigonometric features.
//! - [`policy`]: linear and RBF policies.
//! - [`cost`]: the saturating cost (eq. 12) and its expectation (eq. 8).
//! - [`cascade`]: the long-term cost (eq. 2) and its gradient (eq. 9).
//! - [`learn`]: the learning loop.
//! - [`cartpole`]: the cart-pole swing-up benchmark.

pub mod cartpole;
pub mod cascade;
pub mod cost;
pub mod gp;
pub mod learn;
pub mod linalg;
pub mod moments;
pub mod optimize;
pub mod policy;
pub mod second;

pub use cascade::Task;
pub use cost::{Cost, Saturating};
pub use gp::{Gp, Hyper, Training};
pub use learn::{Env, Learner, Settings, Trial};
pub use moments::{Covariance, Gaussian};
pub use policy::{Policy, Squash};
