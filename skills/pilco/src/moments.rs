//! Moment matching (eqs. 6-7): exact first and second moments of a GP's prediction
//! at a Gaussian input, and of the other maps of PILCO's cascade (sine squashing,
//! trigonometric augmentation), as differentiable candle expressions.
//!
//! The derivation follows Deisenroth's thesis (Section 2.3.2) and the published PILCO
//! code's conventions: `V = Σ⁻¹ cov(x, y)` is returned for the input-output covariance,
//! so that the covariance of any other variable jointly Gaussian with the input
//! follows by `cov(z, y) = cov(z, x) V`.

use crate::linalg::{eye, inv, logdet, tr};
use crate::second::{PairWeights, SecondMoments};
use candle_core::{DType, Device, Result, Tensor};
use serde::{Deserialize, Serialize};
use std::sync::Arc;

/// A Gaussian belief: mean (D) and covariance (D × D).
#[derive(Debug, Clone)]
pub struct Gaussian {
    /// Mean, shape `(D)`.
    pub mean: Tensor,
    /// Covariance, shape `(D, D)`.
    pub cov: Tensor,
}

impl Gaussian {
    /// A Gaussian from plain values (row-major covariance).
    pub fn new(mean: &[f64], cov: &[f64]) -> Result<Self> {
        let d = mean.len();
        Ok(Gaussian {
            mean: Tensor::from_slice(mean, d, &Device::Cpu)?,
            cov: Tensor::from_slice(cov, (d, d), &Device::Cpu)?,
        })
    }

    /// Its dimension.
    pub fn dim(&self) -> Result<usize> {
        self.mean.dim(0)
    }

    /// The marginal over `idx`.
    pub fn select(&self, idx: &Tensor) -> Result<Gaussian> {
        Ok(Gaussian {
            mean: self.mean.index_select(idx, 0)?,
            cov: self.cov.index_select(idx, 0)?.index_select(idx, 1)?,
        })
    }

    /// The joint of this Gaussian `x` and `y` with mean `my`, covariance `sy` and
    /// cross-covariance `c = cov(x, y)`.
    pub fn join(&self, my: &Tensor, sy: &Tensor, c: &Tensor) -> Result<Gaussian> {
        let mean = Tensor::cat(&[&self.mean, my], 0)?;
        let top = Tensor::cat(&[&self.cov, c], 1)?;
        let bottom = Tensor::cat(&[&tr(c)?, sy], 1)?;
        Ok(Gaussian {
            mean,
            cov: Tensor::cat(&[&top, &bottom], 0)?,
        })
    }
}

/// Index tensor from plain indices.
pub fn indices(idx: &[usize]) -> Result<Tensor> {
    let v: Vec<u32> = idx.iter().map(|&i| i as u32).collect();
    Tensor::from_vec(v, idx.len(), &Device::Cpu)
}

/// Which output covariance moment matching computes.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Covariance {
    /// The exact `E × E` covariance: `E(E+1)/2` output pairs.
    #[default]
    Full,
    /// A diagonal residual (after PILCO's `approxS`): `E` pairs instead of
    /// `E(E+1)/2` (21 instead of 231 for 21 outputs; 4-6 times less time per
    /// evaluation at the rope's sizes). The mean, the
    /// variances and the input-output covariance stay exact; the covariance between
    /// outputs is the part the input explains linearly, `Vᵀ S V`, and the rest of
    /// it (the correlation of the outputs' residuals) is dropped. Dropping all of
    /// the off-diagonal instead can make the joint belief of state and step
    /// indefinite after a few steps.
    Diagonal,
}

/// The unordered output pairs `a ≤ b` of `e` outputs (or only `a = b`), and the
/// constant maps between them and the full `e × e` matrix.
#[derive(Debug, Clone)]
pub struct Pairs {
    covariance: Covariance,
    a: Tensor,
    b: Tensor,
    diagonal: Tensor,
    /// `(e·e, p)`: the full matrix (flattened) from the pair values.
    to_full: Tensor,
    /// `(p, e)`: places a per-output value on that output's diagonal pair.
    to_diag: Tensor,
}

