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

mod kinematics;

pub use kinematics::{axis_forces, enough_force, still_point};
use kinematics::{kinematic_guesses, small_turn, smoothed, smoothed_noise, stuck_axes};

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
        Self {
            mass: (15.0, 70.0),
            mu_max: 4.0,
            refine: 6,
            iterations: 300,
            near: 1.5,
        }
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

/// Below this much motion (m, rotation weighted as below; smoothed poses)
/// the object did not move.
const STILL: f64 = 0.008;
/// RMS travel (m, smoothed poses) under which the best still point of a
/// turning object counts as a pivot.
const PIVOT_RMS: f64 = 0.006;
/// Arc (m) a point one diagonal from the pivot must sweep before the point
/// it turned about is trusted as a pivot: six times the smoothed pose
/// noise, and what a pull stopped by an unexpected force after half a
/// second sweeps (1.4 cm for the long table turning about a corner).
const TURN_ARC: f64 = 0.012;
/// A still point that travelled more than this many times the smoothed
/// pose noise ([`smoothed_noise`]) moved: the pivot slipped.
const SLIP: f64 = 3.0;
/// ... and never less than this (m): a floor for noiseless poses (the
/// simulator's), where three times the noise is nothing; a still point
/// that travelled less is kept as the pivot.
const SLIP_FLOOR: f64 = 0.0015;
/// A slipped pivot's still point lies this close (m) to the joint at most
/// (the slip shifts it across the slip by its speed over the turning rate,
/// a few centimetres); a fit farther away found something else.
const SLIP_REACH: f64 = 0.1;

