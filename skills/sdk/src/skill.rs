//! The [`Skill`] trait a plugin author implements, and the [`Context`] a
//! running skill talks to the runtime through.

use std::borrow::Cow;
use std::fmt;
use std::time::Duration;

use rand_chacha::ChaCha8Rng;
use rand_chacha::rand_core::SeedableRng;
use schemars::JsonSchema;
use serde::Serialize;
use serde::de::DeserializeOwned;

use crate::abi::{HostApi, RStr, table_has};

/// A skill: one leaf behaviour a mission state can run.
///
/// ```
/// use mission_sdk::{Context, NoResults, Outcome, Skill, SkillError};
/// use schemars::JsonSchema;
/// use serde::Deserialize;
///
/// /// Waits, then says `done`.
/// pub struct Wait;
///
/// #[derive(Deserialize, JsonSchema)]
/// #[serde(deny_unknown_fields)]
/// pub struct WaitParams {
///     /// How long to wait, in seconds.
///     #[serde(default)]
///     pub seconds: f64,
/// }
///
/// impl Skill for Wait {
///     const NAME: &'static str = "Wait";
///     const DESCRIPTION: &'static str = "Waits, then says done";
///     const OUTCOMES: &'static [&'static str] = &["done"];
///     type Params = WaitParams;
///     type Results = NoResults;
///
///     fn run(p: WaitParams, ctx: &mut Context) -> Result<Outcome<NoResults>, SkillError> {
///         ctx.sleep(std::time::Duration::from_secs_f64(p.seconds))?;
///         Ok(Outcome::new("done"))
///     }
/// }
/// ```
pub trait Skill {
    /// Name used in mission files; unique among loaded skills.
    const NAME: &'static str;
    /// One line shown by `mission skills`.
    const DESCRIPTION: &'static str = "";
    /// Every outcome [`Skill::run`] can return (the runtime adds `error`).
    const OUTCOMES: &'static [&'static str];
    /// The parameters, read from the state's `params` (a JSON object). Use
    /// `#[serde(deny_unknown_fields)]` and `#[serde(default)]`: the schema
    /// derived from this type is what missions are validated against.
    type Params: DeserializeOwned + JsonSchema;
    /// The results the skill can return, written to the blackboard through
    /// the state's `results` mapping. Use [`NoResults`] when there are none.
    type Results: Serialize + JsonSchema;
    /// The shape of what the skill reports through [`Context::feedback`]:
    /// `FeedbackSchema::of::<MyFeedback>()` (a `Serialize + JsonSchema`
    /// struct of the values a monitor should plot), or none. It is part of
    /// the manifest, so monitors pick the numeric fields to plot without
    /// knowing the plugin: `mission web` plots every number and every
    /// fixed-size array of numbers (`[f64; 3]`: three lines), draws a field
    /// named `base` or `pose` of three numbers (x m, y m, heading rad, world
    /// frame) as the robot's path on the map, and a field `path` of `[x, y]`
    /// pairs as its planned route.
    const FEEDBACK: FeedbackSchema = FeedbackSchema::NONE;

    /// Runs the skill to completion. Long-running skills call
    /// [`Context::sleep`], [`Context::check`] or [`Context::is_cancelled`]
    /// often enough to halt promptly.
    fn run(params: Self::Params, ctx: &mut Context) -> Result<Outcome<Self::Results>, SkillError>;
}

/// The JSON Schema of `T` as a value.
pub fn schema_of<T: JsonSchema>() -> serde_json::Value {
    serde_json::to_value(schemars::schema_for!(T)).unwrap_or(serde_json::Value::Null)
}

/// The declared feedback of a skill (see [`Skill::FEEDBACK`]).
#[derive(Clone, Copy)]
pub struct FeedbackSchema(Option<fn() -> serde_json::Value>);

impl FeedbackSchema {
    /// The skill reports no feedback, or none worth declaring.
    pub const NONE: Self = Self(None);

    /// The skill's feedback values have the shape of `T`.
    pub const fn of<T: JsonSchema>() -> Self {
        Self(Some(schema_of::<T>))
    }

    /// The JSON Schema (`null` when none is declared).
    pub fn schema(&self) -> serde_json::Value {
        self.0.map_or(serde_json::Value::Null, |f| f())
    }
}

impl fmt::Debug for FeedbackSchema {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(if self.0.is_some() {
            "FeedbackSchema(declared)"
        } else {
            "FeedbackSchema::NONE"
        })
    }
}

/// Parameters type of a skill that takes none (`params:` may be left out
/// or be `{}`; any key is an error).
#[derive(Debug, Default, Clone, Copy, serde::Deserialize, JsonSchema)]
#[serde(deny_unknown_fields)]
pub struct NoParams {}

/// Results type of a skill that returns none.
#[derive(Debug, Default, Clone, Copy, Serialize, JsonSchema)]
#[schemars(deny_unknown_fields)]
pub struct NoResults {}

