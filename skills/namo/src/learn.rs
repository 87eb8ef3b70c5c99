//! Learning an object's hidden constraint (`UpdateModel`'s engine).
//!
//! Input: a [`Recording`] of a manipulation: object poses over time and the
//! wrenches applied at the grasp points. The belief world ([`crate::model`])
//! replays the same wrenches under candidate parameters `<mass, J_w>`; the
//! loss is the L2 norm of the integrated trajectory error (Section III-A).
//! It is minimised with argmin's Nelder-Mead (derivative-free: Coulomb
//! friction makes the loss kinked) from the best few of a set of starts
//! that cover every class and joint position on the footprint
//! (multi-start). The near-optimal solutions give the estimate's spread.

use argmin::core::{CostFunction, Error, Executor, State as _};
use argmin::solver::neldermead::NelderMead;
use serde::{Deserialize, Serialize};

use crate::model::{Body, Class, Joint, State, Support, Wrench, rollout};

/// A recorded manipulation.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Recording {
    /// Half extents of the object's footprint (m).
    pub half: (f64, f64),
    /// Sample period (s).
    pub dt: f64,
    /// Object poses `(x, y, theta)`, one more than `wrenches`.
    pub poses: Vec<(f64, f64, f64)>,
    /// The wrenches applied during each period.
    pub wrenches: Vec<Vec<Wrench>>,
}

/// Search settings.
#[derive(Debug, Clone)]
pub struct Options {
    /// Range of plausible masses (kg).
    pub mass: (f64, f64),
    /// Largest friction coefficient considered.
    pub mu_max: f64,
    /// How many of the best starts are refined.
    pub refine: usize,
    /// Nelder-Mead iterations per refined start.
    pub iterations: u64,
    /// Solutions whose loss is within this factor of the best count as
    /// near-optimal (for the spread).
    pub near: f64,
}

impl Default for Options {
    fn default() -> Self {
        Self { mass: (15.0, 70.0), mu_max: 4.0, refine: 6, iterations: 400, near: 1.5 }
    }
}

/// What was learned.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Estimate {
    /// Mass (kg); the middle of the plausible range when the object did not
    /// move (then nothing is known of it).
    pub mass: f64,
    /// The joint `J_w`.
    pub joint: Joint,
    /// Its class.
    pub class: Class,
    /// Mean squared trajectory error of the best fit (m^2).
    pub loss: f64,
    /// Standard deviation of each quantity over the near-optimal solutions:
    /// `(mass, wx, wy, mu_x, mu_y, mu_theta)`; NaN when the object did not
    /// move (the coefficients are then lower bounds).
    pub spread: [f64; 6],
    /// Loss evaluations (rollouts) spent.
    pub evaluations: u64,
}

/// Below this much motion (m, rotation weighted as below) the object did not move.
const STILL: f64 = 0.005;

/// Rotation is weighted as this many metres of position error per radian.
const THETA_WEIGHT: f64 = 0.3;

fn sigmoid(z: f64) -> f64 {
    1.0 / (1.0 + (-z).exp())
}

fn logit(p: f64) -> f64 {
    let p = p.clamp(1e-6, 1.0 - 1e-6);
    (p / (1.0 - p)).ln()
}

struct Problem<'a> {
    rec: &'a Recording,
    opts: &'a Options,
    start: State,
    evals: std::cell::Cell<u64>,
}

impl Problem<'_> {
    fn decode(&self, z: &[f64]) -> (f64, Joint) {
        let (lo, hi) = self.opts.mass;
        let (hx, hy) = self.rec.half;
        let mu = |v: f64| self.opts.mu_max * sigmoid(v);
        (
            lo + (hi - lo) * sigmoid(z[0]),
            Joint { wx: hx * z[1].tanh(), wy: hy * z[2].tanh(), mu_x: mu(z[3]), mu_y: mu(z[4]), mu_theta: mu(z[5]) },
        )
    }

    fn encode(&self, mass: f64, j: &Joint) -> Vec<f64> {
        let (lo, hi) = self.opts.mass;
        let (hx, hy) = self.rec.half;
        let mu = |v: f64| logit(v / self.opts.mu_max);
        vec![
            logit((mass - lo) / (hi - lo)),
            (j.wx / hx).clamp(-0.999, 0.999).atanh(),
            (j.wy / hy).clamp(-0.999, 0.999).atanh(),
            mu(j.mu_x),
            mu(j.mu_y),
            mu(j.mu_theta),
        ]
    }

    fn loss(&self, mass: f64, joint: Joint) -> f64 {
        self.evals.set(self.evals.get() + 1);
        let body = Body { half: self.rec.half, mass };
        let sim = rollout(&body, &[Support { joint, load: 1.0 }], self.start, &self.rec.wrenches, self.rec.dt);
        let n = sim.len().max(1) as f64;
        sim.iter()
            .zip(&self.rec.poses[1..])
            .map(|(s, p)| {
                let dt = THETA_WEIGHT * (s.theta - p.2);
                (s.x - p.0).powi(2) + (s.y - p.1).powi(2) + dt * dt
            })
            .sum::<f64>()
            / n
    }
}

