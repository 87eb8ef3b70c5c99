//! One episode of the rolling task in process: MPPI on the hand world,
//! lockstep, as the experiments of Chapter 4 run it. The `RollObject`
//! skill runs the same controller over zenoh.

use serde::{Deserialize, Serialize};

use crate::mppi::{Mppi, MppiConfig};
use crate::params::{CONTROL_EVERY, action_of_pull};
use crate::task::{DropWatch, Goal, Weights, cost};
use crate::world::HandWorld;

/// How an episode ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Ending {
    /// Within tolerance of the goal, with both fingertips on the object,
    /// at the end.
    Reached,
    /// The pinch was lost and the object fell.
    Dropped,
    /// The steps ran out away from the goal.
    Timeout,
}

/// One MDP step of an episode, as recorded.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Sample {
    /// Step number.
    pub step: u32,
    /// Distance from the object to the goal (m).
    pub error: f64,
    /// Object position (m).
    pub object: [f64; 2],
    /// Tendon pulls (N).
    pub pull: [f64; 2],
    /// Both fingertips touch the object.
    pub pinched: bool,
    /// Smaller of the two fingertip normal forces (N).
    pub pinch_force: f64,
    /// Cost of eq. (3.1) at this step.
    pub cost: f64,
}

/// A finished episode.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Episode {
    /// How it ended.
    pub ending: Ending,
    /// Distance to the goal at the end (m).
    pub terminal_error: f64,
    /// Steps taken.
    pub steps: u32,
    /// Sum of the per-step costs.
    pub cumulative_cost: f64,
    /// Every step.
    pub samples: Vec<Sample>,
}

/// Settings of an episode.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EpisodeConfig {
    /// MDP steps (the thesis: 1000).
    pub steps: u32,
    /// Distance that counts as reached (m).
    pub tolerance: f64,
}

impl Default for EpisodeConfig {
    /// The thesis' episode: 1000 steps; reached within 1 cm.
    fn default() -> Self {
        Self {
            steps: crate::params::EPISODE_STEPS,
            tolerance: 0.01,
        }
    }
}

/// Runs MPPI on `world` towards `goal` for `cfg.steps` MDP steps, a new
/// action every control period; `on_step` sees every step (progress).
pub fn run(
    world: &mut HandWorld,
    goal: &Goal,
    weights: &Weights,
    mppi: MppiConfig,
    cfg: &EpisodeConfig,
    on_step: impl FnMut(&Sample),
) -> Episode {
    let init = world.pull().map(action_of_pull);
    let mut ctl = Mppi::new(mppi, init);
    let mut model = world.clone();
    run_with(
        world,
        goal,
        weights,
        cfg,
        |st| ctl.plan(&mut model, st, goal, weights).action,
        on_step,
    )
}

/// Runs any controller on `world` as [`run`] runs MPPI: `act` gives the
/// normalised action for the observed state every control period (a
/// learned policy, a baseline).
pub fn run_with(
    world: &mut HandWorld,
    goal: &Goal,
    weights: &Weights,
    cfg: &EpisodeConfig,
    mut act: impl FnMut(&crate::world::HandState) -> [f64; 2],
    mut on_step: impl FnMut(&Sample),
) -> Episode {
    let mut watch = DropWatch::default();
    let mut samples = Vec::with_capacity(cfg.steps as usize);
    let mut ending = Ending::Timeout;
    let mut total = 0.0;
    for step in 0..cfg.steps {
        if step % CONTROL_EVERY == 0 {
            let st = world.state();
            world.set_action(act(&st));
        }
        world.step();
        let st = world.state();
        let c = world.contacts();
        let error = (goal.position[0] - st.object[0]).hypot(goal.position[1] - st.object[1]);
        let s = Sample {
            step,
            error,
            object: [st.object[0], st.object[1]],
            pull: world.pull(),
            pinched: c.pinched(),
            pinch_force: c.tip_force[0].min(c.tip_force[1]),
            cost: cost(weights, goal, &st, world.pull(), c),
        };
        total += s.cost;
        on_step(&s);
        samples.push(s);
        if watch.update(world.params(), world.object(), &st, c) {
            ending = Ending::Dropped;
            break;
        }
    }
    let last = samples.last().copied();
    let terminal_error = last.map_or(f64::NAN, |s| s.error);
    if ending == Ending::Timeout && terminal_error <= cfg.tolerance && last.is_some_and(|s| s.pinched) {
        ending = Ending::Reached;
    }
    Episode {
        ending,
        terminal_error,
        steps: samples.len() as u32,
        cumulative_cost: total,
        samples,
    }
}
