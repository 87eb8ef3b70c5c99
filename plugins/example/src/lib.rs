//! The example plugin: a template for plugin authors, and the skills the
//! runtime's own tests and demo mission use.
//!
//! | skill | parameters | outcomes | results |
//! |---|---|---|---|
//! | `Sleep` | `seconds` | `done` | - |
//! | `Echo` | any | `done` | the parameters themselves |
//! | `Fail` | `message` | (always `error`) | - |
//! | `Panic` | `message` | (always `error`, by panicking) | - |
//! | `Noop` | - | `done` | - |
//! | `Random` | `min`, `max`, `threshold` | `low`, `high` | `value` |
//!
//! To write your own plugin, copy this crate, rename the package (keep the
//! `mission-plugin-` prefix if it lives in this workspace, so the runtime
//! finds it in the build output), replace the skills, and list them in
//! `export_plugin!`.

use std::time::Duration;

use mission_sdk::rand::RngExt;
use mission_sdk::{Context, FeedbackSchema, Level, NoResults, Outcome, Skill, SkillError, export_plugin};
use schemars::JsonSchema;
use serde::{Deserialize, Serialize};
use serde_json::{Map, Value};

/// Waits for a while, reporting progress; halts at once when asked.
#[derive(Debug)]
pub struct Sleep;

/// Parameters of [`Sleep`].
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct SleepParams {
    /// How long to sleep, in seconds.
    pub seconds: f64,
    /// How often to report progress, in seconds.
    #[serde(default = "default_report_every")]
    pub report_every: f64,
}

fn default_report_every() -> f64 {
    0.5
}

impl Skill for Sleep {
    const NAME: &'static str = "Sleep";
    const DESCRIPTION: &'static str = "Waits `seconds`, reporting progress; halts at once when asked";
    const OUTCOMES: &'static [&'static str] = &["done"];
    type Params = SleepParams;
    type Results = NoResults;
    const FEEDBACK: FeedbackSchema = FeedbackSchema::of::<SleepFeedback>();

    fn run(p: SleepParams, ctx: &mut Context) -> Result<Outcome<NoResults>, SkillError> {
        if !p.seconds.is_finite() || p.seconds < 0.0 {
            return Err(SkillError::msg(format!("seconds must be >= 0, got {}", p.seconds)));
        }
        let total = Duration::from_secs_f64(p.seconds);
        let step = Duration::from_secs_f64(p.report_every.max(0.01));
        // The mission's clock: robot time in a lockstep run, so a sleep
        // lasts as long as it would against the robot.
        let start = ctx.now();
        loop {
            let elapsed = ctx.now().saturating_sub(start);
            if elapsed >= total {
                return Ok(Outcome::new("done"));
            }
            ctx.sleep((total - elapsed).min(step))?;
            let done = ctx.now().saturating_sub(start).min(total).as_secs_f64();
            if done < p.seconds {
                ctx.feedback(&SleepFeedback {
                    elapsed: round3(done),
                    of: p.seconds,
                });
            }
        }
    }
}

/// What [`Sleep`] reports.
#[derive(Debug, Serialize, JsonSchema)]
pub struct SleepFeedback {
    /// Seconds slept so far.
    pub elapsed: f64,
    /// Seconds to sleep in all.
    pub of: f64,
}

fn round3(x: f64) -> f64 {
    (x * 1000.0).round() / 1000.0
}

/// Returns its parameters as results, so a mission can copy values
/// around the blackboard.
#[derive(Debug)]
pub struct Echo;

impl Skill for Echo {
    const NAME: &'static str = "Echo";
    const DESCRIPTION: &'static str = "Returns its parameters as results (any keys)";
    const OUTCOMES: &'static [&'static str] = &["done"];
    type Params = Map<String, Value>;
    type Results = Map<String, Value>;

    fn run(p: Map<String, Value>, ctx: &mut Context) -> Result<Outcome<Map<String, Value>>, SkillError> {
        ctx.log(Level::Info, format!("echo {}", Value::Object(p.clone())));
        Ok(Outcome::new("done").with_results(p))
    }
}

/// Parameters of [`Fail`] and [`Panic`].
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct MessageParams {
    /// The failure message.
    #[serde(default = "default_message")]
    pub message: String,
}

fn default_message() -> String {
    "failed on purpose".to_owned()
}

/// Always fails with the `error` outcome and the given message.
#[derive(Debug)]
pub struct Fail;

impl Skill for Fail {
    const NAME: &'static str = "Fail";
    const DESCRIPTION: &'static str = "Always ends with `error` and `message`";
    const OUTCOMES: &'static [&'static str] = &[];
    type Params = MessageParams;
    type Results = NoResults;

    fn run(p: MessageParams, _ctx: &mut Context) -> Result<Outcome<NoResults>, SkillError> {
        Err(SkillError::Failed(p.message))
    }
}

