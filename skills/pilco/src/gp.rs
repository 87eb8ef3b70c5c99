//! Gaussian-process regression (eqs. 3-4): zero mean, a squared-exponential kernel
//! with automatic relevance determination, one GP per output on shared inputs.
//!
//! Hyper-parameters live in log space, `[log ℓ_1 .. log ℓ_D, log σ_f, log σ_n]` per
//! output, and are found by maximising the log marginal likelihood with its analytic
//! gradient (L-BFGS). A smooth barrier keeps every length-scale within
//! [`Training::length_ratio`] of its input's spread and the signal-to-noise ratio below
//! [`Training::max_snr`], as PILCO's own implementation does, so that a badly
//! conditioned data set cannot drive the kernel matrix singular.
//!
//! Past [`Training::max_full`] points the posterior used for prediction is FITC's
//! (Snelson & Ghahramani): the same kernel, on pseudo-inputs chosen from the data by
//! farthest-point sampling in the length-scale metric, so the cost of moment matching
//! stops growing with the data. Past [`Training::max_train`] points the
//! hyper-parameters are trained on a seeded random subset, so training time stops
//! growing too.

use crate::optimize::minimize;
use nalgebra::{DMatrix, DVector};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

/// Hyper-parameters of one output's GP, in log space.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Hyper {
    /// `log ℓ_d`, one per input dimension.
    pub log_ell: Vec<f64>,
    /// `log σ_f` (signal standard deviation).
    pub log_sf: f64,
    /// `log σ_n` (noise standard deviation).
    pub log_sn: f64,
}

impl Hyper {
    fn flat(&self) -> Vec<f64> {
        let mut v = self.log_ell.clone();
        v.push(self.log_sf);
        v.push(self.log_sn);
        v
    }

    fn from_flat(v: &[f64]) -> Self {
        let d = v.len() - 2;
        Hyper {
            log_ell: v[..d].to_vec(),
            log_sf: v[d],
            log_sn: v[d + 1],
        }
    }

    /// Signal variance `σ_f²`.
    pub fn sf2(&self) -> f64 {
        (2.0 * self.log_sf).exp()
    }

    /// Noise variance `σ_n²`.
    pub fn sn2(&self) -> f64 {
        (2.0 * self.log_sn).exp()
    }
}

/// How hyper-parameters are trained.
#[derive(Debug, Clone)]
pub struct Training {
    /// L-BFGS iterations per start.
    pub iterations: u64,
    /// Random restarts besides the data-derived (or previous) start.
    pub restarts: usize,
    /// Seed of the restarts' perturbations.
    pub seed: u64,
    /// Each length-scale stays within this factor of its input's standard deviation.
    pub length_ratio: f64,
    /// Upper bound of `σ_f / σ_n`.
    pub max_snr: f64,
    /// Above this many points the predictive posterior is FITC's.
    pub max_full: usize,
    /// FITC pseudo-inputs.
    pub pseudo_inputs: usize,
    /// Hyper-parameters are trained on at most this many points (a seeded
    /// random subset; the posterior still uses every point). Training is
    /// cubic in the points, so this caps its time as the data grow.
    pub max_train: usize,
}

impl Default for Training {
    fn default() -> Self {
        Training {
            iterations: 100,
            restarts: 2,
            seed: 0,
            length_ratio: 100.0,
            max_snr: 500.0,
            max_full: 250,
            pseudo_inputs: 150,
            max_train: usize::MAX,
        }
    }
}

/// Squared-exponential kernel matrix between the rows of `a` and of `b`.
pub fn kernel(a: &DMatrix<f64>, b: &DMatrix<f64>, hyp: &Hyper) -> DMatrix<f64> {
    let il: Vec<f64> = hyp.log_ell.iter().map(|l| (-l).exp()).collect();
    let sf2 = hyp.sf2();
    DMatrix::from_fn(a.nrows(), b.nrows(), |i, j| {
        let mut s = 0.0;
        for (d, w) in il.iter().enumerate() {
            let z = (a[(i, d)] - b[(j, d)]) * w;
            s += z * z;
        }
        sf2 * (-0.5 * s).exp()
    })
}

/// Cholesky factor of `k`, adding jitter to the diagonal until it is positive definite.
fn cholesky(k: &DMatrix<f64>, scale: f64) -> Option<nalgebra::Cholesky<f64, nalgebra::Dyn>> {
    if let Some(c) = k.clone().cholesky() {
        return Some(c);
    }
    let mut jitter = 1e-10 * scale.max(1e-12);
    while jitter < 1e-2 * scale.max(1e-12) {
        let kj = k + DMatrix::identity(k.nrows(), k.ncols()) * jitter;
        if let Some(c) = kj.cholesky() {
            return Some(c);
        }
        jitter *= 10.0;
    }
    None
}

