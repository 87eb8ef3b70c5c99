//! A standalone skill plugin: results, feedback, logs and a skill without
//! parameters, with `mission-sdk` as its only dependency.

use mission_sdk::schemars::JsonSchema;
use mission_sdk::serde::{Deserialize, Serialize};
use mission_sdk::{Context, FeedbackSchema, Level, NoParams, NoResults, Outcome, Skill, SkillError, export_plugin};

/// Counts up to a number, one step per period, reporting progress.
pub struct Count;

/// Parameters of [`Count`].
#[derive(Deserialize, JsonSchema)]
#[serde(crate = "mission_sdk::serde", deny_unknown_fields)]
#[schemars(crate = "mission_sdk::schemars")]
pub struct CountParams {
    /// Where to stop.
    pub to: u32,
    /// Seconds between steps.
    #[serde(default)]
    pub period: f64,
}

/// Results of [`Count`].
#[derive(Serialize, JsonSchema)]
#[serde(crate = "mission_sdk::serde")]
#[schemars(crate = "mission_sdk::schemars")]
pub struct CountResults {
    /// How far it counted.
    pub counted: u32,
}

/// What [`Count`] reports after each step (declared, so monitors can plot it).
#[derive(Serialize, JsonSchema)]
#[serde(crate = "mission_sdk::serde")]
#[schemars(crate = "mission_sdk::schemars")]
pub struct CountFeedback {
    /// The count so far.
    pub count: u32,
}

impl Skill for Count {
    const NAME: &'static str = "Count";
    const DESCRIPTION: &'static str = "Counts to `to`, reporting each step";
    const OUTCOMES: &'static [&'static str] = &["done"];
    type Params = CountParams;
    type Results = CountResults;
    const FEEDBACK: FeedbackSchema = FeedbackSchema::of::<CountFeedback>();
    fn run(p: CountParams, ctx: &mut Context) -> Result<Outcome<CountResults>, SkillError> {
        for i in 1..=p.to {
            ctx.sleep(std::time::Duration::from_secs_f64(p.period.max(0.0)))?; // returns Err(Halted) on halt
            ctx.feedback(&CountFeedback { count: i });
        }
        ctx.log(Level::Info, format!("counted to {}", p.to));
        Ok(Outcome::new("done").with_results(CountResults { counted: p.to }))
    }
}

/// Says hello; takes no parameters.
pub struct Hello;

impl Skill for Hello {
    const NAME: &'static str = "Hello";
    const DESCRIPTION: &'static str = "Logs a greeting";
    const OUTCOMES: &'static [&'static str] = &["done"];
    type Params = NoParams;
    type Results = NoResults;
    fn run(_: NoParams, ctx: &mut Context) -> Result<Outcome<NoResults>, SkillError> {
        ctx.log(Level::Info, "hello");
        Ok(Outcome::new("done"))
    }
}

export_plugin!(Count, Hello);