/// Always panics with the given message: the panic is caught inside this
/// plugin and the state ends with `error`.
#[derive(Debug)]
pub struct Panic;

impl Skill for Panic {
    const NAME: &'static str = "Panic";
    const DESCRIPTION: &'static str = "Always panics with `message` (caught: the state ends with `error`)";
    const OUTCOMES: &'static [&'static str] = &[];
    type Params = MessageParams;
    type Results = NoResults;

    fn run(p: MessageParams, _ctx: &mut Context) -> Result<Outcome<NoResults>, SkillError> {
        panic!("{}", p.message)
    }
}

/// Does nothing and says `done` at once (used to measure the runtime's
/// own overhead).
#[derive(Debug)]
pub struct Noop;

/// Parameters of [`Noop`]: none.
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NoParams {}

impl Skill for Noop {
    const NAME: &'static str = "Noop";
    const DESCRIPTION: &'static str = "Says `done` at once";
    const OUTCOMES: &'static [&'static str] = &["done"];
    type Params = NoParams;
    type Results = NoResults;

    fn run(_: NoParams, _ctx: &mut Context) -> Result<Outcome<NoResults>, SkillError> {
        Ok(Outcome::new("done"))
    }
}

/// Draws a number from the state's seeded generator.
#[derive(Debug)]
pub struct Random;

/// Parameters of [`Random`].
#[derive(Debug, Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct RandomParams {
    /// Lower bound (inclusive).
    #[serde(default)]
    pub min: f64,
    /// Upper bound (exclusive).
    #[serde(default = "one")]
    pub max: f64,
    /// Values below this end with `low`, others with `high`.
    #[serde(default = "half")]
    pub threshold: f64,
}

fn one() -> f64 {
    1.0
}
fn half() -> f64 {
    0.5
}

/// Results of [`Random`].
#[derive(Debug, Serialize, JsonSchema)]
pub struct RandomResults {
    /// The number drawn.
    pub value: f64,
}

impl Skill for Random {
    const NAME: &'static str = "Random";
    const DESCRIPTION: &'static str = "Draws `value` in [min, max) from the seeded generator; `low` below `threshold`";
    const OUTCOMES: &'static [&'static str] = &["low", "high"];
    type Params = RandomParams;
    type Results = RandomResults;

    fn run(p: RandomParams, ctx: &mut Context) -> Result<Outcome<RandomResults>, SkillError> {
        if p.min.partial_cmp(&p.max) != Some(std::cmp::Ordering::Less) {
            return Err(SkillError::msg(format!(
                "min ({}) must be below max ({})",
                p.min, p.max
            )));
        }
        let value = ctx.rng().random_range(p.min..p.max);
        let name = if value < p.threshold { "low" } else { "high" };
        Ok(Outcome::new(name).with_results(RandomResults { value }))
    }
}

export_plugin!(Sleep, Echo, Fail, Panic, Noop, Random);

#[cfg(test)]
mod tests {
    use super::*;
    use mission_sdk::testing::TestHost;
    use serde_json::json;

    #[test]
    fn echo_returns_its_parameters() {
        let r = TestHost::new().run::<Echo>(json!({"a": 1, "b": "x"}), 0);
        assert_eq!(r.outcome, "done");
        assert_eq!(r.results, Some(json!({"a": 1, "b": "x"})));
    }

    #[test]
    fn panic_is_caught_and_becomes_error() {
        let r = TestHost::new().run::<Panic>(json!({"message": "boom"}), 0);
        assert_eq!(r.outcome, "error");
        assert!(r.panicked);
        assert!(r.message.as_deref().unwrap_or("").contains("boom"), "{r:?}");
    }

    #[test]
    fn sleep_halts_when_cancelled() {
        let host = TestHost::new();
        let cancel = host.canceller();
        let t = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(50));
            cancel();
        });
        let start = std::time::Instant::now();
        let r = host.run::<Sleep>(json!({"seconds": 30.0}), 0);
        t.join().expect("canceller thread");
        assert!(r.halted, "{r:?}");
        assert!(start.elapsed() < Duration::from_secs(5));
    }

    #[test]
    fn random_is_reproducible_for_a_seed() {
        let host = TestHost::new();
        let a = host.run::<Random>(json!({}), 42);
        let b = host.run::<Random>(json!({}), 42);
        let c = host.run::<Random>(json!({}), 43);
        assert_eq!(a.results, b.results);
        assert_ne!(a.results, c.results);
    }

    #[test]
    fn bad_parameters_end_with_error() {
        let r = TestHost::new().run::<Sleep>(json!({"seconds": "soon"}), 0);
        assert_eq!(r.outcome, "error");
        assert!(r.message.unwrap_or_default().contains("invalid parameters"));
    }
}