impl Pairs {
    /// All pairs of `e` outputs.
    pub fn new(e: usize) -> Result<Pairs> {
        Pairs::with(e, Covariance::Full)
    }

    /// The pairs of `e` outputs that `covariance` needs.
    pub fn with(e: usize, covariance: Covariance) -> Result<Pairs> {
        let mut a = Vec::new();
        let mut b = Vec::new();
        let mut diagonal = Vec::new();
        for i in 0..e {
            let last = match covariance {
                Covariance::Full => e,
                Covariance::Diagonal => i + 1,
            };
            for j in i..last {
                if i == j {
                    diagonal.push(a.len());
                }
                a.push(i);
                b.push(j);
            }
        }
        let p = a.len();
        let mut to_full = vec![0.0; e * e * p];
        for k in 0..p {
            to_full[(a[k] * e + b[k]) * p + k] = 1.0;
            to_full[(b[k] * e + a[k]) * p + k] = 1.0;
        }
        let mut to_diag = vec![0.0; p * e];
        for (i, &k) in diagonal.iter().enumerate() {
            to_diag[k * e + i] = 1.0;
        }
        Ok(Pairs {
            covariance,
            a: indices(&a)?,
            b: indices(&b)?,
            diagonal: indices(&diagonal)?,
            to_full: Tensor::from_vec(to_full, (e * e, p), &Device::Cpu)?,
            to_diag: Tensor::from_vec(to_diag, (p, e), &Device::Cpu)?,
        })
    }
}

/// A GP posterior (or an RBF network) as tensors.
#[derive(Debug, Clone)]
pub struct GpTensors {
    /// Centres (n, D).
    pub centers: Tensor,
    /// Weights per output (E, n).
    pub beta: Tensor,
    /// The variance term's matrix per output (E, n, n); `None` for a deterministic
    /// function (an RBF policy), whose prediction carries no model uncertainty.
    pub ik: Option<Tensor>,
    /// Inverse length-scales per output (E, D).
    pub il: Tensor,
    /// `log σ_f²` per output (E).
    pub log_sf2: Tensor,
    /// Output pairs.
    pub pairs: Pairs,
    /// When `beta` and `ik` are constants (a trained model), the same values for
    /// the fused second-moment operation.
    pub weights: Option<Arc<PairWeights>>,
}

impl GpTensors {
    /// Fixes `beta` and `ik` as constants of the fused second-moment operation.
    pub fn with_constant_weights(mut self) -> Result<Self> {
        let beta = self.beta.to_vec2::<f64>()?;
        let n = self.centers.dim(0)?;
        let ik = match &self.ik {
            Some(t) => Some(t.to_vec3::<f64>()?),
            None => None,
        };
        let pa = self.pairs.a.to_vec1::<u32>()?;
        let pb = self.pairs.b.to_vec1::<u32>()?;
        let mut w = PairWeights {
            beta_a: Vec::new(),
            beta_b: Vec::new(),
            ik: Vec::new(),
            n,
        };
        for (&a, &b) in pa.iter().zip(&pb) {
            w.beta_a.extend(&beta[a as usize]);
            w.beta_b.extend(&beta[b as usize]);
            w.ik.push(match (&ik, a == b) {
                (Some(ik), true) => Some(ik[a as usize].iter().flatten().copied().collect()),
                _ => None,
            });
        }
        self.weights = Some(Arc::new(w));
        Ok(self)
    }
}

/// A prediction at a Gaussian input.
#[derive(Debug, Clone)]
pub struct Prediction {
    /// Mean (E).
    pub mean: Tensor,
    /// Covariance (E, E).
    pub cov: Tensor,
    /// `Σ_x⁻¹ cov(x, y)`, (D, E).
    pub v: Tensor,
}

