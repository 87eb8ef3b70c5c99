//! Every number of the hand, in one place: what the thesis gives (Table 2.1,
//! Section 2.2.2, Section 3.1.1) and what it does not, chosen here.
//!
//! Frames. The hand is planar: every `alpha` of Table 2.1 is 0, so all six
//! joint axes are parallel and the fingers move in one plane. The `d`
//! offsets of Table 2.1 (0.09795 m to the finger base, -0.00275 m to the
//! tip) lie along those axes, out of the plane: they place both fingers in
//! the same plane and change nothing in it, so the planar model drops them.
//! The hand frame has its origin at the palm centre, `x` to the right of
//! the picture and `y` up; the fingers hang along `-y`. The thesis' base frame
//! looks at the hand from the other side, so its `a_0 = -0.05144` (the
//! right finger) is at `x = +0.05144` here: "left to right" is `-x` to `+x`.
//!
//! Gravity. The hand lies on a table, seen from above: the plane of the
//! fingers is horizontal, gravity presses the object onto the table
//! (Coulomb friction against it, `table_friction`) and nothing pulls it
//! along the plane. With gravity in the plane (the hand pointing down),
//! the pinch of two compliant fingers was an unstable equilibrium in this
//! model: with 4, 5.5 or 7 N on both tendons and no command change, the
//! object walked sideways and slipped out within about a second. So a drop is
//! detected as the object leaving the fingertips: touching no link for
//! 0.1 s, or leaving the hand's reach.

use serde::{Deserialize, Serialize};

/// Physics step of the MDP (s): Section 3.1.1, "each time step being 0.01 s".
pub const STEP: f64 = 0.01;
/// Steps of an episode (Section 3.1.1).
pub const EPISODE_STEPS: u32 = 1000;
/// MDP steps per control period: a new command every 0.05 s (20 Hz),
/// as on the real hand (Section 3.3.4).
pub const CONTROL_EVERY: u32 = 5;
/// Largest tendon pull (N): the normalised action in `[-1, 1]` maps onto a
/// pull in `[-10, 0]` N (Section 3.1.1; negative means pulling).
pub const TENDON_MAX: f64 = 10.0;

/// Which finger.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Side {
    /// The right finger (`x > 0`), index 0 of every pair.
    Right,
    /// The left finger (`x < 0`), index 1.
    Left,
}

impl Side {
    /// Both sides, in index order.
    pub const BOTH: [Side; 2] = [Side::Right, Side::Left];

    /// Sign that turns a flexion angle into a counter-clockwise one: the
    /// right finger flexes clockwise (towards `-x`), the left one
    /// counter-clockwise.
    pub fn sign(self) -> f64 {
        match self {
            Side::Right => -1.0,
            Side::Left => 1.0,
        }
    }

    /// Index in `[right, left]` pairs.
    pub fn index(self) -> usize {
        self as usize
    }
}

/// The hand: kinematics from Table 2.1, the virtual spring of
/// Section 2.2.2, and the values the thesis leaves open.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HandParams {
    /// Distance of each finger base from the palm centre (m): `|a_0|` of
    /// Table 2.1.
    pub base_x: f64,
    /// Link lengths, proximal to tip (m): `a_1`, `a_2`, `a_3` of Table 2.1.
    pub links: [f64; 3],
    /// Virtual torsional spring per joint (N m/rad), Section 2.2.2.
    pub spring_k: f64,
    /// Rest angle of the virtual spring (rad), Section 2.2.2.
    pub spring_rest: f64,
    /// Chosen: link masses, proximal to tip (kg). 3D-printed links with
    /// their pins and idlers; the thesis uses the real masses but does not
    /// list them.
    pub link_mass: [f64; 3],
    /// Chosen: half thickness of the links (m); each link is a capsule.
    pub link_radius: f64,
    /// Chosen: tendon moment arm (idler radius) at each joint (m). With
    /// these, a free finger starts to flex at 3.3-5.3 N of pull and the
    /// 10 N limit bends every joint by about a radian.
    pub moment_arm: [f64; 3],
    /// Chosen: joint limits in flexion (rad), proximal to tip. The proximal
    /// joint may open past straight so wide objects fit between the tips.
    pub joint_limits: [(f64, f64); 3],
    /// Chosen: viscous joint damping (N m s/rad).
    pub joint_damping: f64,
    /// Chosen: Coulomb friction of the finger pads (rubber on plastic).
    pub pad_friction: f64,
    /// Chosen: physics substeps per MDP step.
    pub substeps: u32,
    /// Chosen: Coulomb friction between the object and the table it lies
    /// on (gravity is out of the plane, see the module documentation).
    pub table_friction: f64,
}

impl Default for HandParams {
    fn default() -> Self {
        Self {
            base_x: 0.05144,
            links: [0.04214, 0.03714, 0.03451],
            spring_k: 0.01281,
            spring_rest: -1.029,
            link_mass: [0.012, 0.010, 0.008],
            link_radius: 0.006,
            moment_arm: [0.012, 0.010, 0.008],
            joint_limits: [(-0.6, 1.6), (0.0, 1.6), (0.0, 1.6)],
            joint_damping: 0.0005,
            pad_friction: 1.0,
            substeps: 2,
            table_friction: 0.3,
        }
    }
}

impl HandParams {
    /// Where finger `side` is mounted on the palm (m).
    pub fn base(&self, side: Side) -> [f64; 2] {
        [-side.sign() * self.base_x, 0.0]
    }

    /// Total finger length (m).
    pub fn reach(&self) -> f64 {
        self.links.iter().sum()
    }
}

/// The object: a cylinder lying across the fingers, a disc in the plane.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectParams {
    /// Mass (kg); the thesis' baseline is 0.1 (Section 4.1.1).
    pub mass: f64,
    /// Radius (m); the baseline is 0.04.
    pub radius: f64,
    /// Chosen: Coulomb friction of its surface (combined with the pads'
    /// by their mean).
    #[serde(default = "default_friction")]
    pub friction: f64,
}

fn default_friction() -> f64 {
    1.0
}

impl Default for ObjectParams {
    fn default() -> Self {
        Self {
            mass: 0.1,
            radius: 0.04,
            friction: default_friction(),
        }
    }
}

/// A commanded tendon pull made safe (N): clamped to `0..=TENDON_MAX`;
/// a non-finite one is slack.
pub fn clamp_pull(pull: f64) -> f64 {
    if pull.is_finite() {
        pull.clamp(0.0, TENDON_MAX)
    } else {
        0.0
    }
}

/// Converts a normalised action in `[-1, 1]` to a tendon pull (N, `>= 0`);
/// non-finite actions are slack.
pub fn pull_of_action(a: f64) -> f64 {
    if a.is_finite() {
        (a.clamp(-1.0, 1.0) + 1.0) * 0.5 * TENDON_MAX
    } else {
        0.0
    }
}

/// Converts a tendon pull (N, `0..=10`) to the normalised action.
pub fn action_of_pull(pull: f64) -> f64 {
    (pull / TENDON_MAX * 2.0 - 1.0).clamp(-1.0, 1.0)
}
