//! Every number of the rope world, in one place.
//!
//! From the seed (002, Sections IV-B and IV-C): a 1 m rope; 10 control points;
//! a 0.5 m rigid handle from the gripper to the rope's end `p_0`; the action
//! `[r, θ, φ]` in the gripper's frame with `r ∈ [-0.09, 0.09]` m and
//! `φ ∈ [-π/2, π/2]`; "identical velocity settings" for every motion; a working
//! area the gripper stays in (Fig. 4).
//!
//! Chosen here (the seed gives none of them): the rope's segments, mass, radius,
//! bending stiffness and damping, the table's friction, the gripper's speeds, the
//! working area's size, the settling time and the camera's noise. A cotton rope of
//! 1 m and 12 mm diameter weighs about 100 g; on a wooden table its friction
//! coefficient is about 0.4, so it stays where it is put; it is floppy, so the
//! bending stiffness is small next to friction (a bend of 0.1 rad at one joint
//! needs 0.5 mN m, while friction holds each 5 cm segment with 20 mN).
//!
//! Frames: the table plane, metres, `x` to the right, `y` away from the robot; the
//! gripper's home is the origin with the handle along `+x`, and the rope starts
//! straight, continuing the handle.

use serde::{Deserialize, Serialize};

/// The rope world's parameters; scenario files override any of them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct RopeParams {
    /// Rope length (m). Seed: 1 m.
    pub length: f64,
    /// Rigid segments of the chain. Chosen: 20 (5 cm each).
    pub segments: usize,
    /// Rope radius (m). Chosen: 6 mm.
    pub radius: f64,
    /// Rope mass (kg). Chosen: 0.1 kg.
    pub mass: f64,
    /// Bending stiffness of each joint between segments (N m/rad). Chosen: 0.005.
    pub bend_stiffness: f64,
    /// Bending damping of each joint (N m s/rad). Chosen: 0.0005.
    pub bend_damping: f64,
    /// Coulomb friction coefficient of the rope on the table. Chosen: 0.4.
    pub table_friction: f64,
    /// Handle length, gripper to `p_0` (m). Seed: 0.5 m.
    pub handle: f64,
    /// Control points along the rope, `p_0` at the handle to `p_{n}` at the free
    /// end, evenly spaced by arc length. Seed: 10.
    pub control_points: usize,
    /// Largest translation per action (m). Seed: 0.09.
    pub max_translation: f64,
    /// Largest rotation per action (rad). Seed: π/2.
    pub max_rotation: f64,
    /// Peak gripper speed of a translation (m/s). Chosen: 0.1.
    pub linear_speed: f64,
    /// Peak gripper angular speed of a rotation (rad/s). Chosen: 0.5.
    pub angular_speed: f64,
    /// The working area: the gripper stays within this distance of its home (m).
    /// Chosen: 0.3.
    pub area_radius: f64,
    /// The working area: the gripper's rotation stays within this of its home
    /// heading (rad). Chosen: π/2.
    pub area_rotation: f64,
    /// Time the rope is left to settle after a motion before it is observed (s).
    /// Chosen: 0.5.
    pub settle: f64,
    /// Standard deviation of each detected control point coordinate (m): the
    /// seed's Kinect2 detector. Chosen: 5 mm, independent per coordinate and frame.
    pub detection_noise: f64,
    /// Physics substep (s). Chosen: 1/500 s.
    pub dt: f64,
    /// How the rope lies at the start: its curvature (rad/m, positive bends it
    /// counter-clockwise), the same along its length; 0 is straight, continuing
    /// the handle (the seed's start). Its rest shape stays straight.
    pub start_curvature: f64,
}

impl Default for RopeParams {
    fn default() -> Self {
        RopeParams {
            length: 1.0,
            segments: 20,
            radius: 0.006,
            mass: 0.1,
            bend_stiffness: 0.005,
            bend_damping: 0.0005,
            table_friction: 0.4,
            handle: 0.5,
            control_points: 10,
            max_translation: 0.09,
            max_rotation: std::f64::consts::FRAC_PI_2,
            linear_speed: 0.1,
            angular_speed: 0.5,
            area_radius: 0.3,
            area_rotation: std::f64::consts::FRAC_PI_2,
            settle: 0.5,
            detection_noise: 0.005,
            dt: 1.0 / 500.0,
            start_curvature: 0.0,
        }
    }
}

impl RopeParams {
    /// Checks that every value is usable; the message names the parameter.
    pub fn check(&self) -> Result<(), String> {
        let positive = [
            ("length", self.length),
            ("radius", self.radius),
            ("mass", self.mass),
            ("handle", self.handle),
            ("max_translation", self.max_translation),
            ("max_rotation", self.max_rotation),
            ("linear_speed", self.linear_speed),
            ("angular_speed", self.angular_speed),
            ("area_radius", self.area_radius),
            ("area_rotation", self.area_rotation),
            ("dt", self.dt),
        ];
        for (name, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("rope parameter `{name}` must be a positive number, got {v}"));
            }
        }
        let non_negative = [
            ("bend_stiffness", self.bend_stiffness),
            ("bend_damping", self.bend_damping),
            ("table_friction", self.table_friction),
            ("settle", self.settle),
            ("detection_noise", self.detection_noise),
        ];
        for (name, v) in non_negative {
            if !(v.is_finite() && v >= 0.0) {
                return Err(format!("rope parameter `{name}` must be zero or positive, got {v}"));
            }
        }
        if !(2..=200).contains(&self.segments) {
            return Err(format!(
                "rope parameter `segments` must be 2 to 200, got {}",
                self.segments
            ));
        }
        if !(2..=100).contains(&self.control_points) {
            return Err(format!(
                "rope parameter `control_points` must be 2 to 100, got {}",
                self.control_points
            ));
        }
        if !(self.start_curvature.is_finite() && self.start_curvature.abs() * self.length <= 2.0 * std::f64::consts::PI)
        {
            return Err(format!(
                "rope parameter `start_curvature` must bend the rope by at most one turn (|curvature| x length <= 2 pi), got {}",
                self.start_curvature
            ));
        }
        if self.dt > 0.01 {
            return Err(format!("rope parameter `dt` must be at most 0.01 s, got {}", self.dt));
        }
        Ok(())
    }

    /// Dimension of the state of eq. (13): `l_0`, `θ_0`, the `n` vectors
    /// `p_i - p_0` and `d`.
    pub fn state_dim(&self) -> usize {
        2 * (self.control_points - 1) + 3
    }
}