/// The moments of a GP's prediction at `x ~ N(m, S)`: the exact mean, the full
/// output covariance (with the expected model variance when `g.ik` is given) and
/// the input-output covariance.
pub fn gp_moments(g: &GpTensors, x: &Gaussian) -> Result<Prediction> {
    let (_, d) = g.centers.dims2()?;
    let m = &x.mean;
    let s = &x.cov;
    let inp = g.centers.broadcast_sub(&m.unsqueeze(0)?)?; // (n, d): ν
    let il = &g.il; // (e, d)
    let inn = inp.unsqueeze(0)?.broadcast_mul(&il.unsqueeze(1)?)?; // (e, n, d): ν Λ^-½
    let b = s
        .unsqueeze(0)?
        .broadcast_mul(&il.unsqueeze(2)?)?
        .broadcast_mul(&il.unsqueeze(1)?)?
        .broadcast_add(&eye(d)?)?; // Λ^-½ S Λ^-½ + I
    let binv = inv(&b)?;
    let ldb = logdet(&b)?; // (e)
    let t = inn.matmul(&binv)?; // (e, n, d)
    let l = ((&inn * &t)?.sum(2)? * -0.5)?.exp()?; // (e, n)
    let lb = (l * &g.beta)?; // (e, n)
    let sf2 = g.log_sf2.exp()?;
    let c = (&sf2 * (ldb * -0.5)?.exp()?)?; // (e)
    let mean = (lb.sum(1)? * &c)?;
    let tl = t.broadcast_mul(&il.unsqueeze(1)?)?; // (S + Λ)^-1 ν, (e, n, d)
    let v = tr(&tl)?
        .matmul(&lb.unsqueeze(2)?)?
        .squeeze(2)?
        .broadcast_mul(&c.unsqueeze(1)?)?; // (e, d)
    let v = tr(&v)?;

    let pairs = &g.pairs;
    let il2 = il.sqr()?;
    let ii = inp.unsqueeze(0)?.broadcast_mul(&il2.unsqueeze(1)?)?; // (e, n, d): ν Λ^-1
    let k = g.log_sf2.unsqueeze(1)?.broadcast_sub(&(inn.sqr()?.sum(2)? * 0.5)?)?; // log k(x_i, m), (e, n)
    let il2a = il2.index_select(&pairs.a, 0)?;
    let il2b = il2.index_select(&pairs.b, 0)?;
    let r = s
        .unsqueeze(0)?
        .broadcast_mul(&(il2a + il2b)?.unsqueeze(1)?)?
        .broadcast_add(&eye(d)?)?; // S(Λa^-1 + Λb^-1) + I
    let rinv = inv(&r)?;
    let ldr = logdet(&r)?; // (p)
    let q = (rinv.broadcast_matmul(s)? * 0.5)?; // R^-1 S / 2, (p, d, d)
    let iia = ii.index_select(&pairs.a, 0)?; // (p, n, d)
    let iib = ii.index_select(&pairs.b, 0)?;
    let aq = iia.matmul(&q)?;
    let t1 = (&aq * &iia)?.sum(2)?; // (p, n)
    let t2 = (iib.matmul(&q)? * &iib)?.sum(2)?;
    let ka = k.index_select(&pairs.a, 0)?;
    let kb = k.index_select(&pairs.b, 0)?;
    let scale = (ldr * -0.5)?.exp()?; // 1/sqrt|R|, (p)
    let mut second = if let Some(w) = &g.weights {
        let r = Tensor::stack(&[(t1 + ka)?, (t2 + kb)?], 1)?; // (p, 2, n)
        let fused = aq
            .contiguous()?
            .apply_op3(&iib.contiguous()?, &r, SecondMoments::new(w.clone()))?; // (p, 2)
        let mut second = (fused.narrow(1, 0, 1)?.squeeze(1)?.contiguous()? * &scale)?;
        if g.ik.is_some() {
            let trace = fused
                .narrow(1, 1, 1)?
                .squeeze(1)?
                .contiguous()?
                .index_select(&pairs.diagonal, 0)?;
            let expected_var = (&sf2 - (trace * scale.index_select(&pairs.diagonal, 0)?)?)?;
            second = (second + pairs.to_diag.matmul(&expected_var.unsqueeze(1)?)?.squeeze(1)?)?;
        }
        second
    } else {
        let cross = (aq.matmul(&tr(&iib)?)? * 2.0)?; // (p, n, n)
        let big_l = cross
            .broadcast_add(&(t1 + ka)?.unsqueeze(2)?)?
            .broadcast_add(&(t2 + kb)?.unsqueeze(1)?)?
            .exp()?; // (p, n, n), without the 1/sqrt|R| factor
        let ba = g.beta.index_select(&pairs.a, 0)?.unsqueeze(1)?; // (p, 1, n)
        let bb = g.beta.index_select(&pairs.b, 0)?.unsqueeze(2)?; // (p, n, 1)
        let mut second = (ba.matmul(&big_l)?.matmul(&bb)?.flatten_all()? * &scale)?; // E[f_a f_b] (p)
        if let Some(ik) = &g.ik {
            let ld = big_l.index_select(&pairs.diagonal, 0)?; // (e, n, n)
            let trace = (ik * ld)?.sum((1, 2))?; // tr(K̃⁻¹ Q_aa) / scale
            let expected_var = (&sf2 - (trace * scale.index_select(&pairs.diagonal, 0)?)?)?;
            second = (second + pairs.to_diag.matmul(&expected_var.unsqueeze(1)?)?.squeeze(1)?)?;
        }
        second
    };
    second = second.contiguous()?;
    let e = mean.dim(0)?;
    let full = pairs.to_full.matmul(&second.unsqueeze(1)?)?.reshape((e, e))?;
    let outer = mean.unsqueeze(1)?.broadcast_mul(&mean.unsqueeze(0)?)?;
    let cov = match pairs.covariance {
        Covariance::Full => (full - outer)?,
        Covariance::Diagonal => {
            // The part explained linearly by the input, Vᵀ S V, is kept whole (it is
            // what keeps the joint belief of input and output positive semi-definite
            // with the cross-covariance S V); only the residual is made diagonal.
            let explained = tr(&v)?.matmul(s)?.matmul(&v)?;
            let residual = ((full - outer)? - &explained)?.broadcast_mul(&eye(e)?)?.relu()?;
            (explained + residual)?
        }
    };
    Ok(Prediction { mean, cov, v })
}

