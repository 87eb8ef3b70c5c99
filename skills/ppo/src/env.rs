//! The rolling task as a learner sees it: the hand world of the `hand`
//! crate (rapier, the same physics the simulator serves), one decision
//! every control period, the cost of eq. (3.1) summed over the period.

use hand::params::{CONTROL_EVERY, EPISODE_STEPS, HandParams, pull_of_action};
use hand::task::{Condition, DropWatch, Goal, Weights, cost, mirrored_goal};
use hand::world::{HandState, HandWorld};

/// Observations the policy sees (Section 3.2.3: 19 inputs).
pub const OBS: usize = 19;
/// Actions: the two normalised tendon pulls.
pub const ACT: usize = 2;

/// The policy's 19 inputs, from the hand's state.
///
/// The thesis' MuJoCo state has 25 values: the object's position (3),
/// orientation quaternion (4), linear and angular velocity (3 + 3), and
/// the six joint angles and six joint rates. Its policy has 19 inputs:
/// those 25 less the object's six velocities. This is that layout, in the
/// plane: object `x, y, z`, the quaternion `(w, x, y, z)` of its rotation
/// `theta` about the cylinder's axis, joint angles (right finger proximal
/// to tip, then left) and joint rates. Three of the 19 (`z` and the
/// quaternion's `x, y`) are 0 in the plane; they are kept so the network
/// has the thesis' shape, and the input normalisation maps them to 0.
/// The goal is not an input, as in the thesis: a policy is trained for one
/// start and goal.
pub fn observe(st: &HandState) -> [f32; OBS] {
    let h = st.object[2] * 0.5;
    let mut o = [0.0f32; OBS];
    o[0] = st.object[0] as f32;
    o[1] = st.object[1] as f32;
    o[3] = h.cos() as f32;
    o[6] = h.sin() as f32;
    for f in 0..2 {
        for j in 0..3 {
            o[7 + 3 * f + j] = st.q[f][j] as f32;
            o[13 + 3 * f + j] = st.qd[f][j] as f32;
        }
    }
    o
}

/// What one decision led to.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// The observation after it.
    pub obs: [f32; OBS],
    /// Cost of eq. (3.1) summed over the control period's MDP steps.
    pub cost: f64,
    /// The episode's MDP steps ran out (a time limit, not a terminal
    /// state: the learner bootstraps from `obs`).
    pub truncated: bool,
}

/// One rolling task for a learner: a start, a goal, the weights, an
/// episode of [`EPISODE_STEPS`] MDP steps and a decision every
/// [`CONTROL_EVERY`] of them (20 Hz, the rate `RollObject` acts at).
///
/// A drop does not end the episode (as in the thesis' gym environment,
/// which runs its 1000 steps): the dropped object keeps paying the
/// no-contact and distance terms, so dropping it never pays.
#[derive(Debug, Clone)]
pub struct RollEnv {
    start: HandWorld,
    world: HandWorld,
    goal: Goal,
    weights: Weights,
    steps: u32,
    t: u32,
    watch: DropWatch,
    dropped: bool,
    episode_cost: f64,
}

impl RollEnv {
    /// The task of `condition` with the default hand and weights.
    pub fn of(condition: &Condition) -> Self {
        let start = condition.start(&HandParams::default());
        let goal = mirrored_goal(&start);
        Self::new(start, goal, Weights::default())
    }

    /// A task from a start world and a goal.
    pub fn new(start: HandWorld, goal: Goal, weights: Weights) -> Self {
        Self {
            world: start.clone(),
            start,
            goal,
            weights,
            steps: EPISODE_STEPS,
            t: 0,
            watch: DropWatch::default(),
            dropped: false,
            episode_cost: 0.0,
        }
    }

    /// Sets the episode length in MDP steps (rounded up to whole periods).
    pub fn with_steps(mut self, steps: u32) -> Self {
        self.steps = steps.max(1);
        self
    }

    /// Back to the start; the first observation.
    pub fn reset(&mut self) -> [f32; OBS] {
        self.world.clone_from(&self.start);
        self.t = 0;
        self.watch = DropWatch::default();
        self.dropped = false;
        self.episode_cost = 0.0;
        observe(&self.world.state())
    }

    /// Holds the normalised action `a` (each in `[-1, 1]`, clamped) for a
    /// control period.
    pub fn step(&mut self, a: [f64; 2]) -> Transition {
        let pull = a.map(pull_of_action);
        self.world.set_pull(pull);
        let mut c = 0.0;
        for _ in 0..CONTROL_EVERY {
            self.world.step();
            let st = self.world.state();
            let contacts = self.world.contacts();
            c += cost(&self.weights, &self.goal, &st, self.world.pull(), contacts);
            if !self.dropped
                && self
                    .watch
                    .update(self.world.params(), self.world.object(), &st, contacts)
            {
                self.dropped = true;
            }
            self.t += 1;
        }
        self.episode_cost += c;
        Transition {
            obs: observe(&self.world.state()),
            cost: c,
            truncated: self.t >= self.steps,
        }
    }

    /// The physics.
    pub fn world(&self) -> &HandWorld {
        &self.world
    }

    /// The goal.
    pub fn goal(&self) -> &Goal {
        &self.goal
    }

    /// Whether the object has been dropped in this episode.
    pub fn dropped(&self) -> bool {
        self.dropped
    }

    /// Cost of the episode so far.
    pub fn episode_cost(&self) -> f64 {
        self.episode_cost
    }

    /// Distance from the object to the goal now (m).
    pub fn error(&self) -> f64 {
        let s = self.world.state();
        (self.goal.position[0] - s.object[0]).hypot(self.goal.position[1] - s.object[1])
    }
}