/// How a run ended: the outcome's name, optional results and message.
#[derive(Debug, Clone)]
pub struct Outcome<R> {
    pub(crate) name: Cow<'static, str>,
    pub(crate) results: Option<R>,
    pub(crate) message: Option<String>,
}

impl<R> Outcome<R> {
    /// An outcome without results.
    pub fn new(name: impl Into<Cow<'static, str>>) -> Self {
        Self {
            name: name.into(),
            results: None,
            message: None,
        }
    }

    /// Attaches results (written to the blackboard through `results:`).
    #[must_use]
    pub fn with_results(mut self, results: R) -> Self {
        self.results = Some(results);
        self
    }

    /// Attaches a human-readable message, journaled with the outcome.
    #[must_use]
    pub fn with_message(mut self, message: impl Into<String>) -> Self {
        self.message = Some(message.into());
        self
    }

    /// The outcome's name.
    pub fn name(&self) -> &str {
        &self.name
    }
}

/// Why a skill did not produce an outcome of its own.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum SkillError {
    /// The skill was asked to halt and stopped; the runtime decides what
    /// happens next.
    Halted,
    /// The skill failed; it ends with the `error` outcome and this message.
    Failed(String),
}

impl SkillError {
    /// A failure with a message.
    pub fn msg(message: impl fmt::Display) -> Self {
        Self::Failed(message.to_string())
    }
}

impl fmt::Display for SkillError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Self::Halted => f.write_str("halted"),
            Self::Failed(m) => f.write_str(m),
        }
    }
}

impl<E: std::error::Error> From<E> for SkillError {
    fn from(e: E) -> Self {
        Self::Failed(e.to_string())
    }
}

/// Log levels for [`Context::log`].
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u32)]
pub enum Level {
    /// Something went wrong.
    Error = 0,
    /// Something looks wrong.
    Warn = 1,
    /// Progress a user cares about.
    Info = 2,
    /// Detail for developers.
    Debug = 3,
    /// Even more detail.
    Trace = 4,
}

/// The running skill's handle on the runtime: cancellation, deadline,
/// feedback, logging, its seeded random generator and host services.
///
/// Everything goes through the host's narrow C table, so a plugin never
/// links the host's async runtime or its network stack.
pub struct Context {
    host: *const HostApi,
    /// The state path as the host passed it (valid for the run), or a
    /// repaired copy when it was not UTF-8.
    state: RStr,
    state_repaired: Option<String>,
    seed: u64,
    attempt: u32,
    /// Seeded on first use: a skill that draws nothing pays nothing.
    rng: Option<ChaCha8Rng>,
}

impl fmt::Debug for Context {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Context")
            .field("state", &self.state_path())
            .field("seed", &self.seed)
            .field("attempt", &self.attempt)
            .finish_non_exhaustive()
    }
}

impl Context {
    /// Builds a context; used by the code [`crate::export_plugin!`]
    /// generates.
    ///
    /// # Safety
    /// `host` must point to a valid [`HostApi`] for the whole run, and
    /// `state` to bytes that stay valid for the whole run too.
    #[doc(hidden)]
    pub unsafe fn from_host(host: *const HostApi, state: RStr, seed: u64, attempt: u32) -> Self {
        // SAFETY: the caller keeps `state` valid for the run.
        let bytes = unsafe { state.as_bytes() };
        let state_repaired = std::str::from_utf8(bytes)
            .is_err()
            .then(|| String::from_utf8_lossy(bytes).into_owned());
        Self {
            host,
            state,
            state_repaired,
            seed,
            attempt,
            rng: None,
        }
    }

    fn api(&self) -> &HostApi {
        // SAFETY: from_host's contract: valid for the whole run.
        unsafe { &*self.host }
    }

    pub(crate) fn host_api(&self) -> &HostApi {
        self.api()
    }

    /// Full path of the state running this skill.
    pub fn state_path(&self) -> &str {
        match &self.state_repaired {
            Some(s) => s,
            // SAFETY: checked to be UTF-8 in from_host; valid for the run.
            None => unsafe { std::str::from_utf8_unchecked(self.state.as_bytes()) },
        }
    }

    /// The seed of this run's random generator (derived from the mission's
    /// `--seed`, the state path and the attempt).
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// 0 for the first attempt, then 1, 2, ... when the state retries.
    pub fn attempt(&self) -> u32 {
        self.attempt
    }

    /// A seeded random generator: the same `--seed` gives the same numbers.
    pub fn rng(&mut self) -> &mut ChaCha8Rng {
        let seed = self.seed;
        self.rng.get_or_insert_with(|| ChaCha8Rng::seed_from_u64(seed))
    }

    /// True once the skill has been asked to halt.
    pub fn is_cancelled(&self) -> bool {
        let api = self.api();
        // SAFETY: function pointer and ctx come from the host for this run.
        unsafe { (api.cancelled)(api.ctx) }
    }

