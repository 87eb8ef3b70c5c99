//! The whole-body controller of Section IV-A.
//!
//! Frames: the robot base `b` (x forward), the object `o`, and the left and
//! right grippers `lg`, `rg`, whose poses are kept in the base frame (the
//! arms are Cartesian controllers defined in the robot frame). While
//! grasped, both grippers are rigidly attached to the object at its grasp
//! points.
//!
//! - [`WholeBody::jacobian`]: the 3x9 body Jacobian of eq. (1): three 3x3
//!   velocity transformations (base, left, right) to the object frame,
//!   stacked.
//! - [`WholeBody::controllable`]: without the base-y column (a
//!   differential drive cannot move sideways), and eq. (2): `r_v = J+ o_v`.
//! - [`WholeBody::step`]: the three-step scheme: integrate the desired
//!   object twist to an ideal object waypoint; integrate the base share to a
//!   desired base waypoint and (with steering) reach it with a
//!   non-holonomic steering controller; the arms take the residual between
//!   the object waypoint and where the new base leaves the grippers.
//!
//! On eq. (1) as printed: its bottom row carries `P_y, -P_x, 1`, which is
//! the transpose of the 2-D velocity transformation; the matrix here is the
//! transformation itself (`v_o = R v_a + w (P_y, -P_x)`, `w_o = w_a`), which
//! is what maps frame velocities to object velocities.

use nalgebra::{DMatrix, Matrix3, SMatrix};
use serde::{Deserialize, Serialize};

/// A planar pose.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Pose {
    /// x (m).
    pub x: f64,
    /// y (m).
    pub y: f64,
    /// Heading (rad).
    pub theta: f64,
}

impl Pose {
    /// A pose.
    pub fn new(x: f64, y: f64, theta: f64) -> Self {
        Self { x, y, theta }
    }

    /// `self * other` (other expressed in self's frame).
    pub fn compose(&self, o: &Pose) -> Pose {
        let (c, s) = (self.theta.cos(), self.theta.sin());
        Pose::new(
            self.x + c * o.x - s * o.y,
            self.y + s * o.x + c * o.y,
            self.theta + o.theta,
        )
    }

    /// The inverse transform.
    pub fn inverse(&self) -> Pose {
        let (c, s) = (self.theta.cos(), self.theta.sin());
        Pose::new(-(c * self.x + s * self.y), s * self.x - c * self.y, -self.theta)
    }

    /// Moves by body twist `(vx, vy, w)` for `dt`.
    pub fn integrate(&self, t: [f64; 3], dt: f64) -> Pose {
        self.compose(&Pose::new(t[0] * dt, t[1] * dt, t[2] * dt))
    }
}

/// Where each gripper may be, in the base frame (the left one at `y > 0`,
/// the right one mirrored).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Workspace {
    /// Reach forward (m): `x` within this range.
    pub x: (f64, f64),
    /// Lateral offset of the left gripper (m); the right one is mirrored.
    pub y: (f64, f64),
}

impl Workspace {
    /// The robot of the paper's experiments, roughly: grippers 0.3-0.8 m
    /// ahead and 0.05-0.55 m to the side.
    pub const DEFAULT: Workspace = Workspace {
        x: (0.3, 0.8),
        y: (0.05, 0.55),
    };

    /// True when `p` (base frame) is inside, for the left (`left`) or right
    /// gripper.
    pub fn contains(&self, p: (f64, f64), left: bool) -> bool {
        let y = if left { p.1 } else { -p.1 };
        p.0 >= self.x.0 && p.0 <= self.x.1 && y >= self.y.0 && y <= self.y.1
    }

    /// The middle of the workspace for a gripper.
    pub fn centre(&self, left: bool) -> (f64, f64) {
        let y = 0.5 * (self.y.0 + self.y.1);
        (0.5 * (self.x.0 + self.x.1), if left { y } else { -y })
    }
}

