//! The long-term cost `J(θ)` of eq. (2) by the cascade of one-step moment-matched
//! predictions (eq. 7), and its gradient (eq. 9) by reverse-mode autodiff through the
//! whole cascade.

use crate::cost::Cost;
use crate::gp::Gp;
use crate::linalg::{tensor, tr};
use crate::moments::{Covariance, Gaussian, GpTensors, Pairs, augment_trig, gp_moments, indices};

use crate::policy::{Policy, Prepared};
use candle_core::{Device, Result, Tensor, Var};
use serde::{Deserialize, Serialize};

/// What the learner is asked to control, in the learner's terms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Task {
    /// Dimension of the measured state `s`.
    pub state_dim: usize,
    /// State indices of angles: `sin` and `cos` of each are appended, in order, to
    /// form the augmented state `z` the policy, the dynamics and the cost read. With
    /// one angle the augmentation is exact; with several, the covariance between the
    /// features of different angles is the linearised one.
    pub angles: Vec<usize>,
    /// Indices of `z` the policy reads.
    pub policy_inputs: Vec<usize>,
    /// Indices of `z` the dynamics GP reads; the actions follow them.
    pub dynamics_inputs: Vec<usize>,
    /// Prediction horizon (steps).
    pub horizon: usize,
    /// Mean of the start state.
    pub start_mean: Vec<f64>,
    /// Covariance of the start state (row-major).
    pub start_cov: Vec<f64>,
    /// The cost on `z`.
    pub cost: Cost,
}

impl Task {
    /// Dimension of the augmented state.
    pub fn augmented_dim(&self) -> usize {
        self.state_dim + 2 * self.angles.len()
    }

    /// The augmented state of a known state.
    pub fn augment(&self, s: &[f64]) -> Vec<f64> {
        let mut z = s.to_vec();
        for &a in &self.angles {
            z.push(s[a].sin());
            z.push(s[a].cos());
        }
        z
    }

    /// The dynamics GP's input for a known state and action.
    pub fn gp_input(&self, s: &[f64], u: &[f64]) -> Vec<f64> {
        let z = self.augment(s);
        let mut x: Vec<f64> = self.dynamics_inputs.iter().map(|&i| z[i]).collect();
        x.extend_from_slice(u);
        x
    }

    /// The policy's input for a known state.
    pub fn policy_input(&self, s: &[f64]) -> Vec<f64> {
        let z = self.augment(s);
        self.policy_inputs.iter().map(|&i| z[i]).collect()
    }

    /// Checks the task's internal consistency.
    pub fn check(&self) -> std::result::Result<(), String> {
        let d = self.state_dim;
        let z = self.augmented_dim();
        if self.start_mean.len() != d || self.start_cov.len() != d * d {
            return Err(format!("the start state needs {d} means and {d}x{d} covariances"));
        }
        if let Some(a) = self.angles.iter().find(|&&a| a >= d) {
            return Err(format!("angle index {a} is outside the state"));
        }
        for (what, idx) in [("policy", &self.policy_inputs), ("dynamics", &self.dynamics_inputs)] {
            if let Some(i) = idx.iter().find(|&&i| i >= z) {
                return Err(format!(
                    "{what} input {i} is outside the augmented state (dimension {z})"
                ));
            }
        }
        for t in &self.cost.terms {
            t.check(z)?;
        }
        Ok(())
    }

    /// The start distribution.
    pub fn start(&self) -> Result<Gaussian> {
        Gaussian::new(&self.start_mean, &self.start_cov)
    }
}

/// The dynamics model's posterior as constant tensors, for the full output covariance.
pub fn dynamics_tensors(gp: &Gp) -> Result<GpTensors> {
    dynamics_tensors_with(gp, Covariance::Full)
}

/// The dynamics model's posterior as constant tensors, for the output covariance
/// `covariance`.
pub fn dynamics_tensors_with(gp: &Gp, covariance: Covariance) -> Result<GpTensors> {
    let p = &gp.posterior;
    let e = p.hyp.len();
    let n = p.centers.nrows();
    let d = p.centers.ncols();
    let il: Vec<f64> = p
        .hyp
        .iter()
        .flat_map(|h| h.log_ell.iter().map(|l| (-l).exp()))
        .collect();
    let mut ik = Vec::with_capacity(e * n * n);
    for m in &p.ik {
        ik.extend(m.transpose().iter().copied());
    }
    GpTensors {
        centers: tensor(&p.centers)?,
        beta: tensor(&p.beta.transpose())?,
        ik: Some(Tensor::from_vec(ik, (e, n, n), &Device::Cpu)?),
        il: Tensor::from_vec(il, (e, d), &Device::Cpu)?,
        log_sf2: Tensor::from_vec(
            p.hyp.iter().map(|h| 2.0 * h.log_sf).collect::<Vec<_>>(),
            e,
            &Device::Cpu,
        )?,
        pairs: Pairs::with(e, covariance)?,
        weights: None,
    }
    .with_constant_weights()
}

