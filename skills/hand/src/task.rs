//! The rolling task as an MDP (Section 3.1.1): the start pinch, the goal,
//! the cost of eq. (3.1) and when the object counts as dropped.

use serde::{Deserialize, Serialize};

use crate::params::{HandParams, ObjectParams, STEP, TENDON_MAX};
use crate::world::{Contacts, HandState, HandWorld};

/// Weights of eq. (3.1). The thesis does not give them; these were tuned
/// on the baseline (100 g, 4 cm), as the thesis tunes its weights there.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Weights {
    /// `w_1`, per metre of distance from the object to the goal.
    pub distance: f64,
    /// `w_2`, on the pull magnitude `sqrt(u_1^2 + u_2^2)`, each pull as a
    /// fraction of the 10 N limit.
    pub effort: f64,
    /// `w_3`, on `1 - |q_obj . q_goal|`. In the plane the cylinder cannot
    /// tip, so "upright" holds by construction and rolling must turn it
    /// about its axis: 0 unless a goal orientation is asked for.
    pub orientation: f64,
    /// `w_4`, when a fingertip does not touch the object.
    pub no_contact: f64,
}

impl Default for Weights {
    fn default() -> Self {
        Self {
            distance: 10.0,
            effort: 0.02,
            orientation: 0.0,
            no_contact: 0.5,
        }
    }
}

/// Where the object should go.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Goal {
    /// Goal position (m).
    pub position: [f64; 2],
    /// Goal rotation about the cylinder's axis (rad), if one is asked for.
    pub orientation: Option<f64>,
}

/// The per-step cost `c = -r` of eq. (3.1).
pub fn cost(w: &Weights, goal: &Goal, st: &HandState, pull: [f64; 2], contacts: &Contacts) -> f64 {
    let d = (goal.position[0] - st.object[0]).hypot(goal.position[1] - st.object[1]);
    let u = (pull[0] / TENDON_MAX).hypot(pull[1] / TENDON_MAX);
    let o = goal
        .orientation
        .map_or(0.0, |g| 1.0 - ((st.object[2] - g) * 0.5).cos().abs());
    let nc = if contacts.pinched() { 0.0 } else { 1.0 };
    w.distance * d + w.effort * u + w.orientation * o + w.no_contact * nc
}

/// How long the object may touch no link before it counts as dropped (s).
pub const DROP_AFTER: f64 = 0.1;

/// Watches for a drop: the object out of the fingers' reach, or
/// touching no link for [`DROP_AFTER`] seconds.
#[derive(Debug, Clone, Default)]
pub struct DropWatch {
    free_for: f64,
}

impl DropWatch {
    /// Takes one step's observation; `true` once the object is dropped.
    pub fn update(&mut self, params: &HandParams, object: &ObjectParams, st: &HandState, contacts: &Contacts) -> bool {
        self.observe(params, object, st, contacts, STEP)
    }

    /// Takes an observation `dt` seconds after the last one.
    pub fn observe(
        &mut self,
        params: &HandParams,
        object: &ObjectParams,
        st: &HandState,
        contacts: &Contacts,
        dt: f64,
    ) -> bool {
        if contacts.any() {
            self.free_for = 0.0;
        } else {
            self.free_for += dt;
        }
        let away = st.object[0].hypot(st.object[1]) > params.reach() + object.radius + params.link_radius;
        away || self.free_for >= DROP_AFTER - 1e-9 || !st.is_finite()
    }
}

/// The start of a task: the object placed at `x` between the open
/// fingers, the fingers closed on it with `pull` on both tendons while it
/// is held (0.5 s), then let go and left to settle (1 s). Deterministic.
pub fn pinched_world(params: &HandParams, object: &ObjectParams, x: f64, pull: [f64; 2]) -> HandWorld {
    // The object's centre sits where the middle and distal links meet it.
    let y = -(params.links[0] + params.links[1] + 0.6 * params.links[2]) + 0.01 - (object.radius - 0.04) * 0.5;
    let open = [0.0, 0.0, 0.0];
    let mut w = HandWorld::new(params, object, [open; 2], [x, y]);
    w.hold_object(true);
    w.set_pull(pull);
    for _ in 0..50 {
        w.step();
    }
    w.hold_object(false);
    for _ in 0..100 {
        w.step();
    }
    w
}

