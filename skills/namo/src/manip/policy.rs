//! The model-dependent manipulation policy of Section V-B (eq. 4): the
//! grasp angles and object twists worth trying per model class, and the
//! kind a person would name a manipulation by.

use std::f64::consts::{FRAC_PI_2, PI, TAU};

use serde::{Deserialize, Serialize};

use super::{Belief, Grasp, wrap};
use crate::model::Class;

/// The kind of a manipulation, as a person would name it: relative to the
/// face the robot holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Kind {
    /// The held face moves into the object's side: away from the robot.
    Push,
    /// The held face comes towards the robot.
    Pull,
    /// Sideways along the held face.
    Slide,
    /// A rotation (about the centre or the constraint).
    Rotate,
}

impl Kind {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Self::Push => "push",
            Self::Pull => "pull",
            Self::Slide => "slide",
            Self::Rotate => "rotate",
        }
    }
}

/// A candidate manipulation: a grasp and a constant object twist.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Proposal {
    /// The grasp.
    pub grasp: Grasp,
    /// Desired object twist `(vx, vy, w)` at the centre, object frame.
    pub twist: [f64; 3],
    /// What it is.
    pub kind: Kind,
}

/// The model-dependent manipulation policy of Section V-B: the grasp
/// angles and object twists worth trying for a belief.
///
/// - static: none;
/// - unconstrained: the six axis directions `+-vx, +-vy, +-w`, with grasps
///   on every face;
/// - anisotropic: along the free axis and rotation about the joint, grasps
///   on every face;
/// - fixed point: rotation about the anchor only, with the grasp angles of
///   footnote 6 (`+-atan2(sqrt(3)/2, w / 2h)` about the long axis, at the
///   end away from the anchor).
pub fn policy(b: &Belief, speeds: &[f64]) -> (Vec<f64>, Vec<[f64; 3]>) {
    let j = b.joint;
    let r_max = |wx: f64, wy: f64| {
        // Farthest corner from the rotation point.
        [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)]
            .iter()
            .map(|(sx, sy)| (sx * b.half.0 - wx).hypot(sy * b.half.1 - wy))
            .fold(0.0, f64::max)
    };
    let about = |wx: f64, wy: f64, w: f64| [w * wy, -w * wx, w];
    let all_faces: Vec<f64> = (0..16).map(|k| f64::from(k) * TAU / 16.0).collect();
    let mut twists = Vec::new();
    let angles;
    match b.class() {
        Class::Static => return (Vec::new(), Vec::new()),
        Class::Unconstrained => {
            angles = all_faces;
            for &v in speeds {
                let w = v / r_max(0.0, 0.0);
                for t in [
                    [v, 0.0, 0.0],
                    [-v, 0.0, 0.0],
                    [0.0, v, 0.0],
                    [0.0, -v, 0.0],
                    [0.0, 0.0, w],
                    [0.0, 0.0, -w],
                ] {
                    twists.push(t);
                }
            }
        }
        Class::Anisotropic => {
            angles = all_faces;
            let free_x = j.mu_x <= j.mu_y;
            for &v in speeds {
                let w = v / r_max(j.wx, j.wy);
                if free_x {
                    twists.extend([[v, 0.0, 0.0], [-v, 0.0, 0.0]]);
                } else {
                    twists.extend([[0.0, v, 0.0], [0.0, -v, 0.0]]);
                }
                twists.extend([about(j.wx, j.wy, w), about(j.wx, j.wy, -w)]);
            }
        }
        Class::FixedPoint => {
            angles = pivot_grasp_angles(b.half, (j.wx, j.wy));
            for &v in speeds {
                let w = v / r_max(j.wx, j.wy);
                twists.extend([about(j.wx, j.wy, w), about(j.wx, j.wy, -w)]);
            }
        }
    }
    (angles, twists)
}

/// Grasp angles for turning an object of `half` about `anchor` (object
/// frame), wherever the anchor lies: footnote 6's pair, generalised (on the
/// long axis, the side away from the anchor; `+-atan2(sqrt(3)/2, w / 2h)`
/// with `w`, `h` the long and short extents), and on every face the point
/// farthest from the anchor, provided its lever is at least half the
/// farthest corner's (a grasp near the anchor cannot turn the object). The
/// search keeps the grasps the robot can reach and the turning direction
/// the walls allow; which one is best is the reward's to say.
pub fn pivot_grasp_angles(half: (f64, f64), anchor: (f64, f64)) -> Vec<f64> {
    let (wx, wy) = anchor;
    let (long_x, (w, h)) = if half.0 >= half.1 {
        (true, (2.0 * half.0, 2.0 * half.1))
    } else {
        (false, (2.0 * half.1, 2.0 * half.0))
    };
    let a = (3.0_f64.sqrt() / 2.0).atan2(w / (2.0 * h));
    let away = if long_x {
        if wx > 0.0 { PI } else { 0.0 }
    } else if wy > 0.0 {
        -FRAC_PI_2
    } else {
        FRAC_PI_2
    };
    let mut angles = vec![away + a, away - a];
    let lever = |p: (f64, f64)| (p.0 - wx).hypot(p.1 - wy);
    let r_max = [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)]
        .iter()
        .map(|(sx, sy)| lever((sx * half.0, sy * half.1)))
        .fold(0.0, f64::max);
    // Each face's far end from the anchor: the face's corner farther from
    // it, as an angle from the centre (the grasp is clamped onto the face
    // so both grippers fit).
    for (n, t, face, len) in [
        ((1.0, 0.0), (0.0, 1.0), half.0, half.1),
        ((-1.0, 0.0), (0.0, 1.0), half.0, half.1),
        ((0.0, 1.0), (1.0, 0.0), half.1, half.0),
        ((0.0, -1.0), (1.0, 0.0), half.1, half.0),
    ] {
        let ends = [1.0, -1.0].map(|s: f64| (n.0 * face + s * len * t.0 * 0.999, n.1 * face + s * len * t.1 * 0.999));
        let far = if lever(ends[0]) >= lever(ends[1]) {
            ends[0]
        } else {
            ends[1]
        };
        if lever(far) >= 0.5 * r_max {
            let ang = far.1.atan2(far.0);
            if angles.iter().all(|x| wrap(x - ang).abs() > 1e-6) {
                angles.push(ang);
            }
        }
    }
    angles
}

