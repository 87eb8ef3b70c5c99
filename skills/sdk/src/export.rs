//! The code behind [`crate::export_plugin!`]: manifest building and the
//! guarded run entry. Not part of the public API.

use std::cell::{Cell, RefCell};
use std::panic::{self, AssertUnwindSafe};
use std::sync::Once;

use serde::de::DeserializeOwned;

use crate::abi::{HostApi, RBytes, RunArgs};
use crate::manifest::{ERROR_OUTCOME, PluginManifest, Reply, SkillManifest};
use crate::skill::{Context, Skill, SkillError};

/// Runs one skill: the type-erased form stored in the generated table; it
/// writes the result frame into the buffer.
pub type Runner = unsafe fn(args: &RunArgs, host: *const HostApi, out: &mut Vec<u8>);

/// Builds the manifest entry of one skill.
pub type ManifestBuilder = fn() -> SkillManifest;

pub use crate::skill::schema_of;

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

/// Runs `S` with the arguments from the host, without any panic guard,
/// and writes its result frame ([`Reply`]) into `out`.
///
/// # Safety
/// `host` must be valid for the whole call; `args` strings must be valid.
pub unsafe fn run_skill<S: Skill>(args: &RunArgs, host: *const HostApi, out: &mut Vec<u8>) {
    // SAFETY: the host keeps the parameters alive for the call.
    let params = unsafe { args.params.as_bytes() };
    let params: S::Params = match parse_params(params) {
        Ok(p) => p,
        Err(e) => return Reply::error(&format!("invalid parameters for {}: {e}", S::NAME)).encode_into(out),
    };
    // SAFETY: host validity is the caller's contract; the state string
    // lives as long as the call.
    let mut ctx = unsafe { Context::from_host(host, args.state, args.seed, args.attempt) };
    match S::run(params, &mut ctx) {
        Ok(o) => {
            if o.name != ERROR_OUTCOME && !S::OUTCOMES.contains(&o.name.as_ref()) {
                let m = format!(
                    "skill {} returned outcome `{}`, which it does not declare (declared: {})",
                    S::NAME,
                    o.name,
                    S::OUTCOMES.join(", ")
                );
                return Reply::error(&m).encode_into(out);
            }
            let results = match o.results.as_ref().map(serde_json::to_vec).transpose() {
                Ok(r) => r,
                Err(e) => return Reply::error(&format!("could not serialise results: {e}")).encode_into(out),
            };
            Reply {
                outcome: &o.name,
                message: o.message.as_deref(),
                results: results.as_deref(),
                halted: ctx.is_cancelled(),
                panicked: false,
            }
            .encode_into(out);
        }
        Err(SkillError::Halted) => Reply {
            halted: true,
            ..Reply::error("halted")
        }
        .encode_into(out),
        Err(SkillError::Failed(m)) => Reply::error(&m).encode_into(out),
    }
}

/// Result frames smaller than this are kept for the next run on the
/// thread that frees them, so a chain of instant skills allocates nothing.
const SPARE_UP_TO: usize = 4096;

thread_local! {
    static SPARE: RefCell<Vec<u8>> = const { RefCell::new(Vec::new()) };
}

/// A buffer for the next frame: this thread's spare, or a new one.
fn frame_buffer() -> Vec<u8> {
    SPARE
        .try_with(|s| std::mem::take(&mut *s.borrow_mut()))
        .unwrap_or_default()
}

/// Frees a frame the host is done with: kept as this thread's spare when
/// it is small and the thread has none, dropped otherwise.
unsafe extern "C" fn recycle(ptr: *mut u8, len: usize, cap: usize) {
    // SAFETY: the parts of a Vec<u8> of this binary, handed over by
    // `dispatch` and freed once by the host.
    let mut v = Some(unsafe { Vec::from_raw_parts(ptr, len, cap) });
    if cap <= SPARE_UP_TO {
        let _ = SPARE.try_with(|s| {
            if let Ok(mut s) = s.try_borrow_mut()
                && s.capacity() == 0
            {
                *s = v.take().unwrap_or_default();
            }
        });
    }
    drop(v);
}

/// Parameters from their JSON; an empty object (a state without
/// parameters) is read without parsing any text.
fn parse_params<P: DeserializeOwned>(json: &[u8]) -> Result<P, serde_json::Error> {
    if json.is_empty() || json == b"{}" {
        let empty =
            serde::de::value::MapDeserializer::<_, serde::de::value::Error>::new(std::iter::empty::<((), ())>());
        if let Ok(p) = P::deserialize(empty) {
            return Ok(p);
        }
        return serde_json::from_slice(b"{}");
    }
    serde_json::from_slice(json)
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
    let mut out = frame_buffer();
    match runners.get(skill as usize) {
        None => Reply::error(&format!("plugin has no skill number {skill}")).encode_into(&mut out),
        Some(runner) if !args.is_null() && !host.is_null() => {
            IN_SKILL.with(|f| f.set(true));
            // SAFETY: pointers checked non-null; validity is the host's contract.
            let r = panic::catch_unwind(AssertUnwindSafe(|| unsafe { runner(&*args, host, &mut out) }));
            IN_SKILL.with(|f| f.set(false));
            if let Err(payload) = r {
                let text = panic_text(payload.as_ref());
                let place = PANIC_WHERE.with(|w| w.borrow_mut().take());
                let m = match place {
                    Some(p) => format!("skill panicked at {p}: {text}"),
                    None => format!("skill panicked: {text}"),
                };
                Reply {
                    panicked: true,
                    ..Reply::error(&m)
                }
                .encode_into(&mut out);
            }
        }
        Some(_) => Reply::error("host passed a null pointer").encode_into(&mut out),
    }
    let mut out = std::mem::ManuallyDrop::new(out);
    RBytes {
        ptr: out.as_mut_ptr(),
        len: out.len(),
        cap: out.capacity(),
        free: Some(recycle),
    }
}