/// Negative log marginal likelihood of one output and its gradient in log space
/// (without the barrier).
pub fn nlml(x: &DMatrix<f64>, y: &DVector<f64>, hyp: &Hyper) -> Option<(f64, Vec<f64>)> {
    let n = x.nrows();
    let d = x.ncols();
    let kf = kernel(x, x, hyp);
    let sn2 = hyp.sn2();
    let k = &kf + DMatrix::identity(n, n) * sn2;
    let chol = cholesky(&k, hyp.sf2())?;
    let alpha = chol.solve(y);
    let logdet: f64 = chol.l_dirty().diagonal().iter().map(|v| v.ln()).sum::<f64>() * 2.0;
    let value = 0.5 * y.dot(&alpha) + 0.5 * logdet + 0.5 * n as f64 * (2.0 * std::f64::consts::PI).ln();
    // W = α αᵀ − K⁻¹; d nlml = −½ tr(W dK).
    let w = &alpha * alpha.transpose() - chol.inverse();
    let il2: Vec<f64> = hyp.log_ell.iter().map(|l| (-2.0 * l).exp()).collect();
    let mut grad = vec![0.0; d + 2];
    for j in 0..n {
        for i in 0..n {
            let wk = w[(i, j)] * kf[(i, j)];
            if i != j {
                for (dd, g) in grad.iter_mut().take(d).enumerate() {
                    let z = x[(i, dd)] - x[(j, dd)];
                    *g -= 0.5 * wk * z * z * il2[dd];
                }
            }
            grad[d] -= wk;
        }
    }
    grad[d + 1] = -sn2 * w.trace();
    Some((value, grad))
}

/// Smooth barrier on the hyper-parameters and its gradient.
fn barrier(h: &[f64], log_std: &[f64], training: &Training) -> (f64, Vec<f64>) {
    const P: i32 = 30;
    let d = log_std.len();
    let mut value = 0.0;
    let mut grad = vec![0.0; h.len()];
    let lr = training.length_ratio.ln();
    for i in 0..d {
        let z = (h[i] - log_std[i]) / lr;
        value += z.powi(P);
        grad[i] += P as f64 * z.powi(P - 1) / lr;
    }
    let ls = training.max_snr.ln();
    let z = (h[d] - h[d + 1]) / ls;
    value += z.powi(P);
    grad[d] += P as f64 * z.powi(P - 1) / ls;
    grad[d + 1] -= P as f64 * z.powi(P - 1) / ls;
    (value, grad)
}

/// Trains one output's hyper-parameters from `starts`, keeping the best.
fn train_one(x: &DMatrix<f64>, y: &DVector<f64>, starts: &[Hyper], training: &Training) -> Hyper {
    let log_std: Vec<f64> = (0..x.ncols())
        .map(|d| {
            let c = x.column(d);
            let m = c.mean();
            let v = c.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (c.len().max(2) - 1) as f64;
            0.5 * v.max(1e-12).ln()
        })
        .collect();
    // Per data point, so that the first quasi-Newton step has a sensible length
    // whatever the data set's size.
    let n = x.nrows() as f64;
    let f = |h: &[f64]| -> Result<(f64, Vec<f64>), String> {
        if h.iter().any(|v| v.abs() > 30.0) {
            return Err("hyper-parameters out of range".into());
        }
        let hyp = Hyper::from_flat(h);
        let (v, mut g) = nlml(x, y, &hyp).ok_or("kernel matrix not positive definite")?;
        let (bv, bg) = barrier(h, &log_std, training);
        for (a, b) in g.iter_mut().zip(bg) {
            *a = (*a + b) / n;
        }
        Ok(((v + bv) / n, g))
    };
    let mut best: Option<(f64, Vec<f64>)> = None;
    for s in starts {
        if let Ok(m) = minimize(f, s.flat(), training.iterations)
            && best.as_ref().is_none_or(|(v, _)| m.value < *v)
        {
            best = Some((m.value, m.param));
        }
    }
    best.map(|(_, p)| Hyper::from_flat(&p))
        .unwrap_or_else(|| starts[0].clone())
}