impl CostFunction for Problem<'_> {
    type Param = Vec<f64>;
    type Output = f64;

    fn cost(&self, z: &Self::Param) -> Result<f64, Error> {
        let (m, j) = self.decode(z);
        Ok(self.loss(m, j))
    }
}

/// Learns `<mass, J_w>` and the class from `rec`.
pub fn identify(rec: &Recording, opts: &Options) -> Result<Estimate, String> {
    if rec.poses.len() != rec.wrenches.len() + 1 || rec.wrenches.len() < 10 {
        return Err(format!(
            "a recording needs at least 10 periods and one pose more than wrench sets (got {} poses, {} wrench sets)",
            rec.poses.len(),
            rec.wrenches.len()
        ));
    }
    if !(rec.dt > 0.0 && rec.half.0 > 0.0 && rec.half.1 > 0.0) {
        return Err("dt and the half extents must be positive".into());
    }
    let p0 = rec.poses[0];
    // An object that did not move under the applied wrenches is static for
    // the robot (Section V-B: "no manipulation possible"); the data only
    // bound its coefficients from below, so report those bounds.
    let moved = rec
        .poses
        .iter()
        .map(|p| (p.0 - p0.0).hypot(p.1 - p0.1) + THETA_WEIGHT * (p.2 - p0.2).abs())
        .fold(0.0, f64::max);
    if moved < STILL {
        let mass = 0.5 * (opts.mass.0 + opts.mass.1);
        let (mut f, mut tau) = (0.0f64, 0.0f64);
        for ws in &rec.wrenches {
            let (fx, fy, t) = ws.iter().fold((0.0, 0.0, 0.0), |(a, b, c), w| (a + w.fx, b + w.fy, c + w.px * w.fy - w.py * w.fx));
            f = f.max(fx.hypot(fy));
            tau = tau.max(t.abs());
        }
        let weight = opts.mass.0 * crate::model::G;
        let floor = 1.5 * crate::model::THRESHOLD;
        let mu = (f / weight).max(floor);
        let joint = Joint { wx: 0.0, wy: 0.0, mu_x: mu, mu_y: mu, mu_theta: (tau / (weight * crate::model::ROT_RADIUS)).max(floor) };
        return Ok(Estimate { mass, joint, class: Class::Static, loss: 0.0, spread: [f64::NAN; 6], evaluations: 0 });
    }
    // The manipulation starts from rest (the robot has just grasped).
    let start = State { x: p0.0, y: p0.1, theta: p0.2, ..State::default() };
    let problem = Problem { rec, opts, start, evals: std::cell::Cell::new(0) };
    let (hx, hy) = rec.half;
    let (small, large) = (0.05, 1.5);
    let mid_mass = 0.5 * (opts.mass.0 + opts.mass.1);
    // Starts: every class hypothesis at the centre, the corners and the
    // edge midpoints.
    let mut starts: Vec<(f64, Vec<f64>)> = Vec::new();
    for (fx, fy) in [(0.0, 0.0), (1.0, 1.0), (1.0, -1.0), (-1.0, 1.0), (-1.0, -1.0), (1.0, 0.0), (-1.0, 0.0), (0.0, 1.0), (0.0, -1.0)] {
        for (a, b, c) in [(small, small, small), (large, large, small), (small, large, small), (large, small, small), (large, large, large)] {
            let j = Joint { wx: 0.9 * fx * hx, wy: 0.9 * fy * hy, mu_x: a, mu_y: b, mu_theta: c };
            starts.push((problem.loss(mid_mass, j), problem.encode(mid_mass, &j)));
        }
    }
    starts.sort_by(|a, b| a.0.total_cmp(&b.0));
    let mut solutions: Vec<(f64, Vec<f64>)> = Vec::new();
    for (_, z) in starts.into_iter().take(opts.refine.max(1)) {
        let mut simplex = vec![z.clone()];
        for i in 0..z.len() {
            let mut v = z.clone();
            v[i] += 0.6;
            simplex.push(v);
        }
        let solver = NelderMead::new(simplex).with_sd_tolerance(1e-12).map_err(|e| e.to_string())?;
        let p = Problem { rec, opts, start, evals: std::cell::Cell::new(0) };
        let res = Executor::new(p, solver)
            .configure(|s| s.max_iters(opts.iterations))
            .run()
            .map_err(|e| e.to_string())?;
        problem.evals.set(problem.evals.get() + res.problem.problem.as_ref().map_or(0, |p| p.evals.get()));
        let best = res.state().get_best_param().cloned().unwrap_or(z);
        solutions.push((res.state().get_best_cost(), best));
    }
    solutions.sort_by(|a, b| a.0.total_cmp(&b.0));
    let (best_loss, best_z) = solutions[0].clone();
    let (mass, joint) = problem.decode(&best_z);
    let near: Vec<[f64; 6]> = solutions
        .iter()
        .filter(|(l, _)| *l <= best_loss * opts.near + 1e-10)
        .map(|(_, z)| {
            let (m, j) = problem.decode(z);
            [m, j.wx, j.wy, j.mu_x, j.mu_y, j.mu_theta]
        })
        .collect();
    let mut spread = [0.0; 6];
    for (k, s) in spread.iter_mut().enumerate() {
        let mean = near.iter().map(|v| v[k]).sum::<f64>() / near.len() as f64;
        *s = (near.iter().map(|v| (v[k] - mean).powi(2)).sum::<f64>() / near.len() as f64).sqrt();
    }
    Ok(Estimate { mass, joint, class: Class::of(&joint), loss: best_loss, spread, evaluations: problem.evals.get() })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::model::step;

    /// Two grippers on the -x face push along +x with a turning component.
    fn record(body: &Body, truth: &[Support], secs: f64) -> Recording {
        let dt = 0.01;
        let mut s = State::default();
        let mut poses = vec![(s.x, s.y, s.theta)];
        let mut wrenches = Vec::new();
        let n = (secs / dt) as usize;
        for i in 0..n {
            let t = i as f64 * dt;
            let turn = if t > secs / 2.0 { 1.0 } else { 0.0 };
            let (c, sn) = (s.theta.cos(), s.theta.sin());
            let f = 60.0;
            let w = vec![
                Wrench { px: -body.half.0, py: 0.2, fx: c * f + sn * 10.0 * turn, fy: sn * f - c * 10.0 * turn },
                Wrench { px: -body.half.0, py: -0.2, fx: c * f * (1.0 - 0.5 * turn), fy: sn * f * (1.0 - 0.5 * turn) },
            ];
            step(body, truth, &mut s, &w, dt);
            poses.push((s.x, s.y, s.theta));
            wrenches.push(w);
        }
        Recording { half: body.half, dt, poses, wrenches }
    }

    #[test]
    fn learns_a_locked_caster_its_class_and_place() {
        let body = Body { half: (0.6, 0.4), mass: 38.0 };
        let truth = Joint { wx: 0.5, wy: -0.3, mu_x: 1.2, mu_y: 1.2, mu_theta: 0.02 };
        let rec = record(&body, &[Support { joint: truth, load: 1.0 }], 3.0);
        let e = identify(&rec, &Options::default()).unwrap();
        assert_eq!(e.class, Class::FixedPoint, "{e:?}");
        let d = (e.joint.wx - truth.wx).hypot(e.joint.wy - truth.wy);
        assert!(d < 0.05, "joint off by {d}: {e:?}");
    }

    #[test]
    fn learns_a_free_object_and_its_mass() {
        let body = Body { half: (0.4, 0.4), mass: 33.0 };
        let truth = Joint { wx: 0.0, wy: 0.0, mu_x: 0.05, mu_y: 0.05, mu_theta: 0.05 };
        let rec = record(&body, &[Support { joint: truth, load: 1.0 }], 3.0);
        let e = identify(&rec, &Options::default()).unwrap();
        assert_eq!(e.class, Class::Unconstrained, "{e:?}");
        assert!((e.mass - 33.0).abs() < 3.0, "{e:?}");
    }

    #[test]
    fn a_static_object_is_static() {
        let body = Body { half: (0.4, 0.4), mass: 33.0 };
        let truth = Joint { wx: 0.0, wy: 0.0, mu_x: 2.0, mu_y: 2.0, mu_theta: 2.0 };
        let rec = record(&body, &[Support { joint: truth, load: 1.0 }], 2.0);
        let e = identify(&rec, &Options::default()).unwrap();
        assert_eq!(e.class, Class::Static, "{e:?}");
    }

    #[test]
    fn bad_recordings_are_refused() {
        let rec = Recording { half: (0.4, 0.4), dt: 0.01, poses: vec![(0.0, 0.0, 0.0)], wrenches: vec![] };
        assert!(identify(&rec, &Options::default()).is_err());
    }
}