/// Kind of twist `t` for a grasp whose face has outward normal `n`.
pub fn kind_of(t: [f64; 3], n: (f64, f64), at: (f64, f64)) -> Kind {
    if t[2].abs() > 1e-9 {
        return Kind::Rotate;
    }
    // Velocity of the grasp point.
    let (vx, vy) = (t[0] - t[2] * at.1, t[1] + t[2] * at.0);
    let along_n = vx * n.0 + vy * n.1;
    let across = (vx * n.1 - vy * n.0).abs();
    if across > along_n.abs() {
        Kind::Slide
    } else if along_n > 0.0 {
        Kind::Pull
    } else {
        Kind::Push
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::manip::boundary;
    use crate::manip::fixtures::exp1_pivot;

    #[test]
    fn the_policy_follows_the_model_class() {
        let mut b = Belief::prior("t", (0.35, 0.7));
        let (a, t) = policy(&b, &[0.2]);
        assert_eq!((a.len(), t.len()), (16, 6));
        b.joint = exp1_pivot();
        let (a, t) = policy(&b, &[0.2]);
        assert_eq!(t.len(), 2);
        // Rotation about the anchor: the anchor's velocity is zero.
        for tw in t {
            let (vx, vy) = (tw[0] - tw[2] * 0.63, tw[1] + tw[2] * -0.315);
            assert!(vx.abs() < 1e-12 && vy.abs() < 1e-12);
        }
        // Footnote 6's pair about -y (away from the anchor at +y): both on
        // the long faces near the south end; then each face's far end.
        for &ang in &a[..2] {
            let (p, n) = boundary(b.half, ang);
            assert!(n.1 == 0.0 && (p.1 + 0.404).abs() < 1e-3, "{p:?} {n:?}");
        }
        let far: Vec<_> = a[2..].iter().map(|&ang| boundary(b.half, ang)).collect();
        assert!(
            far.iter().all(|(p, _)| (p.0 + 0.315).hypot(p.1 - 0.63) > 0.7),
            "{far:?}"
        );
        assert!(
            far.iter().any(|(_, n)| *n == (0.0, -1.0)),
            "the far short face: {far:?}"
        );
        b.joint.mu_theta = 2.5;
        assert!(policy(&b, &[0.2]).1.is_empty(), "static: no manipulation");
    }

    #[test]
    fn pivot_grasps_lie_away_from_the_anchor_at_every_corner() {
        let half = (0.35, 0.7);
        for (sx, sy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
            let anchor = (0.9 * sx * half.0, 0.9 * sy * half.1);
            let angles = pivot_grasp_angles(half, anchor);
            assert!(angles.len() >= 4, "{anchor:?}: {angles:?}");
            for ang in angles {
                let (p, _) = boundary(half, ang);
                // Every grasp is on the half of the table away from the
                // anchor along the long axis.
                assert!(p.1 * sy < 0.0, "{anchor:?}: grasp at {p:?}");
            }
        }
        // A pivot at the centre: grasps on all four faces.
        let faces: Vec<_> = pivot_grasp_angles(half, (0.0, 0.0))
            .into_iter()
            .map(|a| boundary(half, a).1)
            .collect();
        for n in [(1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)] {
            assert!(faces.contains(&n), "{n:?} missing from {faces:?}");
        }
    }

    #[test]
    fn kinds_are_named_from_the_held_face() {
        let n = (-1.0, 0.0); // west face held
        assert_eq!(kind_of([0.2, 0.0, 0.0], n, (-0.45, 0.0)), Kind::Push);
        assert_eq!(kind_of([-0.2, 0.0, 0.0], n, (-0.45, 0.0)), Kind::Pull);
        assert_eq!(kind_of([0.0, 0.2, 0.0], n, (-0.45, 0.0)), Kind::Slide);
        assert_eq!(kind_of([0.0, 0.0, 0.3], n, (-0.45, 0.0)), Kind::Rotate);
        assert_eq!(kind_of([0.126, 0.063, -0.2], n, (-0.35, -0.4)), Kind::Rotate);
    }
}
