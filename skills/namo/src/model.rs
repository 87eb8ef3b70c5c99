//! The belief world: a planar rigid object on the floor whose motion is
//! resisted by anisotropic friction joints (Section V-A), pushed or pulled
//! by wrenches at grasp points.
//!
//! A joint `J_w = <w_x, w_y, mu_x, mu_y, mu_theta>` sits at body-frame point
//! `(w_x, w_y)` and resists the velocity of that point along the object's x
//! and y axes with Coulomb friction `mu_x N`, `mu_y N`, and rotation with a
//! torque `mu_theta N ROT_RADIUS`, where `N` is the weight the joint
//! carries. Friction is solved at the velocity level with clamped impulses
//! (as a physics engine's contact solver does), so a joint with large
//! coefficients is exactly static and the integration stays stable at any
//! coefficient.

use serde::{Deserialize, Serialize};

/// Gravity (m/s^2).
pub const G: f64 = 9.81;
/// Coefficient above which an axis counts as constrained (Section V-B).
pub const THRESHOLD: f64 = 0.3;
/// Lever arm of the angular friction term (m): torque = `mu_theta N` times this.
pub const ROT_RADIUS: f64 = 0.25;

/// An anisotropic friction joint, `J_w` of the paper.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Joint {
    /// Position in the object frame (m).
    pub wx: f64,
    /// Position in the object frame (m).
    pub wy: f64,
    /// Friction along the object's x axis.
    pub mu_x: f64,
    /// Friction along the object's y axis.
    pub mu_y: f64,
    /// Friction against rotation.
    pub mu_theta: f64,
}

/// The four model classes of Section V-B.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Class {
    /// All three coefficients large: cannot be manipulated.
    Static,
    /// No coefficient large: free in every direction.
    Unconstrained,
    /// Exactly one linear coefficient large: a wheeled body.
    Anisotropic,
    /// Both linear coefficients large: rotates about the joint.
    FixedPoint,
}

impl Class {
    /// The class of a joint.
    pub fn of(j: &Joint) -> Self {
        let (x, y, t) = (j.mu_x > THRESHOLD, j.mu_y > THRESHOLD, j.mu_theta > THRESHOLD);
        match (x, y) {
            (true, true) if t => Self::Static,
            (true, true) => Self::FixedPoint,
            (true, false) | (false, true) => Self::Anisotropic,
            (false, false) => Self::Unconstrained,
        }
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Static => "static",
            Self::Unconstrained => "unconstrained",
            Self::Anisotropic => "anisotropic",
            Self::FixedPoint => "fixed_point",
        }
    }
}

/// A rectangular object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Body {
    /// Half extents along the object's x and y (m).
    pub half: (f64, f64),
    /// Mass (kg).
    pub mass: f64,
}

impl Body {
    /// Moment of inertia about the centre (uniform plate).
    pub fn inertia(&self) -> f64 {
        let (a, b) = (2.0 * self.half.0, 2.0 * self.half.1);
        self.mass * (a * a + b * b) / 12.0
    }
}

/// Pose and velocity of an object (world frame).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct State {
    /// Centre x (m).
    pub x: f64,
    /// Centre y (m).
    pub y: f64,
    /// Heading (rad).
    pub theta: f64,
    /// Velocity x (m/s).
    pub vx: f64,
    /// Velocity y (m/s).
    pub vy: f64,
    /// Angular velocity (rad/s).
    pub w: f64,
}

/// A force applied at a point of the object.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Wrench {
    /// Point of application, object frame (m).
    pub px: f64,
    /// Point of application, object frame (m).
    pub py: f64,
    /// Force, world frame (N).
    pub fx: f64,
    /// Force, world frame (N).
    pub fy: f64,
}

impl State {
    /// `p` (object frame) in the world frame.
    pub fn to_world(&self, px: f64, py: f64) -> (f64, f64) {
        let (c, s) = (self.theta.cos(), self.theta.sin());
        (self.x + c * px - s * py, self.y + s * px + c * py)
    }

    /// World velocity of object-frame point `p`.
    pub fn point_velocity(&self, px: f64, py: f64) -> (f64, f64) {
        let (c, s) = (self.theta.cos(), self.theta.sin());
        let (rx, ry) = (c * px - s * py, s * px + c * py);
        (self.vx - self.w * ry, self.vy + self.w * rx)
    }
}

