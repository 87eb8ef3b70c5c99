//! What the robot believes about one movable object: its model, the spread
//! the Monte Carlo samples are drawn from, and the evidence that asks for
//! another try ([`Belief::probe`]).

use std::f64::consts::TAU;

use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::model::{Class, Joint};

/// What the robot believes about one movable object.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Belief {
    /// The object's name.
    pub name: String,
    /// Half extents of its footprint (m).
    pub half: (f64, f64),
    /// Mass (kg).
    pub mass: f64,
    /// The constraint `J_w`.
    pub joint: Joint,
    /// Standard deviation of `(mass, wx, wy, mu_x, mu_y, mu_theta)`; the
    /// Monte Carlo samples are drawn from it.
    pub spread: [f64; 6],
    /// How many model updates it has had (0: the prior).
    pub updates: u32,
    /// Per object-frame axis (x, y): 0 when untried (or the object moved),
    /// 1 when a manipulation along it met resistance and the object did
    /// not move at all, 2 when it held against a probe too (the forces of
    /// a heavy object). A static belief resting on such evidence is tried
    /// again before the way is called blocked ([`Belief::probe`]).
    #[serde(default)]
    pub held: [u8; 2],
    /// Whether it was probed as turning about its fitted joint (see
    /// [`Belief::probe`]).
    #[serde(default)]
    pub turned: bool,
    /// Staged manipulations planned for it in a row (see [`Plan::staged`](super::Plan::staged));
    /// after [`MAX_STAGES`] the search offers no more.
    #[serde(default)]
    pub stages: u32,
}

/// Staged manipulations planned for one object in a row before the search
/// stops offering them: each must take the object at least
/// [`Search::min_progress`](super::Search::min_progress) of the rest of its way to an opening, and this
/// bounds a run whose object does not follow its model.
pub const MAX_STAGES: u32 = 6;

/// The "axis" [`Belief::probe`] returns for a turn about the fitted joint
/// (0 and 1 are the object's x and y).
pub const TURN: usize = 2;

impl Belief {
    /// The prior of an unknown table: unconstrained (rolling casters at
    /// the centre), mass 35 +- 8 kg.
    pub fn prior(name: &str, half: (f64, f64)) -> Self {
        Self {
            name: name.to_string(),
            half,
            mass: 35.0,
            joint: Joint {
                wx: 0.0,
                wy: 0.0,
                mu_x: 0.03,
                mu_y: 0.03,
                mu_theta: 0.0,
            },
            spread: [8.0, 0.05, 0.05, 0.01, 0.01, 0.0],
            updates: 0,
            held: [0; 2],
            turned: false,
            stages: 0,
        }
    }

    /// A static belief worth one more try, with the heaviest plausible
    /// mass (`heavy`) so the try expects (and is allowed) a heavy object's
    /// forces:
    ///
    /// - resting on the object not moving at all under a manipulation
    ///   (`held`): rolling along an axis not yet tried, or else along one
    ///   that held only against the forces of a light object (axis 0: x,
    ///   1: y);
    /// - fitted to an object that did move, a little, about a joint near
    ///   its edge (a wheel's place; the fit put the rotational friction
    ///   over the threshold from a turn too short to tell, or the turn was
    ///   too small to fit at all and only placed the point): turning about
    ///   that joint, once ([`TURN`]), before any axis.
    ///
    /// Returns the axis and the belief; `None` when the belief is not
    /// static or has had every try.
    pub fn probe(&self, heavy: f64) -> Option<(usize, Self)> {
        if self.class() != Class::Static {
            return None;
        }
        let held = self.joint.mu_x.max(self.joint.mu_y).max(1.5 * crate::model::THRESHOLD);
        let mut b = self.clone();
        b.mass = heavy;
        b.spread = [0.0; 6];
        let (wx, wy) = (self.joint.wx / self.half.0, self.joint.wy / self.half.1);
        if !self.turned && wx.hypot(wy) >= 0.5 {
            b.joint = Joint {
                mu_x: held,
                mu_y: held,
                mu_theta: 0.5 * crate::model::THRESHOLD,
                ..self.joint
            };
            return Some((TURN, b));
        }
        if self.held == [0, 0] {
            return None;
        }
        let axis = (0..2)
            .find(|&k| self.held[k] == 0)
            .or_else(|| (0..2).find(|&k| self.held[k] == 1))?;
        let free = 0.03;
        let (mu_x, mu_y) = if axis == 0 { (free, held) } else { (held, free) };
        b.joint = Joint {
            wx: 0.0,
            wy: 0.0,
            mu_x,
            mu_y,
            mu_theta: self.joint.mu_theta,
        };
        Some((axis, b))
    }

    /// Its model class.
    pub fn class(&self) -> Class {
        Class::of(&self.joint)
    }

    /// `n` model samples: the mean first, then draws from the spread
    /// (clipped to physical values).
    pub fn samples(&self, n: usize, rng: &mut ChaCha8Rng) -> Vec<(f64, Joint)> {
        let mut out = vec![(self.mass, self.joint)];
        let mut g = || {
            // Box-Muller.
            let (u, v): (f64, f64) = (rng.random_range(1e-12..1.0), rng.random_range(0.0..1.0));
            (-2.0 * u.ln()).sqrt() * (TAU * v).cos()
        };
        let sd = |x: f64| if x.is_finite() { x } else { 0.0 };
        while out.len() < n {
            let s = self.spread.map(sd);
            let j = self.joint;
            out.push((
                (self.mass + s[0] * g()).clamp(5.0, 150.0),
                Joint {
                    wx: (j.wx + s[1] * g()).clamp(-self.half.0, self.half.0),
                    wy: (j.wy + s[2] * g()).clamp(-self.half.1, self.half.1),
                    mu_x: (j.mu_x + s[3] * g()).max(0.0),
                    mu_y: (j.mu_y + s[4] * g()).max(0.0),
                    mu_theta: (j.mu_theta + s[5] * g()).max(0.0),
                },
            ));
        }
        out.truncate(n);
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_static_fit_about_an_edge_joint_is_probed_turning_once() {
        let mut b = Belief::prior("t", (0.35, 0.7));
        b.joint = Joint {
            wx: -0.3,
            wy: -0.6,
            mu_x: 4.0,
            mu_y: 0.45,
            mu_theta: 0.36,
        };
        assert_eq!(b.class(), Class::Static);
        let (axis, p) = b.probe(70.0).expect("a turning probe");
        assert_eq!(axis, TURN);
        assert_eq!(p.class(), Class::FixedPoint);
        assert_eq!((p.joint.wx, p.joint.wy, p.mass), (-0.3, -0.6, 70.0));
        b.turned = true;
        assert!(b.probe(70.0).is_none(), "once");
        // About the centre: nothing to turn about.
        b.turned = false;
        b.joint.wx = 0.05;
        b.joint.wy = 0.1;
        assert!(b.probe(70.0).is_none());
        // It did not move at all: the axes are tried, x first.
        b.held = [0, 1];
        assert_eq!(b.probe(70.0).map(|(a, _)| a), Some(0));
    }
}
