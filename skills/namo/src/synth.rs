//! Recordings from a richer world than the robot's belief, to measure
//! [`crate::learn::identify`] against a known truth (the identification
//! benchmark and the learner's tests).
//!
//! The hidden joint carries 80% of the weight and each of the four corner
//! casters 5% with its own rolling resistance (1-4%), integrated at 1 ms.
//! Two grippers on one short face are impedance controlled
//! ([`crate::plan::grasp_force`], as the simulator's arms, capped at 250 N
//! each) and track a push or pull 35 degrees off the face normal at
//! 0.25 m/s, straight for the first 1.3/4 of the recording, then turning
//! left at 0.3 rad/s, then right from 2.6/4 on: every axis is asked to
//! move, so a blocked one shows. Poses (2 mm, 3 mrad) and the mean forces
//! of each 10 ms period (`Conditions::force_noise`) are noisy.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use crate::learn::Recording;
use crate::model::{Body, Joint, State, Support, Wrench, step};
use crate::plan::grasp_force;

/// The hidden truth of one recording.
#[derive(Debug, Clone, Copy)]
pub struct Case {
    /// The object.
    pub body: Body,
    /// Its hidden joint (80% of the weight).
    pub joint: Joint,
    /// A push from the -x face (else a pull from the +x face).
    pub push: bool,
}

/// How the data are taken.
#[derive(Debug, Clone, Copy)]
pub struct Conditions {
    /// Force noise (N, standard deviation per axis and gripper).
    pub force_noise: f64,
    /// Length of the recording (s).
    pub secs: f64,
}

/// A standard normal draw (Box-Muller).
pub fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    let u: f64 = rng.random_range(1e-12..1.0);
    let v: f64 = rng.random_range(0.0..1.0);
    (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
}

/// Records `cond.secs` of the manipulation of `case` (sampled at 100 Hz).
pub fn record(case: &Case, cond: Conditions, rng: &mut ChaCha8Rng) -> Recording {
    let body = case.body;
    let (hx, hy) = body.half;
    let mut supports = vec![Support {
        joint: case.joint,
        load: 0.8,
    }];
    for (sx, sy) in [(1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0)] {
        let r = rng.random_range(0.01..0.04);
        supports.push(Support {
            joint: Joint {
                wx: sx * 0.9 * hx,
                wy: sy * 0.9 * hy,
                mu_x: r,
                mu_y: r,
                mu_theta: 0.0,
            },
            load: 0.05,
        });
    }
    let (face, dir) = if case.push { (-hx, 1.0) } else { (hx, -1.0) };
    let grips = [(face, 0.5 * hy), (face, -0.5 * hy)];
    let (fine, every) = (0.001, 10);
    let mut s = State::default();
    // Desired pose of the object frame, as the rigidly grasping robot
    // would move it.
    let mut target = State::default();
    let fmax = 250.0;
    let mut poses = vec![(0.0, 0.0, 0.0)];
    let mut wrenches = Vec::new();
    let mut acc: Vec<Wrench> = grips
        .iter()
        .map(|g| Wrench {
            px: g.0,
            py: g.1,
            fx: 0.0,
            fy: 0.0,
        })
        .collect();
    let steps = (cond.secs / fine).round() as u32;
    let (t1, t2) = (1.3 * cond.secs / 4.0, 2.6 * cond.secs / 4.0);
    for i in 0..steps {
        let t = f64::from(i) * fine;
        let w = if t > t2 {
            -0.3
        } else if t > t1 {
            0.3
        } else {
            0.0
        };
        let a = target.theta + if dir > 0.0 { 0.6 } else { std::f64::consts::PI + 0.6 };
        target.vx = 0.25 * a.cos();
        target.vy = 0.25 * a.sin();
        target.w = w;
        target.x += fine * target.vx;
        target.y += fine * target.vy;
        target.theta += fine * w;
        let ws: Vec<Wrench> = grips
            .iter()
            .map(|&(px, py)| {
                let (fx, fy) = grasp_force(
                    target.to_world(px, py),
                    target.point_velocity(px, py),
                    &s,
                    (px, py),
                    fmax,
                );
                Wrench { px, py, fx, fy }
            })
            .collect();
        step(&body, &supports, &mut s, &ws, fine);
        for (a, w) in acc.iter_mut().zip(&ws) {
            a.fx += w.fx / f64::from(every);
            a.fy += w.fy / f64::from(every);
        }
        if (i + 1) % every == 0 {
            let noisy: Vec<Wrench> = acc
                .iter()
                .map(|a| Wrench {
                    fx: a.fx + cond.force_noise * gauss(rng),
                    fy: a.fy + cond.force_noise * gauss(rng),
                    ..*a
                })
                .collect();
            wrenches.push(noisy);
            poses.push((
                s.x + 0.002 * gauss(rng),
                s.y + 0.002 * gauss(rng),
                s.theta + 0.003 * gauss(rng),
            ));
            for a in &mut acc {
                a.fx = 0.0;
                a.fy = 0.0;
            }
        }
    }
    poses[0] = (0.002 * gauss(rng), 0.002 * gauss(rng), 0.003 * gauss(rng));
    Recording {
        half: body.half,
        dt: fine * f64::from(every),
        poses,
        wrenches,
    }
}