/// Settings of the controller.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Config {
    /// Use the steering step (Fig. 2(b), 3(b)); without it, the base
    /// executes its share of the pseudo-inverse only (Fig. 2(a), 3(a)).
    pub steering: bool,
    /// Base speed limit (m/s).
    pub max_v: f64,
    /// Base yaw-rate limit (rad/s).
    pub max_w: f64,
    /// Gripper workspace.
    pub workspace: Workspace,
    /// Steering gains: position of the workspace centre (1/s), relative
    /// heading (1/s), weight of the heading wish against position.
    pub gains: (f64, f64, f64),
}

impl Default for Config {
    fn default() -> Self {
        Self {
            steering: true,
            max_v: 0.8,
            max_w: 1.5,
            workspace: Workspace::DEFAULT,
            gains: (4.0, 2.0, 0.5),
        }
    }
}

/// One control period's output.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Command {
    /// Base forward speed (m/s).
    pub v: f64,
    /// Base yaw rate (rad/s).
    pub w: f64,
    /// Left gripper twist in the base frame `(vx, vy, w)`.
    pub left: [f64; 3],
    /// Right gripper twist in the base frame.
    pub right: [f64; 3],
}

/// The robot-object system while grasped.
#[derive(Debug, Clone)]
pub struct WholeBody {
    /// Base pose (world).
    pub base: Pose,
    /// Object pose (world).
    pub object: Pose,
    /// Grasp frames of the left and right gripper in the object frame.
    pub grasp: [Pose; 2],
    /// Settings.
    pub config: Config,
    /// Heading of the grippers relative to the base at the grasp.
    nominal_theta: f64,
}

/// The 3x3 transformation of a twist of frame `a` (in `a`) to the object
/// frame, `a` sitting at `p` (in the object frame).
fn transform(p: &Pose) -> Matrix3<f64> {
    let (c, s) = (p.theta.cos(), p.theta.sin());
    Matrix3::new(c, -s, p.y, s, c, -p.x, 0.0, 0.0, 1.0)
}

impl WholeBody {
    /// A grasp: the grippers at `grasp` on `object`, the base at `base`.
    pub fn new(base: Pose, object: Pose, grasp: [Pose; 2], config: Config) -> Self {
        let mut wb = Self {
            base,
            object,
            grasp,
            config,
            nominal_theta: 0.0,
        };
        wb.nominal_theta = wb.grippers()[0].theta;
        wb
    }

    /// Gripper poses in the base frame.
    pub fn grippers(&self) -> [Pose; 2] {
        let inv = self.base.inverse();
        self.grasp.map(|g| inv.compose(&self.object.compose(&g)))
    }

    /// Eq. (1): maps `[base (vx, vy, w), left (vx, vy, w), right (vx, vy,
    /// w)]`, each in its own frame, to the object twist in the object frame.
    pub fn jacobian(&self) -> SMatrix<f64, 3, 9> {
        let inv_o = self.object.inverse();
        let base_in_o = inv_o.compose(&self.base);
        let mut j = SMatrix::<f64, 3, 9>::zeros();
        j.fixed_view_mut::<3, 3>(0, 0).copy_from(&transform(&base_in_o));
        for (k, g) in self.grasp.iter().enumerate() {
            j.fixed_view_mut::<3, 3>(0, 3 + 3 * k).copy_from(&transform(g));
        }
        j
    }

    /// The controllable Jacobian: eq. (1) without the base-y column.
    pub fn controllable(&self) -> SMatrix<f64, 3, 8> {
        let j = self.jacobian();
        let mut c = SMatrix::<f64, 3, 8>::zeros();
        c.set_column(0, &j.column(0));
        for k in 2..9 {
            c.set_column(k - 1, &j.column(k));
        }
        c
    }

    /// Eq. (2): `r_v = J+ o_v`, the minimum-norm split of a desired object
    /// twist (object frame) into `[base v, base w, left (3), right (3)]`.
    pub fn split(&self, ov: [f64; 3]) -> [f64; 8] {
        let jc = DMatrix::from_column_slice(3, 8, self.controllable().as_slice());
        let pinv = jc.pseudo_inverse(1e-9).unwrap_or_else(|_| DMatrix::zeros(8, 3));
        let r = pinv * DMatrix::from_column_slice(3, 1, &ov);
        let mut out = [0.0; 8];
        out.copy_from_slice(r.as_slice());
        out
    }