/// One joint and the share of the object's weight it carries.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Support {
    /// The joint.
    pub joint: Joint,
    /// Fraction of the weight on it (the fractions of an object sum to 1).
    pub load: f64,
}

/// Friction solver iterations per step of [`step`].
pub const ITERATIONS: usize = 12;

/// Advances `s` by `dt` under `wrenches`, resisted by `supports`.
pub fn step(body: &Body, supports: &[Support], s: &mut State, wrenches: &[Wrench], dt: f64) {
    step_with(body, supports, s, wrenches, dt, ITERATIONS);
}

/// [`step`] with a given number of friction solver iterations (one joint
/// converges in a few; several coupled joints need more).
pub fn step_with(body: &Body, supports: &[Support], s: &mut State, wrenches: &[Wrench], dt: f64, iterations: usize) {
    push(body, s, wrenches, dt);
    resist(body, supports, s, dt, iterations);
    // Exact motion under a constant twist: a rotation about the
    // instantaneous centre, so a point held still by friction stays still.
    let a = s.w * dt;
    if a.abs() < 1e-12 {
        s.x += dt * s.vx;
        s.y += dt * s.vy;
    } else {
        let (cx, cy) = (s.x - s.vy / s.w, s.y + s.vx / s.w);
        let (ca, sa) = (a.cos(), a.sin());
        let (dx, dy) = (s.x - cx, s.y - cy);
        s.x = cx + ca * dx - sa * dy;
        s.y = cy + sa * dx + ca * dy;
        // The velocity rotates with the body.
        let (vx, vy) = (s.vx, s.vy);
        s.vx = ca * vx - sa * vy;
        s.vy = sa * vx + ca * vy;
    }
    s.theta += a;
}

/// Applied forces alone: changes the velocity of `s` by the impulse of
/// `wrenches` over `dt`, leaving the pose.
pub fn push(body: &Body, s: &mut State, wrenches: &[Wrench], dt: f64) {
    let (c, sn) = (s.theta.cos(), s.theta.sin());
    let (mut fx, mut fy, mut tau) = (0.0, 0.0, 0.0);
    for w in wrenches {
        let (rx, ry) = (c * w.px - sn * w.py, sn * w.px + c * w.py);
        fx += w.fx;
        fy += w.fy;
        tau += rx * w.fy - ry * w.fx;
    }
    s.vx += dt * fx / body.mass;
    s.vy += dt * fy / body.mass;
    s.w += dt * tau / body.inertia();
}

/// Friction alone: changes the velocity of `s` by the impulses the
/// `supports` exert over `dt` (accumulated and clamped per joint axis, as a
/// contact solver does), leaving the pose. For engines that integrate the
/// pose themselves (the simulator's tables on rapier).
pub fn resist(body: &Body, supports: &[Support], s: &mut State, dt: f64, iterations: usize) {
    let m = body.mass;
    let inertia = body.inertia();
    let (c, sn) = (s.theta.cos(), s.theta.sin());
    let mut acc = vec![[0.0f64; 3]; supports.len()];
    for _ in 0..iterations {
        for (k, sup) in supports.iter().enumerate() {
            let j = &sup.joint;
            let n = sup.load * m * G;
            let (rx, ry) = (c * j.wx - sn * j.wy, sn * j.wx + c * j.wy);
            for (ai, ((ex, ey), mu)) in [((c, sn), j.mu_x), ((-sn, c), j.mu_y)].into_iter().enumerate() {
                let u = (s.vx - s.w * ry) * ex + (s.vy + s.w * rx) * ey;
                let cross = rx * ey - ry * ex;
                let k_eff = 1.0 / m + cross * cross / inertia;
                let limit = mu.max(0.0) * n * dt;
                let old = acc[k][ai];
                let new = (old - u / k_eff).clamp(-limit, limit);
                let d = new - old;
                acc[k][ai] = new;
                s.vx += d * ex / m;
                s.vy += d * ey / m;
                s.w += d * cross / inertia;
            }
            let limit = j.mu_theta.max(0.0) * n * ROT_RADIUS * dt;
            let old = acc[k][2];
            let new = (old - s.w * inertia).clamp(-limit, limit);
            s.w += (new - old) / inertia;
            acc[k][2] = new;
        }
    }
}

