//! Gradient-based minimisation: argmin's L-BFGS with a Moré–Thuente line search,
//! for any function that returns its value and gradient together.

use argmin::core::{CostFunction, Executor, Gradient, State};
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
        *self.evaluations.lock().expect("count") += 1;
        let (v, g) = (self.f)(p).map_err(argmin::core::Error::msg)?;
        if !v.is_finite() || g.iter().any(|x| !x.is_finite()) {
            return Err(argmin::core::Error::msg("the objective or its gradient is not finite"));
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
    let cache: Cache = Mutex::new(None);
    let evaluations = Mutex::new(0);
    let problem = Problem {
        f: &f,
        cache: &cache,
        evaluations: &evaluations,
    };
    let (v0, _) = problem.eval(&start).map_err(|e| e.to_string())?;
    let solver = LBFGS::new(MoreThuenteLineSearch::new(), 10)
        .with_tolerance_grad(1e-9)
        .map_err(|e| e.to_string())?
        .with_tolerance_cost(1e-12)
        .map_err(|e| e.to_string())?;
    let mut best = Minimum {
        param: start.clone(),
        value: v0,
        evaluations: 1,
    };
    let outcome = Executor::new(problem, solver)
        .configure(|s| s.param(start).max_iters(iterations))
        .timer(false)
        .run();
    if std::env::var_os("PILCO_DEBUG").is_some() {
        match &outcome {
            Ok(r) => eprintln!(
                "minimize: {:?} after {} iterations, best {}",
                r.state().get_termination_status(),
                r.state().get_iter(),
                r.state().get_best_cost()
            ),
            Err(e) => eprintln!("minimize: error {e}"),
        }
    }
    if let Ok(result) = outcome {
        let state = result.state();
        if let Some(p) = state.get_best_param()
            && state.get_best_cost() <= best.value
        {
            best.param = p.clone();
            best.value = state.get_best_cost();
        }
    } else if let Some((p, v, _)) = cache.lock().expect("cache").clone()
        && v < best.value
    {
        // The run stopped on an error: the last point it evaluated may still be better.
        best.param = p;
        best.value = v;
    }
    best.evaluations = *evaluations.lock().expect("count");
    Ok(best)
}
