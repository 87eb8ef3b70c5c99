//! The code behind [`crate::export_plugin!`]: manifest building and the
//! guarded run entry. Not part of the public API.

use std::cell::{Cell, RefCell};
use std::panic::{self, AssertUnwindSafe};
use std::sync::Once;

use schemars::JsonSchema;

use crate::abi::{HostApi, RBytes, RunArgs};
use crate::manifest::{ERROR_OUTCOME, PluginManifest, RunResult, SkillManifest};
use crate::skill::{Context, Skill, SkillError};

/// Runs one skill: the type-erased form stored in the generated table.
pub type Runner = unsafe fn(args: &RunArgs, host: *const HostApi) -> RunResult;

/// Builds the manifest entry of one skill.
pub type ManifestBuilder = fn() -> SkillManifest;

/// The JSON Schema of `T` as a value.
pub fn schema_of<T: JsonSchema>() -> serde_json::Value {
    serde_json::to_value(schemars::schema_for!(T)).unwrap_or(serde_json::Value::Null)
}

/// The manifest entry of `S`.
pub fn manifest_for<S: Skill>() -> SkillManifest {
    SkillManifest {
        name: S::NAME.to_owned(),
        description: S::DESCRIPTION.to_owned(),
        outcomes: S::OUTCOMES.iter().map(|s| (*s).to_owned()).collect(),
        params: schema_of::<S::Params>(),
        results: schema_of::<S::Results>(),
        feedback: S::FEEDBACK.schema(),
    }
}

/// Serialises the plugin manifest for the host.
pub fn manifest(plugin: &str, version: &str, skills: &[ManifestBuilder]) -> RBytes {
    let m = PluginManifest {
        plugin: plugin.to_owned(),
        version: version.to_owned(),
        skills: skills.iter().map(|b| b()).collect(),
    };
    RBytes::from_vec(serde_json::to_vec(&m).unwrap_or_default())
}

/// Runs `S` with the arguments from the host, without any panic guard.
///
/// # Safety
/// `host` must be valid for the whole call; `args` strings must be valid.
pub unsafe fn run_skill<S: Skill>(args: &RunArgs, host: *const HostApi) -> RunResult {
    // SAFETY: the host keeps both strings alive for the call.
    let (state, params) = unsafe { (args.state.to_string_lossy(), args.params.as_bytes()) };
    let params: S::Params = match serde_json::from_slice(params) {
        Ok(p) => p,
        Err(e) => return RunResult::error(format!("invalid parameters for {}: {e}", S::NAME)),
    };
    // SAFETY: host validity is the caller's contract.
    let mut ctx = unsafe { Context::from_host(host, state, args.seed, args.attempt) };
    match S::run(params, &mut ctx) {
        Ok(out) => {
            if out.name != ERROR_OUTCOME && !S::OUTCOMES.contains(&out.name.as_str()) {
                return RunResult::error(format!(
                    "skill {} returned outcome `{}`, which it does not declare (declared: {})",
                    S::NAME,
                    out.name,
                    S::OUTCOMES.join(", ")
                ));
            }
            let results = match out.results.map(serde_json::to_value).transpose() {
                Ok(r) => r,
                Err(e) => return RunResult::error(format!("could not serialise results: {e}")),
            };
            RunResult {
                outcome: out.name,
                results,
                message: out.message,
                halted: ctx.is_cancelled(),
                panicked: false,
            }
        }
        Err(SkillError::Halted) => RunResult {
            outcome: ERROR_OUTCOME.to_owned(),
            results: None,
            message: Some("halted".to_owned()),
            halted: true,
            panicked: false,
        },
        Err(SkillError::Failed(m)) => RunResult::error(m),
    }
}

thread_local! {
    static IN_SKILL: Cell<bool> = const { Cell::new(false) };
    static PANIC_WHERE: RefCell<Option<String>> = const { RefCell::new(None) };
}

static HOOK: Once = Once::new();

/// Installs (once) a panic hook that, on a thread running a skill, records
/// where the panic happened instead of printing it; elsewhere it defers to
/// the previous hook.
fn install_hook() {
    HOOK.call_once(|| {
        let previous = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if IN_SKILL.with(Cell::get) {
                let location = info.location().map(|l| format!("{}:{}", l.file(), l.line()));
                PANIC_WHERE.with(|w| *w.borrow_mut() = location);
            } else {
                previous(info);
            }
        }));
    });
}

fn panic_text(payload: &(dyn std::any::Any + Send)) -> String {
    if let Some(s) = payload.downcast_ref::<&str>() {
        (*s).to_owned()
    } else if let Some(s) = payload.downcast_ref::<String>() {
        s.clone()
    } else {
        "(non-string panic payload)".to_owned()
    }
}

/// The guarded entry the generated `run` symbol calls: any panic in the
/// skill is caught here, inside the plugin, and becomes the `error`
/// outcome with the panic message.
///
/// # Safety
/// `args` and `host` must be valid pointers from the host.
pub unsafe fn dispatch(runners: &[Runner], skill: u32, args: *const RunArgs, host: *const HostApi) -> RBytes {
    install_hook();
    let result = match runners.get(skill as usize) {
        None => RunResult::error(format!("plugin has no skill number {skill}")),
        Some(runner) if !args.is_null() && !host.is_null() => {
            IN_SKILL.with(|f| f.set(true));
            // SAFETY: pointers checked non-null; validity is the host's contract.
            let r = panic::catch_unwind(AssertUnwindSafe(|| unsafe { runner(&*args, host) }));
            IN_SKILL.with(|f| f.set(false));
            match r {
                Ok(r) => r,
                Err(payload) => {
                    let text = panic_text(payload.as_ref());
                    let place = PANIC_WHERE.with(|w| w.borrow_mut().take());
                    let mut r = RunResult::error(match place {
                        Some(p) => format!("skill panicked at {p}: {text}"),
                        None => format!("skill panicked: {text}"),
                    });
                    r.panicked = true;
                    r
                }
            }
        }
        Some(_) => RunResult::error("host passed a null pointer"),
    };
    let bytes = serde_json::to_vec(&result).unwrap_or_else(|_| br#"{"outcome":"error"}"#.to_vec());
    RBytes::from_vec(bytes)
}