    /// One control period: moves the base and the grippers so that the
    /// object follows `ov` (object frame), and returns the command. The
    /// object pose is advanced to the ideal waypoint (a rigidly grasped,
    /// freely moving object; a physics model can overwrite `object`).
    pub fn step(&mut self, ov: [f64; 3], dt: f64) -> Command {
        let cfg = self.config;
        // 1) The ideal object waypoint.
        let object_next = self.object.integrate(ov, dt);
        // 2) The base share, and its waypoint.
        let share = self.split(ov);
        let (mut v, mut w) = (share[0], share[1]);
        if cfg.steering {
            // Steering: the base keeps the grasp midpoint M at the middle of
            // the workspace, a point P a distance L ahead of its axle. P is
            // controllable for a differential drive (feedback linearisation:
            // P's velocity is an invertible function of v, w), so the base
            // tracks M's motion exactly and only the grippers' relative
            // heading floats; a weighted least-squares term keeps that near
            // its value at the grasp. This is the base steering controller
            // of IV-A: it turns the base instead of asking the arms for
            // lateral motion.
            let (cl, cr) = (cfg.workspace.centre(true), cfg.workspace.centre(false));
            let (lx, ly) = (0.5 * (cl.0 + cr.0), 0.5 * (cl.1 + cr.1));
            let mid = |o: &Pose| {
                let g = [o.compose(&self.grasp[0]), o.compose(&self.grasp[1])];
                (0.5 * (g[0].x + g[1].x), 0.5 * (g[0].y + g[1].y), g[0].theta)
            };
            let (mx, my, mth) = mid(&object_next);
            let (c, s) = (self.base.theta.cos(), self.base.theta.sin());
            let (px, py) = (self.base.x + c * lx - s * ly, self.base.y + s * lx + c * ly);
            let (kp, kh, lambda) = cfg.gains;
            // Desired velocity of P (feed-forward of M plus position error).
            let (m0x, m0y, _) = mid(&self.object);
            let (dvx, dvy) = ((mx - m0x) / dt + kp * (mx - px), (my - m0y) / dt + kp * (my - py));
            // P's velocity = A [v, w]:  A = [[c, -(s lx + c ly)], [s, c lx - s ly]].
            let a = nalgebra::Matrix2::new(c, -(s * lx + c * ly), s, c * lx - s * ly);
            // Heading wish: keep the grippers' relative heading.
            let rel = wrap(mth - self.base.theta - self.nominal_theta);
            let w_h = kh * rel + (mth - mid(&self.object).2) / dt;
            // min |A u - d|^2 + lambda (w - w_h)^2
            let mut ata = a.transpose() * a;
            ata[(1, 1)] += lambda;
            let atb = a.transpose() * nalgebra::Vector2::new(dvx, dvy) + nalgebra::Vector2::new(0.0, lambda * w_h);
            if let Some(u) = ata.try_inverse().map(|inv| inv * atb) {
                v = u[0];
                w = u[1];
            }
        }
        v = v.clamp(-cfg.max_v, cfg.max_v);
        w = w.clamp(-cfg.max_w, cfg.max_w);
        let before = self.grippers();
        self.base = self.base.integrate([v, 0.0, w], dt);
        // 3) The arms take the residual: the grippers go where the object
        // waypoint puts the grasp frames, seen from the new base.
        self.object = object_next;
        let after = self.grippers();
        let twist = |a: &Pose, b: &Pose| [(b.x - a.x) / dt, (b.y - a.y) / dt, wrap(b.theta - a.theta) / dt];
        Command {
            v,
            w,
            left: twist(&before[0], &after[0]),
            right: twist(&before[1], &after[1]),
        }
    }

    /// True when both grippers are inside their workspace.
    pub fn in_workspace(&self) -> bool {
        let g = self.grippers();
        self.config.workspace.contains((g[0].x, g[0].y), true)
            && self.config.workspace.contains((g[1].x, g[1].y), false)
    }
}