/// The predicted trajectory under a policy.
#[derive(Debug)]
pub struct Prediction {
    /// `J(θ)`, the sum of the expected costs of steps 1..=H.
    pub total: Tensor,
    /// Expected cost per step (1..=H) and its standard deviation.
    pub costs: Vec<(f64, f64)>,
    /// State beliefs per step (0..=H): mean and covariance (row-major).
    pub states: Vec<(Vec<f64>, Vec<f64>)>,
}

/// One step of the cascade: the state belief after applying the policy at `s`.
///
/// `z` is the augmented belief ([`augment`]); the result is the next (plain) state's.
pub fn step(task: &Task, dynamics: &GpTensors, policy: &Policy, prepared: &Prepared, z: &Gaussian) -> Result<Gaussian> {
    let ds = task.state_dim;
    let dz = z.dim()?;
    let s_mean = z.mean.narrow(0, 0, ds)?;
    let s_cov = z.cov.narrow(0, 0, ds)?.narrow(1, 0, ds)?;
    let pin = indices(&task.policy_inputs)?;
    let (mu, su, vu) = prepared.moments(&z.select(&pin)?)?;
    let czu = z.cov.index_select(&pin, 1)?.matmul(&vu)?; // cov(z, π̃)
    let bound = crate::linalg::vector(&policy.bound)?;
    let (mq, sq, gain) = policy.squash.moments(&Gaussian { mean: mu, cov: su }, &bound)?;
    let czq = czu.broadcast_mul(&gain.unsqueeze(0)?)?;
    let joint = z.join(&mq, &sq, &czq)?;
    let mut gin: Vec<usize> = task.dynamics_inputs.clone();
    gin.extend(dz..dz + policy.actions());
    let gin = indices(&gin)?;
    let pred = gp_moments(dynamics, &joint.select(&gin)?)?;
    let cjd = joint.cov.index_select(&gin, 1)?.matmul(&pred.v)?; // cov(joint, Δ)
    let csd = cjd.narrow(0, 0, ds)?;
    let mean = (s_mean + pred.mean)?;
    let cov = ((s_cov + pred.cov)? + (&csd + tr(&csd)?)?)?;
    let cov = ((&cov + tr(&cov)?)? * 0.5)?;
    Ok(Gaussian { mean, cov })
}

/// The augmented belief `z = [s, sin θ, cos θ, ...]` of a state belief.
pub fn augment(task: &Task, s: &Gaussian) -> Result<Gaussian> {
    let mut z = s.clone();
    for &a in &task.angles {
        z = augment_trig(&z, a)?;
    }
    Ok(z)
}

/// Predicts the whole horizon under `theta`.
pub fn predict(task: &Task, dynamics: &GpTensors, policy: &Policy, theta: &Tensor) -> Result<Prediction> {
    cascade(task, dynamics, policy, theta, true)
}

/// The cascade; the cost's spread is computed only when `spread` (the optimiser
/// needs only `J`).
fn cascade(task: &Task, dynamics: &GpTensors, policy: &Policy, theta: &Tensor, spread: bool) -> Result<Prediction> {
    let prepared = policy.prepare(theta)?;
    let start = task.start()?;
    let mut z = augment(task, &start)?;
    let mut total = crate::moments::zero()?;
    let mut costs = Vec::with_capacity(task.horizon);
    let mut states = Vec::with_capacity(task.horizon + 1);
    let record =
        |g: &Gaussian| -> Result<(Vec<f64>, Vec<f64>)> { Ok((g.mean.to_vec1()?, g.cov.flatten_all()?.to_vec1()?)) };
    if spread {
        states.push(record(&start)?);
    }
    for _ in 0..task.horizon {
        let s = step(task, dynamics, policy, &prepared, &z)?;
        z = augment(task, &s)?;
        if spread {
            let (m, v) = task.cost.expected(&z)?;
            costs.push((m.to_scalar::<f64>()?, v.to_scalar::<f64>()?.max(0.0).sqrt()));
            total = (total + m)?;
            states.push(record(&s)?);
        } else {
            total = (total + task.cost.expected_mean(&z)?)?;
        }
    }
    Ok(Prediction { total, costs, states })
}

/// `J(θ)` and `dJ/dθ` at the policy's parameters `params`.
pub fn value_and_gradient(
    task: &Task,
    dynamics: &GpTensors,
    policy: &Policy,
    params: &[f64],
) -> Result<(f64, Vec<f64>)> {
    let theta = Var::from_tensor(&crate::linalg::vector(params)?)?;
    let p = cascade(task, dynamics, policy, theta.as_tensor(), false)?;
    let grads = p.total.backward()?;
    let g = grads
        .get(theta.as_tensor())
        .map(|g| g.to_vec1::<f64>())
        .transpose()?
        .unwrap_or_else(|| vec![0.0; params.len()]);
    Ok((p.total.to_scalar::<f64>()?, g))
}