/// A condition of Chapter 4's experiments: the object and where it is
/// pinched. The goal is the mirror image (`x -> -x`) of where the object
/// settles, so every condition asks for the same roll across the fingers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Condition {
    /// Name (also the simulator's world name).
    pub name: &'static str,
    /// One line for listings.
    pub description: &'static str,
    /// Object mass (kg).
    pub mass: f64,
    /// Object radius (m).
    pub radius: f64,
    /// Where the object is placed between the open fingers (m).
    pub start_x: f64,
}

/// Pull on both tendons while the fingers close on the object at the start
/// of every condition (N).
pub const START_PINCH: f64 = 3.0;

/// The conditions of Chapter 4: the baseline (Section 4.1.1), the goal
/// swap, radius 3-6 cm and mass 20-200 g.
pub const CONDITIONS: &[Condition] = &[
    Condition {
        name: "hand-baseline",
        description: "BATA hand, 100 g cylinder of 4 cm radius pinched left of centre, goal mirrored to the right (Section 4.1.1)",
        mass: 0.1,
        radius: 0.04,
        start_x: -0.015,
    },
    Condition {
        name: "hand-swap",
        description: "BATA hand, the baseline with start and goal swapped: right to left",
        mass: 0.1,
        radius: 0.04,
        start_x: 0.015,
    },
    Condition {
        name: "hand-r3",
        description: "BATA hand, 100 g, radius 3 cm",
        mass: 0.1,
        radius: 0.03,
        start_x: -0.015,
    },
    Condition {
        name: "hand-r5",
        description: "BATA hand, 100 g, radius 5 cm",
        mass: 0.1,
        radius: 0.05,
        start_x: -0.015,
    },
    Condition {
        name: "hand-r6",
        description: "BATA hand, 100 g, radius 6 cm",
        mass: 0.1,
        radius: 0.06,
        start_x: -0.015,
    },
    Condition {
        name: "hand-m20",
        description: "BATA hand, 20 g, radius 4 cm",
        mass: 0.02,
        radius: 0.04,
        start_x: -0.015,
    },
    Condition {
        name: "hand-m50",
        description: "BATA hand, 50 g, radius 4 cm",
        mass: 0.05,
        radius: 0.04,
        start_x: -0.015,
    },
    Condition {
        name: "hand-m150",
        description: "BATA hand, 150 g, radius 4 cm",
        mass: 0.15,
        radius: 0.04,
        start_x: -0.015,
    },
    Condition {
        name: "hand-m200",
        description: "BATA hand, 200 g, radius 4 cm",
        mass: 0.2,
        radius: 0.04,
        start_x: -0.015,
    },
];

impl Condition {
    /// The condition called `name`, if there is one.
    pub fn named(name: &str) -> Option<&'static Condition> {
        CONDITIONS.iter().find(|c| c.name == name)
    }

    /// Its object.
    pub fn object(&self) -> ObjectParams {
        ObjectParams {
            mass: self.mass,
            radius: self.radius,
            ..ObjectParams::default()
        }
    }

    /// The start: the object pinched with [`START_PINCH`] on both tendons.
    pub fn start(&self, params: &HandParams) -> HandWorld {
        pinched_world(params, &self.object(), self.start_x, [START_PINCH; 2])
    }
}

/// The goal of a condition started in `world`: the mirror image of where
/// the object settled.
pub fn mirrored_goal(world: &HandWorld) -> Goal {
    let s = world.state();
    Goal {
        position: [-s.object[0], s.object[1]],
        orientation: None,
    }
}