fn wrap(a: f64) -> f64 {
    (a + std::f64::consts::PI).rem_euclid(std::f64::consts::TAU) - std::f64::consts::PI
}

/// The two trajectories of Fig. 2 and Fig. 3, for reproduction and tests.
pub mod scenarios {
    use super::*;

    /// Fig. 2: pushing a cart (0.6 x 0.5 m) by its rear handle, driving
    /// forward while curving left then right.
    pub fn cart_push(steering: bool) -> (WholeBody, Vec<[f64; 3]>) {
        held(steering, 0.3, |t| {
            [0.4, 0.08 * (t * 0.8).sin(), -0.25 * ((t - 4.0) / 0.5).tanh()]
        })
    }

    /// Fig. 3: pulling a table (1.2 x 0.8 m) by its near long face, backing
    /// up while sliding it sideways and turning it.
    pub fn table_pull(steering: bool) -> (WholeBody, Vec<[f64; 3]>) {
        held(steering, 0.4, |t| {
            [-0.25, 0.07, 0.025 - 0.125 * ((t - 4.0) / 0.5).tanh()]
        })
    }

    /// An object `depth` deep (half, along x) grasped on its near face at the
    /// middle of the grippers' workspace, and 8 s of `twist(t)` at 50 Hz.
    fn held(steering: bool, depth: f64, twist: impl Fn(f64) -> [f64; 3]) -> (WholeBody, Vec<[f64; 3]>) {
        let config = Config {
            steering,
            ..Config::default()
        };
        let (cl, cr) = (config.workspace.centre(true), config.workspace.centre(false));
        let object = Pose::new(cl.0 + depth, 0.0, 0.0);
        let grasp = [Pose::new(-depth, cl.1, 0.0), Pose::new(-depth, cr.1, 0.0)];
        let plan = (0..400).map(|i| twist(i as f64 * 0.02)).collect();
        (WholeBody::new(Pose::default(), object, grasp, config), plan)
    }

    /// Runs a plan; returns the gripper positions (base frame) per period.
    pub fn run(mut wb: WholeBody, plan: &[[f64; 3]], dt: f64) -> Vec<[Pose; 2]> {
        let mut out = vec![wb.grippers()];
        for ov in plan {
            wb.step(*ov, dt);
            out.push(wb.grippers());
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::scenarios::*;
    use super::*;

    #[test]
    fn the_jacobian_maps_a_rigid_motion_to_the_object_twist() {
        let (wb, _) = cart_push(true);
        // The base moving forward at 1 m/s with the grippers still (relative
        // to the base) moves the object forward at 1 m/s.
        let j = wb.jacobian();
        let q = SMatrix::<f64, 9, 1>::from_column_slice(&[1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let ov = j * q;
        assert!(
            (ov[0] - 1.0).abs() < 1e-12 && ov[1].abs() < 1e-12 && ov[2].abs() < 1e-12,
            "{ov}"
        );
        // The split reproduces the requested twist.
        let want = [0.3, 0.1, 0.2];
        let r = wb.split(want);
        let jc = wb.controllable();
        let got = jc * SMatrix::<f64, 8, 1>::from_column_slice(&r);
        for k in 0..3 {
            assert!((got[k] - want[k]).abs() < 1e-9, "{got}");
        }
    }

    #[test]
    fn steering_keeps_the_grippers_in_their_workspace_and_without_it_they_leave() {
        for scenario in [cart_push as fn(bool) -> (WholeBody, Vec<[f64; 3]>), table_pull] {
            let (wb, plan) = scenario(true);
            let ws = wb.config.workspace;
            let with = run(wb, &plan, 0.02);
            assert!(
                with.iter()
                    .all(|g| ws.contains((g[0].x, g[0].y), true) && ws.contains((g[1].x, g[1].y), false))
            );
            let (wb, plan) = scenario(false);
            let without = run(wb, &plan, 0.02);
            assert!(
                without
                    .iter()
                    .any(|g| !ws.contains((g[0].x, g[0].y), true) || !ws.contains((g[1].x, g[1].y), false))
            );
        }
    }
}
