//! The actor-critic of Section 3.2.3: a policy network of 19 inputs, two
//! hidden layers of 32 (tanh) and 2 outputs, the mean of a Gaussian over
//! the normalised tendon pulls with a learned, state-independent standard
//! deviation; a value network of the same shape with one output; and the
//! running normalisation of the inputs. Saved as one safetensors file.

use std::collections::HashMap;
use std::path::Path;

use candle_core::{DType, Device, Tensor, Var};
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::env::{ACT, OBS};

/// Width of the hidden layers (Section 3.2.3).
pub const HIDDEN: usize = 32;

/// What a checkpoint file says it is; checked when it is loaded.
pub const FORMAT: &str = "mission-ppo/1";

/// Errors loading, saving or running a policy.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    /// The checkpoint could not be read or written.
    #[error("{path}: {message}")]
    File {
        /// The file.
        path: String,
        /// What went wrong.
        message: String,
    },
    /// A tensor operation failed (a bug, not bad input).
    #[error("tensor: {0}")]
    Tensor(#[from] candle_core::Error),
}

/// A fully connected layer `y = x W + b` whose weights are trained.
#[derive(Debug)]
struct Layer {
    w: Var,
    b: Var,
}

impl Layer {
    /// Uniform in `+-gain / sqrt(inputs)`, bias 0, from the seeded generator.
    fn new(inputs: usize, outputs: usize, gain: f64, rng: &mut ChaCha8Rng) -> candle_core::Result<Self> {
        let bound = gain / (inputs as f64).sqrt();
        let w: Vec<f32> = (0..inputs * outputs)
            .map(|_| rng.random_range(-bound..bound) as f32)
            .collect();
        Ok(Self {
            w: Var::from_tensor(&Tensor::from_vec(w, (inputs, outputs), &Device::Cpu)?)?,
            b: Var::zeros(outputs, DType::F32, &Device::Cpu)?,
        })
    }

    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        x.matmul(self.w.as_tensor())?.broadcast_add(self.b.as_tensor())
    }
}

/// Three layers with tanh between them.
#[derive(Debug)]
struct Mlp([Layer; 3]);

impl Mlp {
    fn new(outputs: usize, out_gain: f64, rng: &mut ChaCha8Rng) -> candle_core::Result<Self> {
        Ok(Self([
            Layer::new(OBS, HIDDEN, 1.0, rng)?,
            Layer::new(HIDDEN, HIDDEN, 1.0, rng)?,
            Layer::new(HIDDEN, outputs, out_gain, rng)?,
        ]))
    }

    fn forward(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        let h = self.0[0].forward(x)?.tanh()?;
        let h = self.0[1].forward(&h)?.tanh()?;
        self.0[2].forward(&h)
    }

    fn vars(&self) -> impl Iterator<Item = &Var> {
        self.0.iter().flat_map(|l| [&l.w, &l.b])
    }
}

/// Running mean and variance of the observations (parallel Welford), so
/// the network sees inputs of unit scale: joint rates are of order 10,
/// positions of order 0.01.
#[derive(Debug, Clone, PartialEq)]
pub struct Normalizer {
    /// Mean of every input.
    pub mean: [f64; OBS],
    /// Variance of every input.
    pub var: [f64; OBS],
    /// Observations seen.
    pub count: f64,
}

impl Default for Normalizer {
    fn default() -> Self {
        Self {
            mean: [0.0; OBS],
            var: [1.0; OBS],
            count: 1e-4,
        }
    }
}

impl Normalizer {
    /// Folds a batch of observations into the statistics.
    pub fn update(&mut self, batch: &[[f32; OBS]]) {
        if batch.is_empty() {
            return;
        }
        let n = batch.len() as f64;
        for i in 0..OBS {
            let m = batch.iter().map(|o| f64::from(o[i])).sum::<f64>() / n;
            let v = batch.iter().map(|o| (f64::from(o[i]) - m).powi(2)).sum::<f64>() / n;
            let total = self.count + n;
            let d = m - self.mean[i];
            self.mean[i] += d * n / total;
            self.var[i] = (self.var[i] * self.count + v * n + d * d * self.count * n / total) / total;
        }
        self.count += n;
    }

    /// `(o - mean) / sqrt(var + 1e-8)`, clipped to `+-10`: an input that
    /// never changed (variance 0) maps to 0.
    pub fn apply(&self, o: &[f32; OBS]) -> [f32; OBS] {
        let mut out = [0.0f32; OBS];
        for i in 0..OBS {
            let z = (f64::from(o[i]) - self.mean[i]) / (self.var[i] + 1e-8).sqrt();
            out[i] = if self.var[i] < 1e-12 {
                0.0
            } else {
                z.clamp(-10.0, 10.0) as f32
            };
        }
        out
    }
}

/// What a checkpoint records besides the weights (its safetensors
/// header's `__metadata__`, one JSON string per key).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PolicyInfo {
    /// The condition it was trained on (a hand world name).
    pub condition: String,
    /// The training seed.
    pub seed: u64,
    /// MDP steps (0.01 s) of experience it was trained with.
    pub timesteps: u64,
    /// Mean cumulative cost of its last training episodes, once some ended.
    pub last_cost: Option<f64>,
}

