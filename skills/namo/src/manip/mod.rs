//! The manipulation planner of Sections IV-B and V-B: grasp points from a
//! grasp angle at the centre of mass (Fig. 4), the model-dependent
//! manipulation policy (eq. 4) that proposes object twists per model class,
//! and a search over grasp, twist and duration that rolls each candidate
//! out with the whole-body controller in the belief world ([`crate::plan`])
//! and keeps the one with the best expected reward, Monte Carlo over the
//! belief.
//!
//! A candidate's duration is not a free parameter to sample: the rollout
//! is checked for an opening every [`Search::check_every`] seconds with the
//! roadmap ([`crate::regions::Roadmap::connected`]), and it ends at the
//! first one, as `Clear` does on the robot (any state that opens the way
//! terminates the action, Section V-C).
//!
//! Beyond the paper: when nothing opens the way from one grasp, a caller
//! may ask for a stroke ([`Plan::staged`], scored by [`way_out`]), and
//! [`hemmed_by`] and [`boxed_in`] say which table stands in a blocker's
//! own way out and whether a pivot cannot open the way at all.
//!
//! Its files, by concern: `belief` (the [`Belief`] and its probes),
//! `grasp` (grasps and stances: [`grasp_at`], [`door_yaw`],
//! [`stance_hemmed_by`]), `policy` (eq. 4: [`policy`], [`Kind`]), `search`
//! ([`search`], [`Plan`], the staged stroke) and `way_out` (the ways out:
//! [`way_out`], [`hemmed_by`], [`boxed_in`]).

use std::f64::consts::{PI, TAU};

use crate::control::Pose;
use crate::regions::Rect;

mod belief;
mod grasp;
mod policy;
mod search;
mod way_out;

pub use belief::{Belief, MAX_STAGES, TURN};
pub use grasp::{Grasp, Robot, boundary, door_yaw, grasp_at, grasp_placed, grasp_yawed, stance_hemmed_by};
pub(crate) use grasp::{candidate_grasps, same_stance, stepped_in};
pub use policy::{Kind, Proposal, kind_of, pivot_grasp_angles, policy};
pub use search::{Plan, Scene, Search, ramped, search};
pub use way_out::{Way, boxed_in, hemmed_by, moved, way_out};

/// Angle `a` wrapped to `[-pi, pi)`.
pub(crate) fn wrap(a: f64) -> f64 {
    (a + PI).rem_euclid(TAU) - PI
}

/// The footprint of an object of `half` at `p`.
pub(crate) fn rect_at(half: (f64, f64), p: &Pose) -> Rect {
    Rect {
        x: p.x,
        y: p.y,
        theta: p.theta,
        hx: half.0,
        hy: half.1,
    }
}

/// Test worlds and models shared by the files' tests.
#[cfg(test)]
pub(crate) mod fixtures {
    use super::Scene;
    use crate::model::Joint;
    use crate::regions::Roadmap;

    /// A locked wheel at `(wx, wy)`: the simulator's braked caster's
    /// coefficients.
    pub(crate) fn locked_wheel(wx: f64, wy: f64) -> Joint {
        Joint {
            wx,
            wy,
            mu_x: 2.5,
            mu_y: 2.5,
            mu_theta: 0.2,
        }
    }

    /// Exp. 1's long table: a locked wheel at its north-west corner.
    pub(crate) fn exp1_pivot() -> Joint {
        locked_wheel(-0.315, 0.63)
    }

    /// `f` on a scene of `map` (an office of Exp. 1's shape) with the
    /// robot in the west and the way to open to the east.
    pub(crate) fn on_office<R>(map: &crate::regions::Map, f: impl FnOnce(&Scene<'_>) -> R) -> R {
        let roadmap = Roadmap::build(map, &crate::regions::Settings::default());
        let rects = map.rects();
        f(&Scene {
            roadmap: &roadmap,
            rects: &rects,
            walls: &map.walls,
            robot_at: (-3.0, 0.0),
            target: (3.0, 0.0),
            value: 0.0,
            make_room: None,
        })
    }
}
