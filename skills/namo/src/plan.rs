//! A manipulation rolled out in the belief world: the whole-body controller
//! ([`crate::control`]) drives the grippers, which hold the object through
//! the same capped impedance grasp as the robot's arms, and the object moves
//! by the belief physics ([`crate::model`]). The wrist forces it predicts
//! are saved with the plan (the paper's efference copy), so execution can
//! compare them with what the wrists measure.

use serde::{Deserialize, Serialize};

use crate::control::{Config, Pose, WholeBody};
use crate::model::{Body, Joint, State, Support, Wrench, step_with};

/// Grasp stiffness (N/m) and damping (N s/m), as the simulator's arms.
pub const GRASP_K: f64 = 3000.0;
/// See [`GRASP_K`].
pub const GRASP_D: f64 = 300.0;

/// The force (world frame, N) an impedance-controlled gripper at `target`,
/// moving at `target_vel`, exerts on grasp point `point` (object frame) of
/// an object in state `s`: a spring-damper pulling the point towards the
/// gripper, capped at `max`. The simulator's arms and the planner's
/// rollouts both use it, so predicted and measured wrist forces agree.
pub fn grasp_force(target: (f64, f64), target_vel: (f64, f64), s: &State, point: (f64, f64), max: f64) -> (f64, f64) {
    let (ax, ay) = s.to_world(point.0, point.1);
    let (vx, vy) = s.point_velocity(point.0, point.1);
    let (mut fx, mut fy) = (
        GRASP_K * (target.0 - ax) + GRASP_D * (target_vel.0 - vx),
        GRASP_K * (target.1 - ay) + GRASP_D * (target_vel.1 - vy),
    );
    let n = fx.hypot(fy);
    if n > max {
        fx *= max / n;
        fy *= max / n;
    }
    (fx, fy)
}

/// A manipulation to roll out.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Manipulation {
    /// The object.
    pub body: Body,
    /// The belief about its constraint.
    pub joint: Joint,
    /// Object pose at the start (world).
    pub object: Pose,
    /// Base pose at the start (world).
    pub base: Pose,
    /// Grasp points of the left and right gripper (object frame).
    pub grasp: [(f64, f64); 2],
    /// Desired object twists (object frame), one per period.
    pub plan: Vec<[f64; 3]>,
    /// Control period (s).
    pub dt: f64,
    /// Force cap of each gripper (N).
    pub max_force: f64,
    /// Controller settings.
    pub config: Config,
}

/// What a rollout predicts.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub struct Rollout {
    /// Object poses, one per period plus the start.
    pub object: Vec<Pose>,
    /// Base poses.
    pub base: Vec<Pose>,
    /// Gripper poses in the base frame.
    pub grippers: Vec<[Pose; 2]>,
    /// Expected wrist forces `(fx, fy)` in the object frame, left and
    /// right, one per period.
    pub wrist: Vec<[(f64, f64); 2]>,
    /// Largest expected force on one wrist (N).
    pub max_wrist: f64,
    /// The first period after which the grippers were out of their
    /// workspace, if any.
    pub workspace_until: Option<usize>,
    /// Time, total force and total torque applied (s, N s, N m s): the
    /// quantities of eq. (3).
    pub totals: (f64, f64, f64),
}

impl Rollout {
    /// True when the grippers stayed in their workspace throughout.
    pub fn in_workspace(&self) -> bool {
        self.workspace_until.is_none()
    }
}