/// Moments of `e ⊙ sin(u)` for `u ~ N(m, S)`: mean, covariance, and the gain `g`
/// with `cov(z, e sin u) = cov(z, u) diag(g)` for any `z` jointly Gaussian with `u`.
pub fn squash_sin(u: &Gaussian, bound: &Tensor) -> Result<(Tensor, Tensor, Tensor)> {
    let m = &u.mean;
    let s = &u.cov;
    let dg = diag(s)?; // (f)
    let half = (&dg * -0.5)?.exp()?;
    let mean = ((bound * &half)? * m.sin()?)?;
    let lq = (dg.unsqueeze(1)?.broadcast_add(&dg.unsqueeze(0)?)? * -0.5)?; // (f, f)
    let mi = m.unsqueeze(1)?;
    let mj = m.unsqueeze(0)?;
    let diff = mi.broadcast_sub(&mj)?.cos()?;
    let sum = mi.broadcast_add(&mj)?.cos()?;
    let ess = (((&lq + s)?.exp()? * diff)? - ((&lq - s)?.exp()? * sum)?)? * 0.5;
    let bb = bound.unsqueeze(1)?.broadcast_mul(&bound.unsqueeze(0)?)?;
    let cov = ((ess? * bb)? - mean.unsqueeze(1)?.broadcast_mul(&mean.unsqueeze(0)?)?)?;
    let gain = ((bound * half)? * m.cos()?)?;
    Ok((mean, cov, gain))
}

