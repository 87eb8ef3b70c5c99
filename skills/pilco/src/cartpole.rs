//! Cart-pole swing-up, PILCO's standard benchmark: the ODE of the published
//! experiment (cart 0.5 kg, pole 0.5 kg and 0.5 m, friction 0.1 N s/m, force within
//! ±10 N, 0.1 s steps), integrated by RK4, and the task PILCO learns on it.
//!
//! State `[x, ẋ, θ̇, θ]`, θ = 0 hanging and π upright; the pole's tip is at
//! `(x + l sin θ, -l cos θ)`.

use crate::cascade::Task;
use crate::cost::{Cost, Saturating};
use crate::gp::Training;
use crate::learn::{Env, Settings};
use crate::policy::{Policy, Squash};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};

/// Pole length (m).
pub const POLE: f64 = 0.5;
const POLE_MASS: f64 = 0.5;
const CART_MASS: f64 = 0.5;
const FRICTION: f64 = 0.1;
const GRAVITY: f64 = 9.82;
/// Control period (s).
pub const DT: f64 = 0.1;
/// Force bound (N).
pub const MAX_FORCE: f64 = 10.0;
/// RK4 sub-steps per control period.
const SUBSTEPS: usize = 10;

/// Time derivative of the state under force `u`.
pub fn derivative(z: &[f64; 4], u: f64) -> [f64; 4] {
    let (l, m, mc, b, g) = (POLE, POLE_MASS, CART_MASS, FRICTION, GRAVITY);
    let (s, c) = z[3].sin_cos();
    let dx = z[1];
    let w = z[2];
    let acc =
        (2.0 * m * l * w * w * s + 3.0 * m * g * s * c + 4.0 * u - 4.0 * b * dx) / (4.0 * (mc + m) - 3.0 * m * c * c);
    let alpha = (-3.0 * m * l * w * w * s * c - 6.0 * (mc + m) * g * s - 6.0 * (u - b * dx) * c)
        / (4.0 * l * (m + mc) - 3.0 * m * l * c * c);
    [dx, acc, alpha, w]
}

/// One control period under a constant force.
pub fn advance(z: &[f64; 4], u: f64) -> [f64; 4] {
    let h = DT / SUBSTEPS as f64;
    let mut z = *z;
    let add = |a: &[f64; 4], k: &[f64; 4], f: f64| std::array::from_fn::<f64, 4, _>(|i| a[i] + f * k[i]);
    for _ in 0..SUBSTEPS {
        let k1 = derivative(&z, u);
        let k2 = derivative(&add(&z, &k1, h / 2.0), u);
        let k3 = derivative(&add(&z, &k2, h / 2.0), u);
        let k4 = derivative(&add(&z, &k3, h), u);
        z = std::array::from_fn(|i| z[i] + h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    }
    z
}

/// Distance from the pole's tip to the upright target above the origin.
pub fn tip_distance(s: &[f64]) -> f64 {
    let tx = s[0] + POLE * s[3].sin();
    let ty = -POLE * s[3].cos();
    (tx * tx + (ty - POLE).powi(2)).sqrt()
}

/// Whether an episode ends swung up: the tip within 0.1 m of the target for its last second.
pub fn swung_up(states: &[Vec<f64>]) -> bool {
    let last = (1.0 / DT).round() as usize;
    states.len() > last && states[states.len() - last..].iter().all(|s| tip_distance(s) < 0.1)
}

/// The simulated cart-pole with measurement noise.
#[derive(Debug, Clone)]
pub struct CartPole {
    state: [f64; 4],
    rng: ChaCha8Rng,
    start_std: f64,
    noise: Normal<f64>,
}

impl CartPole {
    /// A cart-pole whose episodes start hanging at rest (perturbed with standard
    /// deviation 0.1 per state value) and whose observations carry Gaussian noise of
    /// standard deviation `noise`.
    pub fn new(seed: u64, noise: f64) -> CartPole {
        CartPole {
            state: [0.0; 4],
            rng: ChaCha8Rng::seed_from_u64(seed),
            start_std: 0.1,
            noise: Normal::new(0.0, noise.max(0.0)).expect("a valid deviation"),
        }
    }

    fn observe(&mut self) -> Vec<f64> {
        self.state
            .iter()
            .map(|v| v + self.noise.sample(&mut self.rng))
            .collect()
    }
}

impl Env for CartPole {
    type Error = String;

    fn reset(&mut self) -> Result<Vec<f64>, String> {
        let n = Normal::new(0.0, self.start_std).map_err(|e| e.to_string())?;
        self.state = std::array::from_fn(|_| n.sample(&mut self.rng));
        Ok(self.observe())
    }

    fn step(&mut self, action: &[f64]) -> Result<Vec<f64>, String> {
        let u = action.first().copied().unwrap_or(0.0).clamp(-MAX_FORCE, MAX_FORCE);
        self.state = advance(&self.state, u);
        Ok(self.observe())
    }
}

/// PILCO's cart-pole task: 4 s horizon, the saturating cost of the tip's distance to
/// the upright target (width 0.25 m), policy and dynamics reading `[x, ẋ, θ̇, sin θ, cos θ]`.
pub fn task() -> Task {
    let l = POLE;
    let mut start_cov = vec![0.0; 16];
    for i in 0..4 {
        start_cov[i * 5] = 0.01;
    }
    Task {
        state_dim: 4,
        angles: vec![3],
        policy_inputs: vec![0, 1, 2, 4, 5],
        dynamics_inputs: vec![0, 1, 2, 4, 5],
        horizon: 40,
        start_mean: vec![0.0; 4],
        start_cov,
        cost: Cost {
            terms: vec![Saturating {
                // (x + l sin θ)² + l² (cos θ + 1)² on [x, sin θ, cos θ].
                dims: vec![0, 4, 5],
                target: vec![0.0, 0.0, -1.0],
                w: vec![1.0, l, 0.0, l, l * l, 0.0, 0.0, 0.0, l * l],
                width: 0.25,
                weight: 1.0,
            }],
        },
    }
}

/// The policy PILCO starts from on this task: an RBF network of `centers` basis
/// functions on `[x, ẋ, θ̇, sin θ, cos θ]` with PILCO's sine saturation and initial
/// length-scales, its centres drawn over the region a swing-up crosses (cos θ from
/// hanging to upright, sin θ of either sign, angular velocities of a few rad/s), and
/// small random targets. Centres drawn tightly around the hanging start (PILCO's own
/// initialisation) leave the policy no basis function near the upright pole, and the
/// optimiser then rarely finds a policy that balances it.
pub fn policy(centers: usize, seed: u64) -> Policy {
    Policy::rbf(
        centers,
        vec![MAX_FORCE],
        &[0.0, 0.0, 0.0, 0.0, 0.0],
        &[0.3, 0.5, 1.0, 0.7, 0.7],
        &[1.0, 1.0, 1.0, 0.7, 0.7],
        seed,
    )
    .with_squash(Squash::Sat)
}

/// The learning settings of the benchmark: one random episode, 4 s episodes, 150
/// L-BFGS iterations per policy optimisation, FITC past 200 points.
pub fn settings(seed: u64) -> Settings {
    Settings {
        random_rollouts: 1,
        episode_steps: 40,
        policy_iterations: 150,
        gp: Training {
            max_full: 200,
            pseudo_inputs: 150,
            seed,
            ..Training::default()
        },
        seed,
        ..Settings::default()
    }
}
