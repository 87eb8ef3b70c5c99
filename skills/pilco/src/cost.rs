//! The saturating cost of eq. (12), `c(s) = 1 - exp(-‖s - s*‖²_W / (2 σ_c²))`, its
//! expectation (eq. 8) and variance under a Gaussian state in closed form, and
//! weighted sums of such costs (eq. 15's `c_DLO + α c_robot`).

use crate::linalg::{eye, inv, logdet, vector};
use crate::moments::{Gaussian, indices};
use candle_core::{Device, Result, Tensor};
use serde::{Deserialize, Serialize};

/// One saturating cost term on some dimensions of the (augmented) state.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Saturating {
    /// The state dimensions the term reads.
    pub dims: Vec<usize>,
    /// The target on those dimensions.
    pub target: Vec<f64>,
    /// `W` on those dimensions, row-major (`dims.len()²` values).
    pub w: Vec<f64>,
    /// Width `σ_c`.
    pub width: f64,
    /// Weight of this term in the sum.
    pub weight: f64,
}

impl Saturating {
    /// Checks the sizes and values.
    pub fn check(&self, state_dim: usize) -> std::result::Result<(), String> {
        let k = self.dims.len();
        if let Some(d) = self.dims.iter().find(|&&d| d >= state_dim) {
            return Err(format!(
                "cost dimension {d} is outside the state (dimension {state_dim})"
            ));
        }
        if self.target.len() != k {
            return Err(format!(
                "the target has {} values for {k} cost dimensions",
                self.target.len()
            ));
        }
        if self.w.len() != k * k {
            return Err(format!(
                "W has {} values; {k} cost dimensions need {k}x{k} = {}",
                self.w.len(),
                k * k
            ));
        }
        if !(self.width > 0.0 && self.width.is_finite()) {
            return Err(format!("the cost width must be positive, got {}", self.width));
        }
        for i in 0..k {
            for j in 0..k {
                if (self.w[i * k + j] - self.w[j * k + i]).abs() > 1e-12 {
                    return Err("W must be symmetric".into());
                }
            }
            if self.w[i * k + i] < 0.0 {
                return Err("W must be positive semi-definite (a negative diagonal entry)".into());
            }
        }
        Ok(())
    }

    /// The cost at a known state.
    pub fn value(&self, s: &[f64]) -> f64 {
        let k = self.dims.len();
        let diff: Vec<f64> = self.dims.iter().zip(&self.target).map(|(&d, t)| s[d] - t).collect();
        let mut q = 0.0;
        for i in 0..k {
            for j in 0..k {
                q += diff[i] * self.w[i * k + j] * diff[j];
            }
        }
        1.0 - (-q / (2.0 * self.width * self.width)).exp()
    }

    /// `E[exp(-scale · ½ ‖s - s*‖²_T)]` with `T = W / σ_c²` under a Gaussian state.
    fn expected_similarity(&self, s: &Gaussian, scale: f64) -> Result<Tensor> {
        let k = self.dims.len();
        let sel = s.select(&indices(&self.dims)?)?;
        let t = (Tensor::from_slice(&self.w, (k, k), &Device::Cpu)? * (scale / (self.width * self.width)))?;
        let ist = (sel.cov.matmul(&t)? + eye(k)?)?;
        let s1 = t.matmul(&inv(&ist)?)?;
        let diff = (sel.mean - vector(&self.target)?)?.unsqueeze(1)?;
        let quad = diff.t()?.matmul(&s1)?.matmul(&diff)?.flatten_all()?.sum(0)?;
        ((quad * -0.5)? - (logdet(&ist)? * 0.5)?)?.exp()
    }

    /// Expected cost under a Gaussian state.
    pub fn expected_mean(&self, s: &Gaussian) -> Result<Tensor> {
        self.expected_similarity(s, 1.0)?.neg()? + 1.0
    }

    /// Expected cost and its variance under a Gaussian state.
    pub fn expected(&self, s: &Gaussian) -> Result<(Tensor, Tensor)> {
        let e1 = self.expected_similarity(s, 1.0)?;
        let e2 = self.expected_similarity(s, 2.0)?;
        let var = (e2 - e1.sqr()?)?;
        Ok(((e1.neg()? + 1.0)?, var))
    }
}

/// A weighted sum of saturating costs.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cost {
    /// The terms.
    pub terms: Vec<Saturating>,
}

impl Cost {
    /// The cost at a known state.
    pub fn value(&self, s: &[f64]) -> f64 {
        self.terms.iter().map(|t| t.weight * t.value(s)).sum()
    }

    /// Expected cost under a Gaussian state.
    pub fn expected_mean(&self, s: &Gaussian) -> Result<Tensor> {
        let mut mean = crate::moments::zero()?;
        for t in &self.terms {
            mean = (mean + (t.expected_mean(s)? * t.weight)?)?;
        }
        Ok(mean)
    }

    /// Expected cost and its variance under a Gaussian state. The variance of a sum
    /// adds the terms' variances (their correlation is neglected).
    pub fn expected(&self, s: &Gaussian) -> Result<(Tensor, Tensor)> {
        let mut mean = crate::moments::zero()?;
        let mut var = crate::moments::zero()?;
        for t in &self.terms {
            let (m, v) = t.expected(s)?;
            mean = (mean + (m * t.weight)?)?;
            var = (var + (v * (t.weight * t.weight))?)?;
        }
        Ok((mean, var))
    }
}