    /// `Err(SkillError::Halted)` once the skill has been asked to halt, so a
    /// loop can say `ctx.check()?;`.
    pub fn check(&self) -> Result<(), SkillError> {
        if self.is_cancelled() {
            Err(SkillError::Halted)
        } else {
            Ok(())
        }
    }

    /// Sleeps for `duration` on the mission's clock ([`Context::now`]: on
    /// a lockstep robot, the runtime steps it meanwhile), waking at once
    /// when asked to halt (then returns `Err(SkillError::Halted)`).
    pub fn sleep(&self, duration: Duration) -> Result<(), SkillError> {
        let api = self.api();
        // SAFETY: as in is_cancelled.
        let halted = unsafe { (api.wait)(api.ctx, duration.as_secs_f64()) };
        if halted { Err(SkillError::Halted) } else { Ok(()) }
    }

    /// The time now on the mission's clock, the one `timeout:`,
    /// [`Context::sleep`] and [`Context::time_left`] follow: the robot's
    /// time when the run drives a lockstep robot (the embedded simulator),
    /// else wall time since the run began. Measure a skill's own waits on
    /// it, not on `std::time::Instant`, so they last as long in a lockstep
    /// run as against the robot. (A host that does not offer the clock:
    /// wall time since this process first asked.)
    pub fn now(&self) -> Duration {
        let reply = self.host_call("clock.now", &serde_json::Value::Null);
        match reply.get("now").and_then(serde_json::Value::as_f64) {
            Some(t) if t.is_finite() => Duration::from_secs_f64(t.max(0.0)),
            _ => {
                static FIRST: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
                FIRST.get_or_init(std::time::Instant::now).elapsed()
            }
        }
    }

    /// Sleeps until `t` on the mission's clock ([`Context::now`]), waking
    /// at once when asked to halt (then returns `Err(SkillError::Halted)`).
    pub fn sleep_until(&self, t: Duration) -> Result<(), SkillError> {
        loop {
            let now = self.now();
            if now >= t {
                return self.check();
            }
            self.sleep(t - now)?;
        }
    }

    /// When the state's deadline comes, on the mission's clock
    /// ([`Context::now`]), if it has one.
    pub fn deadline(&self) -> Option<Duration> {
        self.time_left().map(|left| self.now() + left)
    }

    /// Time left before the state's deadline, if it has one (on the
    /// mission's clock).
    pub fn time_left(&self) -> Option<Duration> {
        let api = self.api();
        // SAFETY: as in is_cancelled.
        let t = unsafe { (api.time_left)(api.ctx) };
        if t.is_finite() {
            Some(Duration::from_secs_f64(t.max(0.0)))
        } else {
            None
        }
    }

    /// True while the mission is paused. A skill that moves a robot should
    /// hold still while this is true.
    pub fn is_paused(&self) -> bool {
        let api = self.api();
        // SAFETY: as in is_cancelled.
        unsafe { (api.paused)(api.ctx) }
    }

    /// Blocks while the mission is paused (checking every 20 ms), returning
    /// `Err(SkillError::Halted)` if asked to halt meanwhile.
    pub fn wait_while_paused(&self) -> Result<(), SkillError> {
        while self.is_paused() {
            self.sleep(Duration::from_millis(20))?;
        }
        self.check()
    }

    /// Reports progress; journaled as `skill_feedback` and shown live.
    pub fn feedback(&self, value: &impl Serialize) {
        if let Ok(json) = serde_json::to_vec(value) {
            let api = self.api();
            // SAFETY: as in is_cancelled; json outlives the call.
            unsafe { (api.feedback)(api.ctx, RStr::new(&json)) }
        }
    }

    /// Logs through the runtime's logger and journal.
    pub fn log(&self, level: Level, message: impl AsRef<str>) {
        let api = self.api();
        let m = message.as_ref();
        // SAFETY: as in is_cancelled; m outlives the call.
        unsafe { (api.log)(api.ctx, level as u32, RStr::new(m.as_bytes())) }
    }

    /// Calls a named host service with a JSON request and returns its JSON
    /// reply. Unknown services reply `{"error": "..."}`.
    pub fn host_call(&self, service: &str, request: &serde_json::Value) -> serde_json::Value {
        let api = self.api();
        let end = std::mem::offset_of!(HostApi, call) + std::mem::size_of::<usize>();
        if !table_has(api.size, end) {
            return serde_json::json!({"error": "host has no generic call table"});
        }
        let req = serde_json::to_vec(request).unwrap_or_default();
        // SAFETY: as in is_cancelled; the reply is freed by its allocator.
        let reply = unsafe {
            let b = (api.call)(api.ctx, RStr::new(service.as_bytes()), RStr::new(&req));
            b.into_vec()
        };
        serde_json::from_slice(&reply).unwrap_or_else(|e| serde_json::json!({"error": e.to_string()}))
    }
}
