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
//! - [`synth`]: recordings from a richer world than the belief (corner
//!   casters, impedance-controlled grippers, noise), to measure the learner.

#![warn(missing_docs)]

pub mod control;
pub mod learn;
pub mod manip;
pub mod mdp;
pub mod model;
pub mod plan;
pub mod planner;
pub mod regions;
pub mod synth;

/// Shared test worlds.
#[cfg(test)]
pub(crate) mod fixtures {
    use crate::regions::{Map, Rect};

    /// An axis-aligned rectangle at `(x, y)` of half extents `(hx, hy)`.
    pub(crate) fn rect(x: f64, y: f64, hx: f64, hy: f64) -> Rect {
        Rect {
            x,
            y,
            theta: 0.0,
            hx,
            hy,
        }
    }

    /// The office of the NAMO experiments (`sim/scenarios/namo-exp*.yaml`):
    /// 8 x 5 m, a wall at x = 0 with a 2 m doorway, blocked on the robot's
    /// side by a square table (north) and a long one (south); the footprint
    /// of the robot plus its 5 cm clearance.
    pub(crate) fn office() -> Map {
        Map {
            bounds: (-4.1, 4.1, -2.6, 2.6),
            walls: vec![
                rect(0.0, 2.55, 4.1, 0.05),
                rect(0.0, -2.55, 4.1, 0.05),
                rect(4.05, 0.0, 0.05, 2.5),
                rect(-4.05, 0.0, 0.05, 2.5),
                rect(0.0, 1.75, 0.05, 0.75),
                rect(0.0, -1.75, 0.05, 0.75),
            ],
            obstacles: vec![
                ("square".into(), rect(-0.55, 0.57, 0.45, 0.45)),
                ("rectangular".into(), rect(-0.45, -0.6, 0.35, 0.7)),
            ],
            radius: 0.3 + crate::regions::CLEARANCE,
        }
    }
}
