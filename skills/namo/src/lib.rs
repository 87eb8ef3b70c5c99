//! # namo
//!
//! The algorithms of *Navigation Among Movable Obstacles with Learned
//! Dynamic Constraints* (Scholz et al.), free of the runtime:
//!
//! - [`model`]: the belief world: a rigid object resisted by anisotropic
//!   friction joints `J_w` (Section V-A), rolled out under applied wrenches.
//! - [`control`]: the whole-body controller of Section IV-A: the body
//!   Jacobian (eq. 1), its pseudo-inverse (eq. 2) and the three-step
//!   steering scheme that keeps the grippers in their workspace.
//! - [`learn`]: identification of an object's hidden constraint from a
//!   recorded manipulation (Section III-A), and its class (Section V-B).
//! - [`plan`]: a manipulation rolled out with the controller and the belief
//!   physics, predicting the wrist forces (the efference copy); Monte Carlo
//!   over beliefs.
//! - [`manip`]: the manipulation planner: grasp points from a grasp angle,
//!   the model-dependent policy of Section V-B and the search over grasp,
//!   twist and duration, Monte Carlo over the belief.
//! - [`mdp`]: the NAMO-MDP over regions: eq. (3) and value iteration
//!   backwards from the goal.
//! - [`planner`]: the NAMO planner: regions, manipulation searches per
//!   abstract action (with a cache), and the MDP's decision.
//! - [`regions`]: free-space regions from a roadmap (Fig. 1), the
//!   obstacles that separate them, and opening detection (A*).

#![warn(missing_docs)]

pub mod control;
pub mod learn;
pub mod manip;
pub mod mdp;
pub mod model;
pub mod plan;
pub mod planner;
pub mod regions;