/// The actor-critic. Its weights are candle variables: the trainer
/// updates them in place.
#[derive(Debug)]
pub struct Policy {
    pi: Mlp,
    vf: Mlp,
    log_std: Var,
    /// The input normalisation.
    pub norm: Normalizer,
    /// What it was trained on.
    pub info: PolicyInfo,
}

/// Batched outputs for a set of observations.
#[derive(Debug, Clone)]
pub struct Outputs {
    /// Action means, one row per observation.
    pub mean: Vec<[f32; ACT]>,
    /// State values.
    pub value: Vec<f32>,
}

fn batch(obs: &[[f32; OBS]]) -> candle_core::Result<Tensor> {
    let flat: Vec<f32> = obs.iter().flatten().copied().collect();
    Tensor::from_vec(flat, (obs.len(), OBS), &Device::Cpu)
}

impl Policy {
    /// A new, untrained policy: weights from `seed`, the output layer of
    /// the mean scaled down and its bias `hold`, so the first actions are
    /// about `hold` whatever the input (the trainer passes the pulls the
    /// start pinch was made with: the untrained policy holds the object,
    /// as MPPI's first nominal sequence does), and the standard deviation
    /// `exp(log_std)`.
    pub fn new(seed: u64, log_std: f64, hold: [f64; ACT]) -> Result<Self, PolicyError> {
        use rand::SeedableRng;
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let pi = Mlp::new(ACT, 0.01, &mut rng)?;
        pi.0[2]
            .b
            .set(&Tensor::from_vec(hold.map(|h| h as f32).to_vec(), ACT, &Device::Cpu)?)?;
        let vf = Mlp::new(1, 1.0, &mut rng)?;
        let log_std = Var::from_tensor(&Tensor::from_vec(vec![log_std as f32; ACT], ACT, &Device::Cpu)?)?;
        Ok(Self {
            pi,
            vf,
            log_std,
            norm: Normalizer::default(),
            info: PolicyInfo {
                condition: String::new(),
                seed,
                timesteps: 0,
                last_cost: None,
            },
        })
    }

    /// Every trained variable (for the optimiser).
    pub fn vars(&self) -> Vec<Var> {
        self.pi
            .vars()
            .chain(self.vf.vars())
            .chain(std::iter::once(&self.log_std))
            .cloned()
            .collect()
    }

    /// The actor's variables (with the log standard deviations) and the
    /// critic's.
    pub fn var_groups(&self) -> (Vec<Var>, Vec<Var>) {
        (
            self.pi.vars().chain(std::iter::once(&self.log_std)).cloned().collect(),
            self.vf.vars().cloned().collect(),
        )
    }

    /// Means of the action distribution for normalised inputs `x` (`[n, 19]`).
    pub fn mean_t(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        self.pi.forward(x)
    }

    /// Values for normalised inputs `x`, shape `[n]`.
    pub fn value_t(&self, x: &Tensor) -> candle_core::Result<Tensor> {
        self.vf.forward(x)?.squeeze(1)
    }

    /// The log standard deviations, shape `[2]`.
    pub fn log_std_t(&self) -> &Tensor {
        self.log_std.as_tensor()
    }

    /// The standard deviations.
    pub fn std(&self) -> Result<[f32; ACT], PolicyError> {
        let v: Vec<f32> = self.log_std.as_tensor().exp()?.to_vec1()?;
        Ok([v[0], v[1]])
    }

    /// Means and values for already normalised observations.
    pub fn outputs(&self, normalized: &[[f32; OBS]]) -> Result<Outputs, PolicyError> {
        let x = batch(normalized)?;
        let mean: Vec<Vec<f32>> = self.mean_t(&x)?.to_vec2()?;
        let value: Vec<f32> = self.value_t(&x)?.to_vec1()?;
        Ok(Outputs {
            mean: mean.into_iter().map(|m| [m[0], m[1]]).collect(),
            value,
        })
    }

    /// The deterministic action (the mean, clamped to `[-1, 1]`) for a raw
    /// observation: what the policy does when it is deployed.
    pub fn act(&self, obs: &[f32; OBS]) -> Result<[f64; ACT], PolicyError> {
        let out = self.outputs(&[self.norm.apply(obs)])?;
        Ok(out.mean[0].map(|m| f64::from(m).clamp(-1.0, 1.0)))
    }

    fn named(&self) -> Vec<(String, &Var)> {
        let mut v = Vec::new();
        for (net, mlp) in [("pi", &self.pi), ("vf", &self.vf)] {
            for (i, l) in mlp.0.iter().enumerate() {
                v.push((format!("{net}.{i}.weight"), &l.w));
                v.push((format!("{net}.{i}.bias"), &l.b));
            }
        }
        v.push(("pi.log_std".into(), &self.log_std));
        v
    }