/// Rolls `m` out.
pub fn rollout(m: &Manipulation) -> Rollout {
    let grasp = m.grasp.map(|(x, y)| Pose::new(x, y, 0.0));
    let mut wb = WholeBody::new(m.base, m.object, grasp, m.config);
    let supports = [Support {
        joint: m.joint,
        load: 1.0,
    }];
    let mut s = State {
        x: m.object.x,
        y: m.object.y,
        theta: m.object.theta,
        ..State::default()
    };
    let sub = 4;
    let h = m.dt / f64::from(sub);
    let mut out = Rollout::default();
    out.object.push(m.object);
    out.base.push(m.base);
    out.grippers.push(wb.grippers());
    let mut targets_prev: Option<[(f64, f64); 2]> = None;
    for ov in &m.plan {
        wb.step(*ov, m.dt);
        // Where the controller wants the grasp points (world).
        let targets = [0, 1].map(|i| {
            let g = wb.object.compose(&grasp[i]);
            (g.x, g.y)
        });
        let before = targets_prev.unwrap_or(targets);
        let mut mean = [(0.0, 0.0); 2];
        for k in 0..sub {
            let a = f64::from(k + 1) / f64::from(sub);
            let wrenches: Vec<Wrench> = (0..2)
                .map(|i| {
                    let (tx, ty) = (
                        before[i].0 + a * (targets[i].0 - before[i].0),
                        before[i].1 + a * (targets[i].1 - before[i].1),
                    );
                    let (tvx, tvy) = ((targets[i].0 - before[i].0) / m.dt, (targets[i].1 - before[i].1) / m.dt);
                    let (px, py) = m.grasp[i];
                    let (fx, fy) = grasp_force((tx, ty), (tvx, tvy), &s, (px, py), m.max_force);
                    Wrench { px, py, fx, fy }
                })
                .collect();
            let (c, sn) = (s.theta.cos(), s.theta.sin());
            for (i, w) in wrenches.iter().enumerate() {
                mean[i].0 += (c * w.fx + sn * w.fy) / f64::from(sub);
                mean[i].1 += (-sn * w.fx + c * w.fy) / f64::from(sub);
            }
            step_with(&m.body, &supports, &mut s, &wrenches, h, 6);
        }
        targets_prev = Some(targets);
        // The controller's object is where the grippers hold the grasp
        // frames (the commanded trajectory); the physical object lags behind
        // them by the stretch of the impedance grasp.
        let actual = Pose::new(s.x, s.y, s.theta);
        let (f, tau) = mean.iter().zip(&m.grasp).fold((0.0, 0.0), |(f, t), (w, p)| {
            (f + w.0.hypot(w.1), t + (p.0 * w.1 - p.1 * w.0))
        });
        out.totals.0 += m.dt;
        out.totals.1 += f * m.dt;
        out.totals.2 += tau.abs() * m.dt;
        out.max_wrist = mean.iter().map(|w| w.0.hypot(w.1)).fold(out.max_wrist, f64::max);
        if !wb.in_workspace() && out.workspace_until.is_none() {
            out.workspace_until = Some(out.wrist.len());
        }
        out.wrist.push(mean);
        out.object.push(actual);
        out.base.push(wb.base);
        out.grippers.push(wb.grippers());
    }
    out
}

/// Rolls the same manipulation out under each belief in `beliefs` (Monte
/// Carlo over the robot's uncertainty) and returns every rollout.
pub fn monte_carlo(m: &Manipulation, beliefs: &[(f64, Joint)]) -> Vec<Rollout> {
    beliefs
        .iter()
        .map(|&(mass, joint)| {
            rollout(&Manipulation {
                body: Body { mass, ..m.body },
                joint,
                ..m.clone()
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::Workspace;

    fn pull(joint: Joint) -> Manipulation {
        let ws = Workspace::DEFAULT;
        let (cl, cr) = (ws.centre(true), ws.centre(false));
        Manipulation {
            body: Body {
                half: (0.7, 0.35),
                mass: 38.0,
            },
            joint,
            object: Pose::new(cl.0 + 0.7, 0.0, 0.0),
            base: Pose::default(),
            grasp: [(-0.7, cl.1), (-0.7, cr.1)],
            plan: vec![[-0.2, 0.0, 0.0]; 150],
            dt: 0.02,
            max_force: 150.0,
            config: Config::default(),
        }
    }

    #[test]
    fn a_free_table_follows_the_plan_with_small_expected_forces() {
        let r = rollout(&pull(Joint {
            wx: 0.0,
            wy: 0.0,
            mu_x: 0.03,
            mu_y: 0.03,
            mu_theta: 0.0,
        }));
        let end = r.object.last().unwrap();
        assert!((end.x - (1.25 - 0.6)).abs() < 0.05, "pulled 0.6 m: {end:?}");
        assert!(r.in_workspace());
        // Rolling resistance 0.03 * 38 kg * g = 11 N, shared by two wrists.
        let steady = r.wrist[100];
        assert!(steady.iter().all(|w| w.0 < -3.0 && w.0 > -15.0), "{steady:?}");
    }

    #[test]
    fn a_locked_table_predicts_saturated_wrists_and_no_motion() {
        let r = rollout(&pull(Joint {
            wx: 0.0,
            wy: 0.0,
            mu_x: 2.5,
            mu_y: 2.5,
            mu_theta: 2.5,
        }));
        assert!((r.object.last().unwrap().x - r.object[0].x).abs() < 1e-3);
        assert!((r.max_wrist - 150.0).abs() < 1e-6, "{}", r.max_wrist);
    }

    #[test]
    fn monte_carlo_spreads_with_the_belief() {
        let m = pull(Joint {
            wx: 0.0,
            wy: 0.0,
            mu_x: 0.03,
            mu_y: 0.03,
            mu_theta: 0.0,
        });
        let beliefs = [
            (20.0, m.joint),
            (60.0, m.joint),
            (
                38.0,
                Joint {
                    mu_x: 2.5,
                    mu_y: 2.5,
                    mu_theta: 2.5,
                    ..m.joint
                },
            ),
        ];
        let rs = monte_carlo(&m, &beliefs);
        assert_eq!(rs.len(), 3);
        assert!(rs[0].max_wrist < rs[1].max_wrist, "a heavier table needs more force");
        assert!(rs[2].max_wrist > rs[1].max_wrist);
    }
}