/// Replay window (periods) of the multiple-shooting loss.
const WINDOW: usize = 25;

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
            Joint {
                wx: hx * z[1].tanh(),
                wy: hy * z[2].tanh(),
                mu_x: mu(z[3]),
                mu_y: mu(z[4]),
                mu_theta: mu(z[5]),
            },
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

    /// Mean squared integrated trajectory error. The replay restarts from
    /// the recorded state every [`WINDOW`] periods (multiple shooting): an
    /// open-loop replay of measured forces into a stick-slip system drifts
    /// without bound over seconds, which would swamp the information in
    /// the data with the chaos of the replay.
    fn loss(&self, mass: f64, joint: Joint) -> f64 {
        self.evals.set(self.evals.get() + 1);
        let body = Body {
            half: self.rec.half,
            mass,
        };
        let sup = [Support { joint, load: 1.0 }];
        let (mut sum, mut n) = (0.0, 0usize);
        let w = &self.rec.wrenches;
        let mut i = 0;
        while i < w.len() {
            let end = (i + WINDOW).min(w.len());
            let start = if i == 0 { self.start } else { self.state_at(i) };
            let sim = rollout(&body, &sup, start, &w[i..end], self.rec.dt);
            for (s, p) in sim.iter().zip(&self.rec.poses[i + 1..=end]) {
                let dt = THETA_WEIGHT * (s.theta - p.2);
                sum += (s.x - p.0).powi(2) + (s.y - p.1).powi(2) + dt * dt;
                n += 1;
            }
            i = end;
        }
        sum / n.max(1) as f64
    }

    /// The recorded state at sample `i`: its pose, and a velocity from a
    /// central difference over +-5 samples.
    fn state_at(&self, i: usize) -> State {
        let p = &self.rec.poses;
        let (a, b) = (i.saturating_sub(5), (i + 5).min(p.len() - 1));
        let dt = (b - a) as f64 * self.rec.dt;
        State {
            x: p[i].0,
            y: p[i].1,
            theta: p[i].2,
            vx: (p[b].0 - p[a].0) / dt,
            vy: (p[b].1 - p[a].1) / dt,
            w: (p[b].2 - p[a].2) / dt,
        }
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

/// The loss of candidate `<mass, joint>` on `rec`: the mean squared error
/// of the belief world's replay of the recorded wrenches (m^2, rotation
/// weighted 0.3 m/rad). What [`identify`] minimises.
pub fn trajectory_loss(rec: &Recording, mass: f64, joint: Joint) -> f64 {
    let p0 = rec.poses[0];
    let opts = Options::default();
    let start = State {
        x: p0.0,
        y: p0.1,
        theta: p0.2,
        ..State::default()
    };
    Problem {
        rec,
        opts: &opts,
        start,
        evals: std::cell::Cell::new(0),
    }
    .loss(mass, joint)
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
    let smooth = smoothed(&rec.poses);
    let s0 = smooth[0];
    let moved = smooth
        .iter()
        .map(|p| (p.0 - s0.0).hypot(p.1 - s0.1) + THETA_WEIGHT * (p.2 - s0.2).abs())
        .fold(0.0, f64::max);
    if moved < STILL {
        let mass = 0.5 * (opts.mass.0 + opts.mass.1);
        let turn = small_turn(rec, &smooth);
        let (wx, wy) = turn.unwrap_or_default();
        let (mut f, mut tau) = (0.0f64, 0.0f64);
        for ws in &rec.wrenches {
            let (fx, fy, t) = ws.iter().fold((0.0, 0.0, 0.0), |(a, b, c), w| {
                (a + w.fx, b + w.fy, c + w.px * w.fy - w.py * w.fx)
            });
            f = f.max(fx.hypot(fy));
            tau = tau.max(t.abs());
        }
        let weight = opts.mass.0 * crate::model::G;
        let floor = 1.5 * crate::model::THRESHOLD;
        let mu = (f / weight).max(floor);
        let joint = Joint {
            wx,
            wy,
            mu_x: mu,
            mu_y: mu,
            mu_theta: (tau / (weight * crate::model::ROT_RADIUS)).max(floor),
        };
        // Nothing is known but the lower bounds, unless it turned a little
        // about a point: then that point is known (spread 0).
        let known = if turn.is_some() { 0.0 } else { f64::NAN };
        return Ok(Estimate {
            mass,
            joint,
            class: Class::Static,
            loss: 0.0,
            spread: [f64::NAN, known, known, f64::NAN, f64::NAN, f64::NAN],
            evaluations: 0,
        });
    }
    // The manipulation starts from rest (the robot has just grasped).
    let start = State {
        x: p0.0,
        y: p0.1,
        theta: p0.2,
        ..State::default()
    };
    let problem = Problem {
        rec,
        opts,
        start,
        evals: std::cell::Cell::new(0),
    };
    let (hx, hy) = rec.half;
    let (small, large) = (0.05, 1.5);
    let mid_mass = 0.5 * (opts.mass.0 + opts.mass.1);
    // Starts: every class hypothesis at the centre, the corners and the
    // edge midpoints.
    let mut starts: Vec<(f64, Vec<f64>)> = Vec::new();
    for (fx, fy) in [
        (0.0, 0.0),
        (1.0, 1.0),
        (1.0, -1.0),
        (-1.0, 1.0),
        (-1.0, -1.0),
        (1.0, 0.0),
        (-1.0, 0.0),
        (0.0, 1.0),
        (0.0, -1.0),
    ] {
        for (a, b, c) in [
            (small, small, small),
            (large, large, small),
            (small, large, small),
            (large, small, small),
            (large, large, large),
        ] {
            let j = Joint {
                wx: 0.9 * fx * hx,
                wy: 0.9 * fy * hy,
                mu_x: a,
                mu_y: b,
                mu_theta: c,
            };
            starts.push((problem.loss(mid_mass, j), problem.encode(mid_mass, &j)));
        }
    }
    starts.sort_by(|a, b| a.0.total_cmp(&b.0));
    starts.truncate(opts.refine.max(1));
    // Starts read off the motion itself: the point that stayed still (a
    // fixed point) and the lever of a wheel's axle.
    for j in kinematic_guesses(rec) {
        starts.push((problem.loss(mid_mass, j), problem.encode(mid_mass, &j)));
    }
    let nm = |z: Vec<f64>, step: f64, iters: u64| -> Result<(f64, Vec<f64>), String> {
        let mut simplex = vec![z.clone()];
        for i in 0..z.len() {
            let mut v = z.clone();
            v[i] += step;
            simplex.push(v);
        }
        let solver = NelderMead::new(simplex)
            .with_sd_tolerance(1e-12)
            .map_err(|e| e.to_string())?;
        let p = Problem {
            rec,
            opts,
            start,
            evals: std::cell::Cell::new(0),
        };
        let res = Executor::new(p, solver)
            .configure(|s| s.max_iters(iters))
            .run()
            .map_err(|e| e.to_string())?;
        problem
            .evals
            .set(problem.evals.get() + res.problem.problem.as_ref().map_or(0, |p| p.evals.get()));
        let best = res.state().get_best_param().cloned().unwrap_or(z);
        Ok((res.state().get_best_cost(), best))
    };
    // Stage 1: a wide simplex from every start.
    let mut solutions = starts
        .into_iter()
        .map(|(_, z)| nm(z, 0.6, opts.iterations))
        .collect::<Result<Vec<_>, _>>()?;
    solutions.sort_by(|a, b| a.0.total_cmp(&b.0));
    // Stage 2: restart the best few with fresh, smaller simplices (Nelder-Mead
    // stalls on kinks; a restart gets it moving again).
    for i in 0..solutions.len().min(3) {
        for step in [0.3, 0.1] {
            let r = nm(solutions[i].1.clone(), step, opts.iterations / 2)?;
            if r.0 < solutions[i].0 {
                solutions[i] = r;
            }
        }
    }
    solutions.sort_by(|a, b| a.0.total_cmp(&b.0));
    // A mass at the edge of the plausible range means the data did not
    // determine it (a slow, friction-bound motion trades mass against the
    // coefficients). Then also fit the joint with the mass held at the
    // middle of the range, and keep that fit when the data cannot tell it
    // from the free one (loss within 2x).
    let (m, j) = problem.decode(&solutions[0].1);
    let (lo, hi) = opts.mass;
    if m < lo + 0.02 * (hi - lo) || m > hi - 0.02 * (hi - lo) {
        let mid = 0.5 * (lo + hi);
        let held = Options {
            mass: (mid - 1e-3, mid + 1e-3),
            ..opts.clone()
        };
        let p = Problem {
            rec,
            opts: &held,
            start,
            evals: std::cell::Cell::new(0),
        };
        let z0 = p.encode(mid, &j);
        let mut simplex = vec![z0.clone()];
        for i in 1..z0.len() {
            let mut v = z0.clone();
            v[i] += 0.3;
            simplex.push(v);
        }
        let solver = NelderMead::new(simplex)
            .with_sd_tolerance(1e-12)
            .map_err(|e| e.to_string())?;
        let res = Executor::new(p, solver)
            .configure(|s| s.max_iters(opts.iterations))
            .run()
            .map_err(|e| e.to_string())?;
        if let Some(p) = res.problem.problem.as_ref() {
            problem.evals.set(problem.evals.get() + p.evals.get());
            if let Some(z) = res.state().get_best_param() {
                let loss = res.state().get_best_cost();
                if loss < 2.0 * solutions[0].0 + 1e-9 {
                    let (m2, j2) = p.decode(z);
                    solutions.insert(0, (loss, problem.encode(m2, &j2)));
                }
            }
        }
    }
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
    let mut joint = stuck_axes(rec, &smooth, mass, joint);
    // The motion itself shows a fixed point: the object turned about a body
    // point that stayed put. That point is the joint, held in both axes.
    // It must have turned enough for a point a diagonal away to sweep an
    // arc well above the tracking noise (2 cm).
    let turned = smooth.iter().map(|q| (q.2 - s0.2).abs()).fold(0.0, f64::max);
    if turned * 2.0 * rec.half.0.hypot(rec.half.1) > TURN_ARC
        && let Some((wx, wy, rms)) = still_point(&smooth)
        && rms < PIVOT_RMS
        && wx.abs() <= rec.half.0
        && wy.abs() <= rec.half.1
    {
        let floor = 1.5 * crate::model::THRESHOLD;
        // When the mass ran to the edge of its range the fit traded it
        // against the rotational friction, so that coefficient says
        // nothing; the motion does: it turned under the robot's torque, so
        // it is manipulable, not static (Section V-B).
        let (lo, hi) = opts.mass;
        // The same when the rotational coefficient ran to the top of its
        // range (an object turning about a wheel is not held by 4.0).
        let degenerate =
            mass < lo + 0.02 * (hi - lo) || mass > hi - 0.02 * (hi - lo) || joint.mu_theta > 0.95 * opts.mu_max;
        let mu_theta = if degenerate {
            joint.mu_theta.min(0.9 * crate::model::THRESHOLD)
        } else {
            joint.mu_theta
        };
        // A pivot that slipped under the robot's force (a locked wheel
        // carries the weight but not every push): the point it turned
        // about then travelled, more than the smoothed pose noise lets a
        // still point travel, and it is not the joint but the point the
        // slip and the turn together left nearly still, a few centimetres
        // across the slip. The dynamic fit models the slip at the joint, so
        // it places the joint when it found a pivot near that point.
        let slipped = rms > (SLIP * smoothed_noise(&rec.poses, &smooth)).max(SLIP_FLOOR);
        let (wx, wy) = if slipped && (joint.wx - wx).hypot(joint.wy - wy) < SLIP_REACH {
            (joint.wx, joint.wy)
        } else {
            (wx, wy)
        };
        joint = Joint {
            wx,
            wy,
            mu_x: joint.mu_x.max(floor),
            mu_y: joint.mu_y.max(floor),
            mu_theta,
        };
    }
    Ok(Estimate {
        mass,
        joint,
        class: Class::of(&joint),
        loss: best_loss,
        spread,
        evaluations: problem.evals.get(),
    })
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
                Wrench {
                    px: -body.half.0,
                    py: 0.2,
                    fx: c * f + sn * 10.0 * turn,
                    fy: sn * f - c * 10.0 * turn,
                },
                Wrench {
                    px: -body.half.0,
                    py: -0.2,
                    fx: c * f * (1.0 - 0.5 * turn),
                    fy: sn * f * (1.0 - 0.5 * turn),
                },
            ];
            step(body, truth, &mut s, &w, dt);
            poses.push((s.x, s.y, s.theta));
            wrenches.push(w);
        }
        Recording {
            half: body.half,
            dt,
            poses,
            wrenches,
        }
    }

    #[test]
    fn learns_a_locked_caster_its_class_and_place() {
        let body = Body {
            half: (0.6, 0.4),
            mass: 38.0,
        };
        let truth = Joint {
            wx: 0.5,
            wy: -0.3,
            mu_x: 1.2,
            mu_y: 1.2,
            mu_theta: 0.02,
        };
        let rec = record(
            &body,
            &[Support {
                joint: truth,
                load: 1.0,
            }],
            3.0,
        );
        let e = identify(&rec, &Options::default()).unwrap();
        assert_eq!(e.class, Class::FixedPoint, "{e:?}");
        let d = (e.joint.wx - truth.wx).hypot(e.joint.wy - truth.wy);
        assert!(d < 0.05, "joint off by {d}: {e:?}");
    }

    /// A locked wheel that holds the turn but slides across the push (the
    /// identification benchmark's harder conditions: 5 N force noise, 1.5 s
    /// of data): the table turns about a point that travels, and the point
    /// that moved least lies centimetres off the wheel, across the slide.
    #[test]
    fn a_pivot_that_slips_is_placed_at_its_wheel_not_at_the_stillest_point() {
        use crate::synth::{Case, Conditions, record};
        use rand_chacha::rand_core::SeedableRng;
        let case = Case {
            body: Body {
                half: (0.4, 0.4),
                mass: 28.8,
            },
            joint: Joint {
                wx: 0.13,
                wy: -0.25,
                mu_x: 1.4,
                mu_y: 0.87,
                mu_theta: 0.04,
            },
            push: true,
        };
        let cond = Conditions {
            force_noise: 5.0,
            secs: 1.5,
        };
        for seed in 0..6 {
            let rec = record(&case, cond, &mut rand_chacha::ChaCha8Rng::seed_from_u64(seed));
            let (sx, sy, _) = still_point(&smoothed(&rec.poses)).unwrap();
            let off = (sx - case.joint.wx).hypot(sy - case.joint.wy);
            let e = identify(&rec, &Options::default()).unwrap();
            let d = (e.joint.wx - case.joint.wx).hypot(e.joint.wy - case.joint.wy);
            assert!(off > 0.05, "seed {seed}: the wheel slid too little to tell ({off} m)");
            assert_eq!(e.class, Class::FixedPoint, "seed {seed}: {e:?}");
            assert!(
                d < 0.05,
                "seed {seed}: joint off by {d} (the stillest point by {off}): {e:?}"
            );
        }
    }

    #[test]
    fn learns_a_free_object_and_its_mass() {
        let body = Body {
            half: (0.4, 0.4),
            mass: 33.0,
        };
        let truth = Joint {
            wx: 0.0,
            wy: 0.0,
            mu_x: 0.05,
            mu_y: 0.05,
            mu_theta: 0.05,
        };
        let rec = record(
            &body,
            &[Support {
                joint: truth,
                load: 1.0,
            }],
            3.0,
        );
        let e = identify(&rec, &Options::default()).unwrap();
        assert_eq!(e.class, Class::Unconstrained, "{e:?}");
        assert!((e.mass - 33.0).abs() < 3.0, "{e:?}");
    }

    #[test]
    fn a_static_object_is_static() {
        let body = Body {
            half: (0.4, 0.4),
            mass: 33.0,
        };
        let truth = Joint {
            wx: 0.0,
            wy: 0.0,
            mu_x: 2.0,
            mu_y: 2.0,
            mu_theta: 2.0,
        };
        let rec = record(
            &body,
            &[Support {
                joint: truth,
                load: 1.0,
            }],
            2.0,
        );
        let e = identify(&rec, &Options::default()).unwrap();
        assert_eq!(e.class, Class::Static, "{e:?}");
    }

    /// Office 133 of the sweep: a 68 kg desk on one braked wheel (the
    /// simulator's caster at 0.9 of the way to its +x-y corner), pulled
    /// along its y by stiff arms with a heavy table's forces. It turned
    /// 2.8 mrad about the wheel and stopped (the arms' lateral stiffness
    /// and the free casters held it), 1.7 mm at its centre: too little to
    /// fit, enough to place the wheel. The recordings are the journal's.
    #[test]
    fn a_pull_that_only_turned_a_desk_a_little_places_its_wheel() {
        let rec = |text: &str| -> Recording { serde_json::from_str(text).unwrap() };
        let turned = rec(include_str!("../../tests/data/held-pull-turned.json"));
        let e = identify(&turned, &Options::default()).unwrap();
        assert_eq!(e.class, Class::Static, "{e:?}");
        let wheel = (0.9 * turned.half.0, -0.9 * turned.half.1);
        let off = (e.joint.wx - wheel.0).hypot(e.joint.wy - wheel.1);
        assert!(
            off < 0.02,
            "joint at ({:.3}, {:.3}), wheel at {wheel:?}",
            e.joint.wx,
            e.joint.wy
        );
        assert!(e.spread[3..].iter().all(|s| s.is_nan()), "coefficients unknown: {e:?}");
        // The probe turns it about that point before any axis.
        let mut b = crate::manip::Belief::prior("desk1", turned.half);
        b.joint = e.joint;
        b.held = [0, 1];
        let (axis, probe) = b.probe(80.0).expect("a probe");
        assert_eq!(axis, crate::manip::TURN);
        assert_eq!(probe.class(), Class::FixedPoint);
        // The first pull of the same desk barely moved it (0.2 mrad): no
        // point is placed, and the probe rolls it along the axis it did not
        // hold along.
        let still = rec(include_str!("../../tests/data/held-pull-still.json"));
        let e = identify(&still, &Options::default()).unwrap();
        assert_eq!((e.class, e.joint.wx, e.joint.wy), (Class::Static, 0.0, 0.0), "{e:?}");
        b.joint = e.joint;
        assert_eq!(b.probe(80.0).map(|(a, _)| a), Some(0));
    }

    #[test]
    fn bad_recordings_are_refused() {
        let rec = Recording {
            half: (0.4, 0.4),
            dt: 0.01,
            poses: vec![(0.0, 0.0, 0.0)],
            wrenches: vec![],
        };
        assert!(identify(&rec, &Options::default()).is_err());
    }
}
