//! Policies (linear and RBF network), each followed by PILCO's sine squashing so that
//! every action stays within its bound: `u = e ⊙ sin(π̃(x))`, or PILCO's flatter
//! sine saturation `e ⊙ (9 sin π̃ + sin 3π̃) / 8`.
//!
//! A policy's parameters are one flat vector, so that the optimiser and the
//! autodiff graph see a single variable.

use crate::linalg::{eye, inv, tr, vector};
use crate::moments::{Gaussian, GpTensors, Pairs, gp_moments, squash_sat, squash_sin};
use candle_core::{Device, Result, Tensor};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};

/// Noise variance of the RBF network's interpolation (PILCO's `σ_n = 0.01` of a unit
/// signal): it keeps the centres' kernel matrix well conditioned.
const RBF_NOISE: f64 = 1e-4;

/// The family of a policy.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum Kind {
    /// `π̃(x) = W x + b`.
    Linear,
    /// `π̃_a(x) = Σ_i β_ai exp(-½ (x - c_i)ᵀ Λ_a⁻¹ (x - c_i))`, a GP mean on
    /// `centers` pseudo-training points whose inputs, targets and length-scales are
    /// the parameters.
    Rbf {
        /// Number of basis functions.
        centers: usize,
    },
}

/// How the policy's output is squashed into its bounds.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub enum Squash {
    /// `e sin(u)`.
    #[default]
    Sin,
    /// `e (9 sin u + sin 3u) / 8` (PILCO's `gSat`): flat at the bound, closer to a clip.
    Sat,
}

impl Squash {
    /// The squashed value of one pre-squash output `u` with bound `e`.
    pub fn apply(self, u: f64, e: f64) -> f64 {
        match self {
            Squash::Sin => e * u.sin(),
            Squash::Sat => e * (9.0 * u.sin() + (3.0 * u).sin()) / 8.0,
        }
    }

    /// Moments of the squashed output (see [`squash_sin`] and [`squash_sat`]).
    pub fn moments(self, u: &Gaussian, bound: &Tensor) -> Result<(Tensor, Tensor, Tensor)> {
        match self {
            Squash::Sin => squash_sin(u, bound),
            Squash::Sat => squash_sat(u, bound),
        }
    }
}

/// A squashed policy and its parameters.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Policy {
    /// Its family.
    pub kind: Kind,
    /// Input (state feature) dimension.
    pub inputs: usize,
    /// Action bounds `e` (one per action): actions lie in `[-e, e]`.
    pub bound: Vec<f64>,
    /// The flat parameter vector.
    pub params: Vec<f64>,
    /// The squashing function.
    #[serde(default)]
    pub squash: Squash,
}

fn gauss(rng: &mut ChaCha8Rng) -> f64 {
    Distribution::<f64>::sample(&StandardNormal, rng)
}

impl Policy {
    /// A linear policy with small random weights.
    pub fn linear(inputs: usize, bound: Vec<f64>, seed: u64) -> Policy {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let f = bound.len();
        let mut params: Vec<f64> = (0..f * inputs).map(|_| 0.1 * gauss(&mut rng)).collect();
        params.extend(std::iter::repeat_n(0.0, f));
        Policy {
            kind: Kind::Linear,
            inputs,
            bound,
            params,
            squash: Squash::Sin,
        }
    }

    /// An RBF policy: centres drawn around `mean` with standard deviations `spread`,
    /// targets small and random, length-scales `ell` (one per input).
    pub fn rbf(centers: usize, bound: Vec<f64>, mean: &[f64], spread: &[f64], ell: &[f64], seed: u64) -> Policy {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let d = mean.len();
        let f = bound.len();
        let mut params = Vec::with_capacity(centers * (d + f) + f * d);
        for _ in 0..centers {
            for k in 0..d {
                params.push(mean[k] + spread[k] * gauss(&mut rng));
            }
        }
        for _ in 0..centers * f {
            params.push(0.1 * gauss(&mut rng));
        }
        for _ in 0..f {
            params.extend(ell.iter().map(|l| l.ln()));
        }
        Policy {
            kind: Kind::Rbf { centers },
            inputs: d,
            bound,
            params,
            squash: Squash::Sin,
        }
    }