/// Integrates from `start` under one wrench set per step; returns the
/// states after each step.
pub fn rollout(body: &Body, supports: &[Support], start: State, wrenches: &[Vec<Wrench>], dt: f64) -> Vec<State> {
    let iterations = if supports.len() == 1 { 4 } else { ITERATIONS };
    let mut s = start;
    wrenches
        .iter()
        .map(|w| {
            step_with(body, supports, &mut s, w, dt, iterations);
            s
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn push(n: usize, f: f64) -> Vec<Vec<Wrench>> {
        vec![
            vec![Wrench {
                px: -0.5,
                py: 0.0,
                fx: f,
                fy: 0.0
            }];
            n
        ]
    }

    #[test]
    fn classes_follow_section_v_b() {
        let j = |x, y, t| Joint {
            wx: 0.0,
            wy: 0.0,
            mu_x: x,
            mu_y: y,
            mu_theta: t,
        };
        assert_eq!(Class::of(&j(1.0, 1.0, 1.0)), Class::Static);
        assert_eq!(Class::of(&j(1.0, 1.0, 0.0)), Class::FixedPoint);
        assert_eq!(Class::of(&j(0.0, 1.0, 0.0)), Class::Anisotropic);
        assert_eq!(Class::of(&j(0.05, 0.05, 0.05)), Class::Unconstrained);
    }

    #[test]
    fn a_free_object_accelerates_as_newton_says_and_a_locked_one_stays() {
        let body = Body {
            half: (0.5, 0.4),
            mass: 30.0,
        };
        let free = [Support {
            joint: Joint {
                wx: 0.0,
                wy: 0.0,
                mu_x: 0.0,
                mu_y: 0.0,
                mu_theta: 0.0,
            },
            load: 1.0,
        }];
        let out = rollout(&body, &free, State::default(), &push(100, 30.0), 0.01);
        // a = 1 m/s^2 for 1 s: v = 1, x = 0.5 (semi-implicit Euler: x is half a step ahead).
        assert!((out[99].vx - 1.0).abs() < 1e-9);
        assert!((out[99].x - 0.505).abs() < 1e-6, "{}", out[99].x);
        let locked = [Support {
            joint: Joint {
                wx: 0.0,
                wy: 0.0,
                mu_x: 2.0,
                mu_y: 2.0,
                mu_theta: 2.0,
            },
            load: 1.0,
        }];
        let out = rollout(&body, &locked, State::default(), &push(100, 300.0), 0.01);
        assert!(out[99].x.abs() < 1e-9 && out[99].w.abs() < 1e-9, "{:?}", out[99]);
    }

    #[test]
    fn a_fixed_point_object_rotates_about_its_joint() {
        let body = Body {
            half: (0.6, 0.4),
            mass: 38.0,
        };
        let j = Joint {
            wx: -0.6,
            wy: 0.4,
            mu_x: 2.0,
            mu_y: 2.0,
            mu_theta: 0.0,
        };
        let sup = [Support { joint: j, load: 1.0 }];
        // Pull the far corner sideways.
        let w = vec![
            vec![Wrench {
                px: 0.6,
                py: -0.4,
                fx: 0.0,
                fy: -80.0
            }];
            200
        ];
        let out = rollout(&body, &sup, State::default(), &w, 0.01);
        let end = out.last().unwrap();
        assert!(end.theta < -0.1, "it turned: {end:?}");
        let (jx, jy) = end.to_world(j.wx, j.wy);
        assert!(
            (jx + 0.6).abs() < 1e-3 && (jy - 0.4).abs() < 1e-3,
            "the joint stayed put: {jx} {jy}"
        );
    }

    #[test]
    fn a_wheeled_object_slides_along_its_free_axis_only() {
        let body = Body {
            half: (0.5, 0.3),
            mass: 25.0,
        };
        let sup = [Support {
            joint: Joint {
                wx: 0.0,
                wy: 0.0,
                mu_x: 0.02,
                mu_y: 1.5,
                mu_theta: 0.02,
            },
            load: 1.0,
        }];
        let w = vec![
            vec![Wrench {
                px: 0.0,
                py: 0.0,
                fx: 40.0,
                fy: 40.0
            }];
            100
        ];
        let end = *rollout(&body, &sup, State::default(), &w, 0.01).last().unwrap();
        assert!(end.x > 0.5 && end.y.abs() < 1e-6, "{end:?}");
    }
}