/// The data-derived start: length-scales the inputs' spread, signal the targets'
/// spread, noise a tenth of it.
fn data_start(x: &DMatrix<f64>, y: &DVector<f64>) -> Hyper {
    let std = |c: Vec<f64>| {
        let m = c.iter().sum::<f64>() / c.len() as f64;
        (c.iter().map(|v| (v - m) * (v - m)).sum::<f64>() / (c.len().max(2) - 1) as f64)
            .sqrt()
            .max(1e-6)
    };
    let log_ell = (0..x.ncols())
        .map(|d| std(x.column(d).iter().copied().collect()).ln())
        .collect();
    let sy = std(y.iter().copied().collect());
    Hyper {
        log_ell,
        log_sf: sy.ln(),
        log_sn: (sy / 10.0).ln(),
    }
}

/// A posterior ready for prediction: `mean(x) = k(x)ᵀ β`, `var(x) = σ_f² − k(x)ᵀ K̃⁻¹ k(x)`,
/// with `k` taken against `centers` (the training inputs, or FITC's pseudo-inputs).
#[derive(Debug, Clone)]
pub struct Posterior {
    /// The centres the kernel is evaluated against (m × D).
    pub centers: DMatrix<f64>,
    /// One column of weights per output (m × E).
    pub beta: DMatrix<f64>,
    /// The matrix of the variance term per output (m × m each).
    pub ik: Vec<DMatrix<f64>>,
    /// Hyper-parameters per output.
    pub hyp: Vec<Hyper>,
}

/// A trained GP model: one GP per output dimension on shared inputs.
#[derive(Debug, Clone)]
pub struct Gp {
    /// Training inputs (n × D).
    pub x: DMatrix<f64>,
    /// Training targets (n × E).
    pub y: DMatrix<f64>,
    /// The trained hyper-parameters per output.
    pub hyp: Vec<Hyper>,
    /// The predictive posterior.
    pub posterior: Posterior,
}

impl Gp {
    /// Trains one GP per column of `y` on the rows of `x`. `previous` (from the last
    /// iteration) replaces the data-derived start when given.
    pub fn train(
        x: DMatrix<f64>,
        y: DMatrix<f64>,
        previous: Option<&[Hyper]>,
        training: &Training,
    ) -> Result<Gp, String> {
        if x.nrows() != y.nrows() || x.nrows() < 2 {
            return Err(format!(
                "a GP needs at least two points with targets ({} inputs, {} targets)",
                x.nrows(),
                y.nrows()
            ));
        }
        if x.iter().chain(y.iter()).any(|v| !v.is_finite()) {
            return Err("training data holds a value that is not finite".into());
        }
        let e = y.ncols();
        let (xt, yt) = training_subset(&x, &y, training.max_train, training.seed);
        let (x_train, y_train) = (xt.as_ref().unwrap_or(&x), yt.as_ref().unwrap_or(&y));
        let hyp: Vec<Hyper> = (0..e)
            .into_par_iter()
            .map(|a| {
                let (x, y) = (x_train, y_train);
                let ya: DVector<f64> = y.column(a).into_owned();
                let mut starts = vec![match previous.and_then(|p| p.get(a)) {
                    Some(h) if h.log_ell.len() == x.ncols() => h.clone(),
                    _ => data_start(x, &ya),
                }];
                let mut rng = ChaCha8Rng::seed_from_u64(training.seed ^ (a as u64).wrapping_mul(0x9e37_79b9));
                let base = data_start(x, &ya);
                for _ in 0..training.restarts {
                    let mut h = base.clone();
                    for l in &mut h.log_ell {
                        *l += 0.7 * rng.sample::<f64, _>(StandardNormal);
                    }
                    h.log_sn += 0.7 * rng.sample::<f64, _>(StandardNormal);
                    starts.push(h);
                }
                train_one(x, &ya, &starts, training)
            })
            .collect();
        let posterior = if x.nrows() > training.max_full {
            fitc(&x, &y, &hyp, training.pseudo_inputs.min(x.nrows()), training.seed)?
        } else {
            full(&x, &y, &hyp)?
        };
        Ok(Gp { x, y, hyp, posterior })
    }

    /// The predictive mean and (latent) variance of every output at one input.
    pub fn predict(&self, input: &[f64]) -> (Vec<f64>, Vec<f64>) {
        let p = &self.posterior;
        let x = DMatrix::from_row_slice(1, input.len(), input);
        let mut mean = Vec::new();
        let mut var = Vec::new();
        for (a, h) in p.hyp.iter().enumerate() {
            let k = kernel(&p.centers, &x, h);
            let k = k.column(0);
            mean.push(k.dot(&p.beta.column(a)));
            var.push(h.sf2() - (k.transpose() * &p.ik[a] * k)[(0, 0)]);
        }
        (mean, var)
    }
}