    /// The same policy with another squashing function.
    pub fn with_squash(mut self, squash: Squash) -> Policy {
        self.squash = squash;
        self
    }

    /// Number of actions.
    pub fn actions(&self) -> usize {
        self.bound.len()
    }

    /// The parameters as a tensor (to wrap in a `Var` for gradients).
    pub fn theta(&self) -> Result<Tensor> {
        vector(&self.params)
    }

    /// The RBF network as GP tensors from the flat parameters.
    fn network(&self, theta: &Tensor, centers: usize) -> Result<GpTensors> {
        let (d, f) = (self.inputs, self.actions());
        let c = theta.narrow(0, 0, centers * d)?.reshape((centers, d))?;
        let y = theta.narrow(0, centers * d, centers * f)?.reshape((centers, f))?;
        let log_ell = theta.narrow(0, centers * (d + f), f * d)?.reshape((f, d))?;
        let il = log_ell.neg()?.exp()?;
        let diff = c.unsqueeze(1)?.broadcast_sub(&c.unsqueeze(0)?)?; // (n, n, d)
        let il2 = il.sqr()?.unsqueeze(1)?.unsqueeze(1)?; // (f, 1, 1, d)
        let k = (diff.sqr()?.unsqueeze(0)?.broadcast_mul(&il2)?.sum(3)? * -0.5)?.exp()?; // (f, n, n)
        let k = k.broadcast_add(&(eye(centers)? * RBF_NOISE)?)?;
        let beta = inv(&k)?.matmul(&tr(&y)?.unsqueeze(2)?)?.squeeze(2)?; // (f, n)
        Ok(GpTensors {
            centers: c,
            beta,
            ik: None,
            il,
            log_sf2: Tensor::zeros(f, candle_core::DType::F64, &Device::Cpu)?,
            pairs: Pairs::new(f)?,
            weights: None,
        })
    }

    /// The policy's tensors from its parameters, built once per prediction.
    pub fn prepare(&self, theta: &Tensor) -> Result<Prepared> {
        let (d, f) = (self.inputs, self.actions());
        Ok(match self.kind {
            Kind::Linear => Prepared::Linear {
                w: theta.narrow(0, 0, f * d)?.reshape((f, d))?,
                b: theta.narrow(0, f * d, f)?,
            },
            Kind::Rbf { centers } => Prepared::Rbf(self.network(theta, centers)?),
        })
    }

    /// The (squashed) action at a known input.
    pub fn act(&self, x: &[f64]) -> Result<Vec<f64>> {
        let prepared = self.prepare(&self.theta()?)?;
        let d = self.inputs;
        let g = Gaussian {
            mean: vector(x)?,
            cov: Tensor::zeros((d, d), candle_core::DType::F64, &Device::Cpu)?,
        };
        let (mean, _, _) = prepared.moments(&g)?;
        let mean = mean.to_vec1::<f64>()?;
        Ok(mean
            .iter()
            .zip(&self.bound)
            .map(|(m, e)| self.squash.apply(*m, *e))
            .collect())
    }
}

/// A policy's parameters as the tensors its moments are computed from.
#[derive(Debug, Clone)]
pub enum Prepared {
    /// `W` (F × D) and `b` (F).
    Linear {
        /// Weights.
        w: Tensor,
        /// Offsets.
        b: Tensor,
    },
    /// The RBF network as a deterministic GP.
    Rbf(GpTensors),
}

impl Prepared {
    /// The unsquashed policy's moments at a Gaussian input: mean, covariance and
    /// `Σ⁻¹ cov(x, π̃(x))`.
    pub fn moments(&self, x: &Gaussian) -> Result<(Tensor, Tensor, Tensor)> {
        match self {
            Prepared::Linear { w, b } => {
                let mean = (w.matmul(&x.mean.unsqueeze(1)?)?.squeeze(1)? + b)?;
                let cov = w.matmul(&x.cov)?.matmul(&tr(w)?)?;
                Ok((mean, cov, tr(w)?))
            }
            Prepared::Rbf(net) => {
                let p = gp_moments(net, x)?;
                Ok((p.mean, p.cov, p.v))
            }
        }
    }
}