/// Moments of PILCO's saturation `e ⊙ (9 sin u + sin 3u) / 8` for `u ~ N(m, S)`, a
/// third-order Fourier series of a hard clip: it reaches its bound `e` at `u = π/2`
/// with zero slope and curvature, so a policy can hold a saturated action over a
/// wider range of `u` than `e sin u` allows. Same outputs as [`squash_sin`]: the
/// covariance with any jointly Gaussian `z` is still `cov(z, u) diag(g)`, by Stein's
/// lemma, with `g = e (9 E[cos u] + 3 E[cos 3u]) / 8`.
pub fn squash_sat(u: &Gaussian, bound: &Tensor) -> Result<(Tensor, Tensor, Tensor)> {
    let f = u.mean.dim(0)?;
    // [u, 3u] is Gaussian; squash it by sines with bounds [9e/8, e/8] and add halves.
    let mean = Tensor::cat(&[&u.mean, &(&u.mean * 3.0)?], 0)?;
    let top = Tensor::cat(&[&u.cov, &(&u.cov * 3.0)?], 1)?;
    let bottom = Tensor::cat(&[&(&u.cov * 3.0)?, &(&u.cov * 9.0)?], 1)?;
    let cov = Tensor::cat(&[&top, &bottom], 0)?;
    let bounds = Tensor::cat(&[&(bound * (9.0 / 8.0))?, &(bound * (1.0 / 8.0))?], 0)?;
    let (m2, s2, g2) = squash_sin(&Gaussian { mean, cov }, &bounds)?;
    let fold = Tensor::cat(&[&eye(f)?, &eye(f)?], 1)?; // (f, 2f)
    let m = fold.matmul(&m2.unsqueeze(1)?)?.squeeze(1)?;
    let s = fold.matmul(&s2)?.matmul(&fold.t()?)?;
    let gain = (g2.narrow(0, 0, f)? + (g2.narrow(0, f, f)? * 3.0)?)?;
    Ok((m, s, gain))
}

/// The diagonal of a square matrix as a vector.
pub fn diag(s: &Tensor) -> Result<Tensor> {
    let n = s.dim(0)?;
    (s * eye(n)?)?.sum(1)
}

/// Appends `sin θ` and `cos θ` of the angle at `index` to the Gaussian, with exact
/// moments and cross-covariances.
pub fn augment_trig(x: &Gaussian, index: usize) -> Result<Gaussian> {
    let mu = x.mean.narrow(0, index, 1)?; // (1)
    let var = x.cov.narrow(0, index, 1)?.narrow(1, index, 1)?.squeeze(1)?; // (1)
    let e1 = (&var * -0.5)?.exp()?;
    let e2 = (&var * -2.0)?.exp()?;
    let ms = (&e1 * mu.sin()?)?;
    let mc = (&e1 * mu.cos()?)?;
    let two = (&mu * 2.0)?;
    let c2 = (&e2 * two.cos()?)?;
    let s2 = (&e2 * two.sin()?)?;
    let vss = ((c2.neg()? + 1.0)? * 0.5 - ms.sqr()?)?;
    let vcc = ((c2 + 1.0)? * 0.5 - mc.sqr()?)?;
    let vsc = ((s2 * 0.5)? - (&ms * &mc)?)?;
    let sy = Tensor::cat(&[&vss, &vsc, &vsc, &vcc], 0)?.reshape((2, 2))?;
    let gain = Tensor::cat(&[&mc, &ms.neg()?], 0)?.unsqueeze(0)?; // (1, 2)
    let c = x.cov.narrow(1, index, 1)?.broadcast_mul(&gain)?; // (d, 2)
    x.join(&Tensor::cat(&[&ms, &mc], 0)?, &sy, &c)
}

/// A zero scalar tensor.
pub fn zero() -> Result<Tensor> {
    Tensor::zeros((), DType::F64, &Device::Cpu)
}
