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
        // What an earlier try showed is kept where this one says nothing:
        // an axis the object held (it did not move at all under a pull
        // along it) stays held unless this recording pushed along it too.
        if let Some(old) = store.beliefs.iter().find(|b| b.name == p.object) {
            let th = rec.poses.first().map_or(0.0, |q| q.2);
            let (mut fx, mut fy) = (0.0f64, 0.0f64);
            for ws in &rec.wrenches {
                let (x, y) = ws.iter().fold((0.0, 0.0), |a, w| (a.0 + w.fx, a.1 + w.fy));
                fx = fx.max((th.cos() * x + th.sin() * y).abs());
                fy = fy.max((-th.sin() * x + th.cos() * y).abs());
            }
            let enough = namo::model::THRESHOLD * e.mass * namo::model::G;
            if old.held[0] > 0 && fx < enough {
                e.joint.mu_x = e.joint.mu_x.max(old.joint.mu_x);
            }
            if old.held[1] > 0 && fy < enough {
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
        // An object that did not move at all (the learner's spread is NaN
        // then) was held along the axis the robot pulled or pushed it:
        // the net force's larger component, in the object's frame.
        let still = e.spread.iter().all(|s| s.is_nan());
        let axis = {
            let th = rec.poses.first().map_or(0.0, |q| q.2);
            let (fx, fy) = rec
                .wrenches
                .iter()
                .flatten()
                .fold((0.0, 0.0), |a, w| (a.0 + w.fx, a.1 + w.fy));
            let (ox, oy) = (th.cos() * fx + th.sin() * fy, -th.sin() * fx + th.cos() * fy);
            usize::from(oy.abs() > ox.abs())
        };
        let updated = |b: &mut Belief| {
            if still {
                // Held against a probe's heavy forces, or the plan's.
                b.held[axis] = b.held[axis].max(if b.probing { 2 } else { 1 });
            } else {
                b.held = [0; 2];
            }
            b.probing = false;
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