    /// Writes the policy as a safetensors file: the weights (`pi.N.weight`
    /// `[in, out]`, `pi.N.bias`, `pi.log_std`, the same for `vf`) and the
    /// normalisation (`obs.mean`, `obs.var`, `f64`), with [`PolicyInfo`]
    /// and the format name in the header's metadata.
    pub fn save(&self, path: &Path) -> Result<(), PolicyError> {
        let file_err = |m: String| PolicyError::File {
            path: path.display().to_string(),
            message: m,
        };
        let mut data: Vec<(String, Vec<usize>, Vec<u8>)> = Vec::new();
        for (name, var) in self.named() {
            let t = var.as_tensor();
            let flat: Vec<f32> = t.flatten_all()?.to_vec1()?;
            data.push((
                name,
                t.dims().to_vec(),
                flat.iter().flat_map(|x| x.to_le_bytes()).collect(),
            ));
        }
        let mut dtypes = vec![safetensors::Dtype::F32; data.len()];
        for (name, v) in [("obs.mean", &self.norm.mean), ("obs.var", &self.norm.var)] {
            data.push((name.into(), vec![OBS], v.iter().flat_map(|x| x.to_le_bytes()).collect()));
            dtypes.push(safetensors::Dtype::F64);
        }
        let views = data
            .iter()
            .zip(dtypes)
            .map(|((n, shape, bytes), dtype)| {
                safetensors::tensor::TensorView::new(dtype, shape.clone(), bytes)
                    .map(|v| (n.clone(), v))
                    .map_err(|e| file_err(e.to_string()))
            })
            .collect::<Result<Vec<_>, _>>()?;
        let mut meta = HashMap::new();
        meta.insert("format".to_string(), FORMAT.to_string());
        meta.insert(
            "info".to_string(),
            serde_json::to_string(&self.info).map_err(|e| file_err(e.to_string()))?,
        );
        meta.insert("obs_count".to_string(), format!("{:?}", self.norm.count));
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir).map_err(|e| file_err(e.to_string()))?;
        }
        safetensors::serialize_to_file(views, Some(meta), path).map_err(|e| file_err(e.to_string()))
    }

    /// Reads a policy [`Policy::save`] wrote. A file that is missing, not
    /// safetensors, of another format or with a tensor of the wrong shape
    /// is an error naming the file and what is wrong.
    pub fn load(path: &Path) -> Result<Self, PolicyError> {
        let file_err = |m: String| PolicyError::File {
            path: path.display().to_string(),
            message: m,
        };
        let bytes = std::fs::read(path).map_err(|e| {
            file_err(format!(
                "{e} (train a policy with `cargo run --release -p ppo --bin ppo-train`)"
            ))
        })?;
        let (_, meta) = safetensors::SafeTensors::read_metadata(&bytes)
            .map_err(|e| file_err(format!("not a safetensors file: {e}")))?;
        let meta = meta.metadata().clone().unwrap_or_default();
        if meta.get("format").map(String::as_str) != Some(FORMAT) {
            return Err(file_err(format!(
                "not a policy checkpoint of format {FORMAT} (metadata `format` is {:?})",
                meta.get("format")
            )));
        }
        let info: PolicyInfo = serde_json::from_str(meta.get("info").map_or("", String::as_str))
            .map_err(|e| file_err(format!("metadata `info`: {e}")))?;
        let st = safetensors::SafeTensors::deserialize(&bytes).map_err(|e| file_err(e.to_string()))?;
        let view = |name: &str, dtype: safetensors::Dtype, shape: &[usize]| {
            let t = st
                .tensor(name)
                .map_err(|_| file_err(format!("tensor `{name}` is missing")))?;
            if t.dtype() != dtype || t.shape() != shape {
                return Err(file_err(format!(
                    "tensor `{name}` is {:?} {:?}, expected {dtype:?} {shape:?}",
                    t.dtype(),
                    t.shape()
                )));
            }
            Ok(t)
        };
        let read = |name: &str, shape: &[usize]| -> Result<Vec<f32>, PolicyError> {
            let t = view(name, safetensors::Dtype::F32, shape)?;
            Ok(t.data()
                .chunks_exact(4)
                .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                .collect())
        };
        let read64 = |name: &str| -> Result<Vec<f64>, PolicyError> {
            let t = view(name, safetensors::Dtype::F64, &[OBS])?;
            Ok(t.data()
                .chunks_exact(8)
                .map(|b| f64::from_le_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]]))
                .collect())
        };
        let mut p = Self::new(0, 0.0, [0.0; ACT])?;
        for (name, var) in p.named() {
            let shape = var.as_tensor().dims().to_vec();
            let v = read(&name, &shape)?;
            var.set(&Tensor::from_vec(v, shape, &Device::Cpu)?)?;
        }
        let mean = read64("obs.mean")?;
        let var = read64("obs.var")?;
        p.norm.mean.copy_from_slice(&mean);
        p.norm.var.copy_from_slice(&var);
        p.norm.count = meta.get("obs_count").and_then(|c| c.parse().ok()).unwrap_or(1.0);
        p.info = info;
        Ok(p)
    }
}
