//! # mission-sdk: write skills for the mission runtime
//!
//! A plugin is a `cdylib` crate that depends on this crate alone (it
//! re-exports the [`serde`], [`serde_json`] and [`schemars`] it needs),
//! implements [`Skill`] once per skill and calls [`export_plugin!`] once:
//!
//! ```toml
//! [lib]
//! crate-type = ["cdylib"]
//!
//! [dependencies]
//! mission-sdk = { path = "../mission/skills/sdk" }
//! ```
//!
//! ```
//! use mission_sdk::schemars::JsonSchema;
//! use mission_sdk::serde::Deserialize;
//! use mission_sdk::{Context, NoResults, Outcome, Skill, SkillError, export_plugin};
//!
//! pub struct Hello;
//!
//! #[derive(Deserialize, JsonSchema)]
//! #[serde(crate = "mission_sdk::serde", deny_unknown_fields)]
//! #[schemars(crate = "mission_sdk::schemars")]
//! pub struct HelloParams {
//!     /// Who to greet.
//!     pub name: String,
//! }
//!
//! impl Skill for Hello {
//!     const NAME: &'static str = "Hello";
//!     const OUTCOMES: &'static [&'static str] = &["done"];
//!     type Params = HelloParams;
//!     type Results = NoResults;
//!     fn run(p: HelloParams, ctx: &mut Context) -> Result<Outcome<NoResults>, SkillError> {
//!         ctx.feedback(&format!("hello, {}", p.name));
//!         Ok(Outcome::new("done"))
//!     }
//! }
//!
//! export_plugin!(Hello);
//! ```
//!
//! Build it with `cargo build`, then point the runtime at the library
//! (`mission --plugins target/debug run mission.yaml`, or
//! `MISSION_PLUGIN_PATH`).
//!
//! ## What the runtime guarantees a skill
//!
//! - Parameters arrive already validated against the schema derived from
//!   [`Skill::Params`] and with blackboard references resolved.
//! - A panic inside [`Skill::run`] is caught inside the plugin (by the code
//!   [`export_plugin!`] generates) and ends the state with the `error`
//!   outcome and the panic message; the runtime and other skills go on.
//! - [`Context::rng`] is seeded from the mission's `--seed`, the state path
//!   and the attempt number, so runs are reproducible.
//! - Halting is cooperative: [`Context::sleep`] and [`Context::check`]
//!   return [`SkillError::Halted`] when the state is being exited.
//!
//! ## Layout
//!
//! - [`abi`]: the `#[repr(C)]` boundary (handshake header, tables, buffers).
//! - [`manifest`]: the JSON documents that cross it.
//! - `skill`: the [`Skill`] trait, [`Outcome`], [`SkillError`], [`Context`].
//! - [`net`]: the zenoh bus through the host's session (publish, subscribe,
//!   query, liveliness), without linking zenoh.
//! - [`robot`]: [`robot::RobotLink`], a client of the robot interface.
//! - [`hand`]: [`hand::HandLink`], a client of a two-finger hand.
//! - [`rope`]: [`rope::RopeLink`], a client of a rope arm.
//! - [`testing`]: run a skill in-process in unit tests, without the runtime.

#![warn(missing_docs)]

pub mod abi;
#[doc(hidden)]
pub mod export;
pub mod hand;
pub mod manifest;
pub mod net;
pub mod robot;
pub mod rope;
mod skill;
pub mod testing;

pub use manifest::ERROR_OUTCOME;
pub use rand_chacha::ChaCha8Rng;
pub use skill::{Context, FeedbackSchema, Level, NoParams, NoResults, Outcome, Skill, SkillError};

/// Re-exported so a plugin depends on this crate alone: derive with
/// `#[schemars(crate = "mission_sdk::schemars")]`.
pub use schemars;
/// Re-exported so a plugin depends on this crate alone: derive with
/// `#[serde(crate = "mission_sdk::serde")]`.
pub use serde;
/// Re-exported for building results and feedback values.
pub use serde_json;

/// Re-exported so plugins can use the same random traits as [`ChaCha8Rng`].
pub use rand;

/// Exports the listed skill types from this plugin.
///
/// Generates the one `extern "C"` entry symbol ([`abi::ENTRY_SYMBOL`]) with
/// the version handshake, the manifest function, and a `run` function that
/// catches every panic inside the plugin. Call it once per plugin crate.
#[macro_export]
macro_rules! export_plugin {
    ($($skill:ty),+ $(,)?) => {
        const _: () = {
            unsafe extern "C" fn __mission_manifest() -> $crate::abi::RBytes {
                $crate::export::manifest(
                    env!("CARGO_PKG_NAME"),
                    env!("CARGO_PKG_VERSION"),
                    &[$($crate::export::manifest_for::<$skill>),+],
                )
            }

            unsafe extern "C" fn __mission_run(
                skill: u32,
                args: *const $crate::abi::RunArgs,
                host: *const $crate::abi::HostApi,
            ) -> $crate::abi::RBytes {
                const RUNNERS: &[$crate::export::Runner] = &[$($crate::export::run_skill::<$skill>),+];
                // SAFETY: pointers come from the host, which guarantees them.
                unsafe { $crate::export::dispatch(RUNNERS, skill, args, host) }
            }

            static __MISSION_VTABLE: $crate::abi::PluginVTable = $crate::abi::PluginVTable {
                size: ::std::mem::size_of::<$crate::abi::PluginVTable>(),
                manifest: __mission_manifest,
                run: __mission_run,
            };

            static __MISSION_HEADER: $crate::abi::PluginHeader = $crate::abi::PluginHeader {
                abi_version: $crate::abi::ABI_VERSION,
                sdk_version: $crate::abi::RStr::from_static($crate::abi::SDK_VERSION),
                rustc_version: $crate::abi::RStr::from_static($crate::abi::RUSTC_VERSION),
                vtable: &__MISSION_VTABLE,
            };

            /// The plugin's entry: returns the handshake header.
            #[unsafe(no_mangle)]
            pub extern "C" fn mission_plugin_entry() -> *const $crate::abi::PluginHeader {
                &__MISSION_HEADER
            }
        };
    };
}
