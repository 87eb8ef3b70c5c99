//! Gradient-based minimisation: argmin's L-BFGS with a Moré–Thuente line search,
//! for any function that returns its value and gradient together.

use argmin::core::{CostFunction, Executor, Gradient, State, TerminationReason, TerminationStatus};
use argmin::solver::linesearch::MoreThuenteLineSearch;
use argmin::solver::quasinewton::LBFGS;
use std::sync::Mutex;

/// What a minimisation did.
#[derive(Debug, Clone)]
pub struct Minimum {
    /// The best parameters found.
    pub param: Vec<f64>,
    /// The value there.
    pub value: f64,
    /// Function evaluations (value and gradient together).
    pub evaluations: usize,
}

type Cache = Mutex<Option<(Vec<f64>, f64, Vec<f64>)>>;

struct Problem<'a, F> {
    f: &'a F,
    cache: &'a Cache,
    evaluations: &'a Mutex<usize>,
    /// The lowest finite value evaluated and where: kept by the problem itself, so a
    /// run that an error ends (argmin then returns no state) keeps its progress.
    best: &'a Mutex<Option<(Vec<f64>, f64)>>,
    /// Asked before every evaluation: true ends the search.
    stop: &'a dyn Fn() -> bool,
    stopped: &'a Mutex<bool>,
}

impl<F> Problem<'_, F>
where
    F: Fn(&[f64]) -> Result<(f64, Vec<f64>), String>,
{
    fn eval(&self, p: &[f64]) -> Result<(f64, Vec<f64>), argmin::core::Error> {
        if let Some((q, v, g)) = self.cache.lock().expect("cache").as_ref()
            && q.as_slice() == p
        {
            return Ok((*v, g.clone()));
        }
        if (self.stop)() {
            *self.stopped.lock().expect("stopped") = true;
            return Err(argmin::core::Error::msg("stopped"));
        }
        *self.evaluations.lock().expect("count") += 1;
        let (v, g) = (self.f)(p).map_err(|e| {
            if std::env::var_os("PILCO_DEBUG").is_some() {
                eprintln!("minimize: the objective failed: {e}");
            }
            argmin::core::Error::msg(e)
        })?;
        if !v.is_finite() || g.iter().any(|x| !x.is_finite()) {
            return Err(argmin::core::Error::msg("the objective or its gradient is not finite"));
        }
        let mut best = self.best.lock().expect("best");
        if best.as_ref().is_none_or(|(_, b)| v < *b) {
            *best = Some((p.to_vec(), v));
        }
        *self.cache.lock().expect("cache") = Some((p.to_vec(), v, g.clone()));
        Ok((v, g))
    }
}

impl<F> CostFunction for Problem<'_, F>
where
    F: Fn(&[f64]) -> Result<(f64, Vec<f64>), String>,
{
    type Param = Vec<f64>;
    type Output = f64;
    fn cost(&self, p: &Vec<f64>) -> Result<f64, argmin::core::Error> {
        Ok(self.eval(p)?.0)
    }
}

impl<F> Gradient for Problem<'_, F>
where
    F: Fn(&[f64]) -> Result<(f64, Vec<f64>), String>,
{
    type Param = Vec<f64>;
    type Gradient = Vec<f64>;
    fn gradient(&self, p: &Vec<f64>) -> Result<Vec<f64>, argmin::core::Error> {
        Ok(self.eval(p)?.1)
    }
}

/// Minimises `f` (value and gradient) from `start` with L-BFGS for at most
/// `iterations` iterations. A failed step (a non-finite value, say) ends the search
/// at the best point found so far rather than failing, unless it was the first.
pub fn minimize<F>(f: F, start: Vec<f64>, iterations: u64) -> Result<Minimum, String>
where
    F: Fn(&[f64]) -> Result<(f64, Vec<f64>), String>,
{
    minimize_until(f, start, iterations, &|| false)
}

/// [`minimize`], asking `stop` before every evaluation: once it says true, the
/// search ends at the best point found so far.
pub fn minimize_until<F>(f: F, start: Vec<f64>, iterations: u64, stop: &dyn Fn() -> bool) -> Result<Minimum, String>
where
    F: Fn(&[f64]) -> Result<(f64, Vec<f64>), String>,
{
    let stopped = Mutex::new(false);
    let evaluations = Mutex::new(0);
    let (v0, g0) = f(&start)?;
    if !v0.is_finite() || g0.iter().any(|g| !g.is_finite()) {
        return Err("the objective or its gradient is not finite at the start".into());
    }
    *evaluations.lock().expect("count") += 1;
    let mut best = Minimum {
        param: start,
        value: v0,
        evaluations: 1,
    };
    let debug = std::env::var_os("PILCO_DEBUG").is_some();
    let mut remaining = iterations;
    // L-BFGS runs in coordinates q with p = origin + scale q. Its first step is the
    // steepest descent step with unit length in q, so the scale sets how far it
    // reaches: about a unit step in p at first (as Rasmussen's `minimize`), and ten
    // times shorter after each run that a failing point (a singular matrix far from
    // the start, say) cut short.
    let norm = g0.iter().map(|g| g * g).sum::<f64>().sqrt();
    let mut scale = if norm > 1.0 { 1.0 / norm.sqrt() } else { 1.0 };
    for _run in 0..4 {
        if remaining == 0 {
            break;
        }
        let origin = best.param.clone();
        let to_p = |q: &[f64]| origin.iter().zip(q).map(|(o, q)| o + scale * q).collect::<Vec<f64>>();
        let fq = |q: &[f64]| -> Result<(f64, Vec<f64>), String> {
            let (v, g) = f(&to_p(q))?;
            Ok((v, g.into_iter().map(|g| g * scale).collect()))
        };
        let before = *evaluations.lock().expect("count");
        let cache: Cache = Mutex::new(None);
        let seen = Mutex::new(None);
        let problem = Problem {
            f: &fq,
            cache: &cache,
            evaluations: &evaluations,
            best: &seen,
            stop,
            stopped: &stopped,
        };
        let solver = LBFGS::new(MoreThuenteLineSearch::new(), 10)
            .with_tolerance_grad(1e-9)
            .map_err(|e| e.to_string())?
            .with_tolerance_cost(1e-12)
            .map_err(|e| e.to_string())?;
        let outcome = Executor::new(problem, solver)
            .configure(|s| s.param(vec![0.0; origin.len()]).max_iters(remaining))
            .timer(false)
            .run();
        if let Some((q, v)) = seen.lock().expect("best").take()
            && v < best.value
        {
            best.param = to_p(&q);
            best.value = v;
        }
        if *stopped.lock().expect("stopped") {
            break;
        }
        let Ok(result) = outcome else {
            // A point the objective cannot evaluate ended the run: go on from the
            // best point with shorter steps, charging the run's evaluations.
            let used = *evaluations.lock().expect("count") - before;
            if debug {
                eprintln!("minimize: an error ended the run after {used} evaluations");
            }
            remaining = remaining.saturating_sub(used.max(1) as u64);
            scale *= 0.1;
            continue;
        };
        let state = result.state();
        if debug {
            eprintln!(
                "minimize: {:?} after {} iterations (scale {scale:.2e}), best {}",
                state.get_termination_status(),
                state.get_iter(),
                state.get_best_cost()
            );
        }
        remaining = remaining.saturating_sub(state.get_iter().max(1));
        let exited = matches!(
            state.get_termination_status(),
            TerminationStatus::Terminated(TerminationReason::SolverExit(_))
        );
        if !exited {
            break;
        }
        scale *= 0.1;
    }
    best.evaluations = *evaluations.lock().expect("count");
    Ok(best)
}
