//! The embedded simulator: the robot the `mission` command serves itself
//! when a run is given no network (see [`crate::cli`]). Only the command
//! line uses it; the engine, the model and the network surface never link a
//! simulator. Built with the default cargo feature `embedded-sim`; without
//! it, `mission run` drives robots over zenoh only and says so when a run
//! would need the embedded world.

use serde_json::Value;

/// Why a world cannot be served in this build.
#[cfg(not(feature = "embedded-sim"))]
const NO_SIM: &str = "this `mission` was built without the embedded simulator (cargo feature `embedded-sim`): run the world with `sim serve WORLD` and give --connect";

/// A world being served in this process, alive until dropped.
pub struct Embedded {
    /// The world's map as monitors draw it (walls, start, objects), for
    /// the run to journal; `None` for worlds without a floor plan.
    pub map: Option<Value>,
    /// The name of the robot the world serves.
    pub robot: String,
    _served: Box<dyn std::any::Any + Send>,
}

impl std::fmt::Debug for Embedded {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Embedded")
            .field("map", &self.map.is_some())
            .finish_non_exhaustive()
    }
}

/// The worlds this build can serve (`None`: no embedded simulator, so a
/// mission's `simulator:` is not checked).
pub fn world_names() -> Option<Vec<String>> {
    #[cfg(feature = "embedded-sim")]
    {
        Some(sim::worlds::list().iter().map(|w| w.0.to_owned()).collect())
    }
    #[cfg(not(feature = "embedded-sim"))]
    {
        None
    }
}

/// Checks that `world` (a built-in name or a scenario file) can be served.
pub fn check(world: &str) -> Result<(), String> {
    #[cfg(feature = "embedded-sim")]
    {
        sim::worlds::build_any(world, 0).map(|_| ())
    }
    #[cfg(not(feature = "embedded-sim"))]
    {
        let _ = world;
        Err(NO_SIM.to_owned())
    }
}

/// Serves `world` on `net` with `clock`, seeded with `seed`.
pub fn start(
    net: &mission_bus::Bus,
    world: &str,
    seed: u64,
    clock: robot_interface::ClockMode,
) -> Result<Embedded, String> {
    #[cfg(feature = "embedded-sim")]
    {
        let spec = sim::worlds::build_any(world, seed)?;
        let map = map_of(&spec);
        let robot = spec.robot().to_owned();
        let served = sim::worlds::serve(net, spec, None, clock, seed).map_err(|e| e.to_string())?;
        Ok(Embedded {
            map,
            robot,
            _served: Box::new(served),
        })
    }
    #[cfg(not(feature = "embedded-sim"))]
    {
        let _ = (net, world, seed, clock);
        Err(NO_SIM.to_owned())
    }
}

/// An office world's map with its objects where they start.
#[cfg(feature = "embedded-sim")]
fn map_of(world: &sim::worlds::World) -> Option<Value> {
    use serde_json::json;
    let sim::worlds::World::Office(spec) = world else {
        return None;
    };
    let mut m = serde_json::to_value(spec.map()).ok()?;
    m["start"] = json!([spec.start.x, spec.start.y, spec.start.theta]);
    m["objects"] = spec
        .boxes
        .iter()
        .map(|b| json!({"name": b.name, "half": [b.half.0, b.half.1], "pose": [b.pose.x, b.pose.y, b.pose.theta]}))
        .collect();
    Some(m)
}