/// The exact posterior on all training points.
fn full(x: &DMatrix<f64>, y: &DMatrix<f64>, hyp: &[Hyper]) -> Result<Posterior, String> {
    let n = x.nrows();
    let mut beta = DMatrix::zeros(n, y.ncols());
    let mut ik = Vec::new();
    for (a, h) in hyp.iter().enumerate() {
        let k = kernel(x, x, h) + DMatrix::identity(n, n) * h.sn2();
        let chol = cholesky(&k, h.sf2()).ok_or("kernel matrix not positive definite")?;
        beta.set_column(a, &chol.solve(&y.column(a).into_owned()));
        ik.push(chol.inverse());
    }
    Ok(Posterior {
        centers: x.clone(),
        beta,
        ik,
        hyp: hyp.to_vec(),
    })
}

/// At most `max` rows of `x` and `y`, chosen at random (seeded, in their
/// original order); `None` when there are no more than `max`.
#[allow(clippy::type_complexity)]
fn training_subset(
    x: &DMatrix<f64>,
    y: &DMatrix<f64>,
    max: usize,
    seed: u64,
) -> (Option<DMatrix<f64>>, Option<DMatrix<f64>>) {
    let n = x.nrows();
    if n <= max.max(2) {
        return (None, None);
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5eed_5b5e);
    let mut idx: Vec<usize> = (0..n).collect();
    for i in 0..max {
        let j = rng.random_range(i..n);
        idx.swap(i, j);
    }
    let mut keep = idx[..max].to_vec();
    keep.sort_unstable();
    (Some(x.select_rows(&keep)), Some(y.select_rows(&keep)))
}

/// Farthest-point choice of `m` rows of `x`, in the metric of the mean inverse
/// length-scales, starting from a seeded random row.
fn pseudo_inputs(x: &DMatrix<f64>, hyp: &[Hyper], m: usize, seed: u64) -> DMatrix<f64> {
    let d = x.ncols();
    let w: Vec<f64> = (0..d)
        .map(|i| hyp.iter().map(|h| (-2.0 * h.log_ell[i]).exp()).sum::<f64>() / hyp.len() as f64)
        .collect();
    let dist = |i: usize, j: usize| (0..d).map(|k| (x[(i, k)] - x[(j, k)]).powi(2) * w[k]).sum::<f64>();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let first = rng.random_range(0..x.nrows());
    let mut chosen = vec![first];
    let mut nearest: Vec<f64> = (0..x.nrows()).map(|i| dist(i, first)).collect();
    while chosen.len() < m {
        let (next, _) = nearest
            .iter()
            .enumerate()
            .max_by(|a, b| a.1.total_cmp(b.1))
            .expect("points");
        chosen.push(next);
        for (i, v) in nearest.iter_mut().enumerate() {
            *v = v.min(dist(i, next));
        }
    }
    DMatrix::from_fn(m, d, |i, k| x[(chosen[i], k)])
}

/// FITC's posterior on `m` pseudo-inputs.
fn fitc(x: &DMatrix<f64>, y: &DMatrix<f64>, hyp: &[Hyper], m: usize, seed: u64) -> Result<Posterior, String> {
    let u = pseudo_inputs(x, hyp, m, seed);
    let mut beta = DMatrix::zeros(m, y.ncols());
    let mut ik = Vec::new();
    for (a, h) in hyp.iter().enumerate() {
        let kuu = kernel(&u, &u, h) + DMatrix::identity(m, m) * (1e-8 * h.sf2());
        let kuf = kernel(&u, x, h);
        let cuu = cholesky(&kuu, h.sf2()).ok_or("pseudo-input kernel not positive definite")?;
        let v = cuu.l().solve_lower_triangular(&kuf).ok_or("triangular solve failed")?;
        // Λ = diag(K_ff − Q_ff) + σ_n².
        let lambda: Vec<f64> = (0..x.nrows())
            .map(|i| (h.sf2() - v.column(i).norm_squared()).max(0.0) + h.sn2())
            .collect();
        let mut kuf_il = kuf.clone();
        for (i, l) in lambda.iter().enumerate() {
            kuf_il.column_mut(i).scale_mut(1.0 / l);
        }
        let amat = &kuu + &kuf_il * kuf.transpose();
        let ca = cholesky(&amat, h.sf2()).ok_or("FITC matrix not positive definite")?;
        beta.set_column(a, &ca.solve(&(&kuf_il * y.column(a))));
        ik.push(cuu.inverse() - ca.inverse());
    }
    Ok(Posterior {
        centers: u,
        beta,
        ik,
        hyp: hyp.to_vec(),
    })
}
