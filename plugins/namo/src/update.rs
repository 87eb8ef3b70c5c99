//! `UpdateModel`: identifies the object's constraint from what `Clear`
//! recorded (Section III-A, [`namo::learn`]) and writes the new belief into
//! the store.

use mission_sdk::{Context, Outcome, Skill, SkillError};
use namo::learn::{Options, Recording, identify};
use namo::manip::Belief;
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};

use crate::{Store, parse_param, r3};

/// Updates the belief about an object from recorded data.
#[derive(Debug)]
pub struct UpdateModel;

/// Parameters of [`UpdateModel`].
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct UpdateModelParams {
    /// The data gathered during `Clear` (its `recording`).
    pub data: serde_json::Value,
    /// The belief store.
    pub store: serde_json::Value,
    /// The object the data is about.
    pub object: String,
    /// The data come from a probe (the planned action's `probe`): an axis
    /// the object held then held against a heavy object's forces.
    #[serde(default)]
    pub probe: bool,
}

/// The learned model.
#[derive(Debug, Serialize, JsonSchema)]
pub struct UpdateModelResults {
    /// The store with the new belief.
    pub store: serde_json::Value,
    /// The object.
    pub object: String,
    /// Its class: static, unconstrained, anisotropic or fixed_point.
    pub class: String,
    /// Mass (kg).
    pub mass: f64,
    /// The joint `<wx, wy, mu_x, mu_y, mu_theta>`.
    pub joint: [f64; 5],
    /// Mean squared trajectory error of the fit (m^2).
    pub loss: f64,
    /// Rollouts the identification spent.
    pub evaluations: u64,
}

impl Skill for UpdateModel {
    const NAME: &'static str = "UpdateModel";
    const DESCRIPTION: &'static str =
        "Identifies an object's mass and friction joint from a recorded manipulation and updates the belief";
    const OUTCOMES: &'static [&'static str] = &["static", "fixed_point", "anisotropic", "unconstrained"];
    type Params = UpdateModelParams;
    type Results = UpdateModelResults;

    fn run(p: UpdateModelParams, ctx: &mut Context) -> Result<Outcome<UpdateModelResults>, SkillError> {
        let rec: Recording = parse_param("data", &p.data)?;
        let mut store = Store::from_value(&p.store)?;
        let opts = Options::default();
        let mut e = identify(&rec, &opts).map_err(SkillError::msg)?;
        ctx.check()?;
        // The largest force along each of the object's axes (its frame at
        // each period).
        let forces = namo::learn::axis_forces(&rec.wrenches, &rec.poses);
        // What an earlier try showed is kept where this one says nothing:
        // an axis the object held (it did not move at all under a pull
        // along it) stays held unless this recording pushed along it too.
        if let Some(old) = store.beliefs.iter().find(|b| b.name == p.object) {
            let enough = namo::learn::enough_force(e.mass);
            if old.held[0] > 0 && forces[0] < enough {
                e.joint.mu_x = e.joint.mu_x.max(old.joint.mu_x);
            }
            if old.held[1] > 0 && forces[1] < enough {
                e.joint.mu_y = e.joint.mu_y.max(old.joint.mu_y);
            }
            e.class = namo::model::Class::of(&e.joint);
        }
        let spread = e.spread.map(|s| if s.is_finite() { s } else { 0.0 });
        // A mass at the lower edge of the searched range (or of a static
        // object, which did not move) is one the data did not determine:
        // the belief keeps its mass and that uncertainty. At the upper
        // edge the data say "at least this heavy": the belief takes the
        // edge (keeping the prior there, 35 kg, had the robot pull an 80 kg
        // table again and again with the forces of a light one, each pull
        // stopped as unexpected).
        let (lo, hi) = opts.mass;
        let at_top = e.mass > hi - 0.02 * (hi - lo);
        let undetermined = e.class == namo::model::Class::Static || e.mass < lo + 0.02 * (hi - lo) || at_top;
        // An object that did not move enough to fit (the learner's spread
        // of the coefficients is NaN then; a small turn only placed the
        // point it turned about) was held along the axis the robot pulled
        // or pushed it hardest.
        let still = e.spread[3..].iter().all(|s| s.is_nan());
        let axis = usize::from(forces[1] > forces[0]);
        let updated = |b: &mut Belief| {
            if still {
                // Held against a probe's heavy forces, or the plan's.
                b.held[axis] = b.held[axis].max(if p.probe { 2 } else { 1 });
            } else {
                b.held = [0; 2];
            }
            if !undetermined {
                b.mass = e.mass;
                b.spread[0] = spread[0];
            } else if at_top && e.class != namo::model::Class::Static {
                b.mass = b.mass.max(e.mass);
                b.spread[0] = b.spread[0].max(0.1 * e.mass);
            }
            b.joint = e.joint;
            b.spread[1..].copy_from_slice(&spread[1..]);
            b.updates += 1;
        };
        match store.beliefs.iter_mut().find(|b| b.name == p.object) {
            Some(b) => updated(b),
            None => {
                let mut b = Belief::prior(&p.object, rec.half);
                updated(&mut b);
                store.beliefs.push(b);
            }
        }
        let j = e.joint;
        let msg = format!(
            "{}: {} (mass {:.1} kg, joint at ({:.2}, {:.2}), mu {:.2}/{:.2}/{:.2}, loss {:.2e})",
            p.object,
            e.class.name(),
            e.mass,
            j.wx,
            j.wy,
            j.mu_x,
            j.mu_y,
            j.mu_theta,
            e.loss
        );
        Ok(Outcome::new(e.class.name())
            .with_results(UpdateModelResults {
                store: serde_json::to_value(&store).map_err(SkillError::msg)?,
                object: p.object,
                class: e.class.name().to_string(),
                mass: r3(e.mass),
                joint: [j.wx, j.wy, j.mu_x, j.mu_y, j.mu_theta].map(r3),
                loss: e.loss,
                evaluations: e.evaluations,
            })
            .with_message(msg))
    }
}
