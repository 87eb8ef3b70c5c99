//! One plugin library opened in this process: the dynamic loading, the
//! handshake (ABI and SDK versions, the function table, the manifest) and
//! the inline call. Used by the registry (`plugins::plugin`) and by a skill
//! host process ([`crate::plugins::hosting`]).

use std::path::{Path, PathBuf};

use mission_sdk::abi::{self, EntryFn, HostApi, PluginHeader, PluginVTable, RStr, RunArgs};
use mission_sdk::manifest::PluginManifest;

use crate::plugins::call::{Frame, Returned};

/// Why a file was not loaded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum LoadError {
    /// Not a shared library this system can load.
    #[error("{path}: not a loadable shared library: {reason}")]
    NotALibrary {
        /// The file.
        path: PathBuf,
        /// What the dynamic loader said.
        reason: String,
    },
    /// A library without the plugin entry symbol.
    #[error("{path}: not a mission plugin: it does not export `{symbol}`")]
    NoEntry {
        /// The file.
        path: PathBuf,
        /// The missing symbol.
        symbol: &'static str,
    },
    /// Handshake refused.
    #[error(
        "{path}: refused: {what} mismatch: the plugin has {plugin}, this runtime has {host}; rebuild the plugin against mission-sdk {} (any rustc)",
        abi::SDK_VERSION
    )]
    Mismatch {
        /// The file.
        path: PathBuf,
        /// Which field differs.
        what: &'static str,
        /// The plugin's value.
        plugin: String,
        /// The runtime's value.
        host: String,
    },
    /// The plugin answered, but not sensibly.
    #[error("{path}: refused: {reason}")]
    Broken {
        /// The file.
        path: PathBuf,
        /// What is wrong.
        reason: String,
    },
}

/// A plugin library loaded in this process, its handshake passed. Never
/// unloaded.
pub struct Library {
    /// The file it came from (the one messages name).
    pub path: PathBuf,
    /// What it declared.
    pub manifest: PluginManifest,
    vtable: &'static PluginVTable,
}

impl std::fmt::Debug for Library {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Library")
            .field("path", &self.path)
            .finish_non_exhaustive()
    }
}

impl Library {
    /// Runs skill `index` and returns its result frame, in the plugin's
    /// own buffer.
    pub(crate) fn run_index(&self, index: u32, args: &RunArgs, host: &HostApi) -> Returned {
        // SAFETY: the vtable was accepted by the handshake; args and host
        // outlive the call; the buffer is freed by the plugin's allocator
        // when the `Returned` is dropped.
        let bytes = unsafe { (self.vtable.run)(index, args, host) };
        Returned::checked(Frame::Plugin(bytes), &self.path)
    }
}

pub(crate) fn check_manifest(path: &Path, bytes: &[u8]) -> Result<PluginManifest, LoadError> {
    let manifest: PluginManifest = serde_json::from_slice(bytes).map_err(|e| LoadError::Broken {
        path: path.to_owned(),
        reason: format!("its manifest is not readable: {e}"),
    })?;
    for s in &manifest.skills {
        if !crate::model::mission::valid_name(&s.name) {
            return Err(LoadError::Broken {
                path: path.to_owned(),
                reason: format!("it declares a skill with an invalid name `{}`", s.name),
            });
        }
    }
    Ok(manifest)
}

/// Opens `open` in this process and performs the handshake; messages name
/// `path` (the file `open` is a snapshot of).
pub fn open_as(open: &Path, path: &Path) -> Result<Library, LoadError> {
    // SAFETY: loading a library runs its initialisers; that is the point of
    // a plugin. It is never unloaded (leaked below).
    let lib = unsafe { libloading::Library::new(open) }.map_err(|e| LoadError::NotALibrary {
        path: path.to_owned(),
        reason: error_chain(&e).replace(&open.display().to_string(), &path.display().to_string()),
    })?;
    let lib: &'static libloading::Library = Box::leak(Box::new(lib));
    // SAFETY: the symbol's type is fixed by the SDK for every ABI version.
    let entry: EntryFn = unsafe { lib.get::<EntryFn>(abi::ENTRY_SYMBOL.as_bytes()) }
        .map(|s| *s)
        .map_err(|_| LoadError::NoEntry {
            path: path.to_owned(),
            symbol: abi::ENTRY_SYMBOL,
        })?;
    // SAFETY: the entry returns a pointer to a static header.
    let header: *const PluginHeader = unsafe { entry() };
    if header.is_null() {
        return Err(LoadError::Broken {
            path: path.to_owned(),
            reason: "its entry returned no header".to_owned(),
        });
    }
    // SAFETY: non-null, static; the first three fields are frozen across
    // ABI versions, so reading them is sound whatever version it speaks.
    let header: &'static PluginHeader = unsafe { &*header };
    let mismatch = |what, plugin: String, host: &str| LoadError::Mismatch {
        path: path.to_owned(),
        what,
        plugin,
        host: host.to_owned(),
    };
    if header.abi_version != abi::ABI_VERSION {
        return Err(mismatch(
            "plugin ABI version",
            header.abi_version.to_string(),
            &abi::ABI_VERSION.to_string(),
        ));
    }
    // SAFETY: ABI version matches: both strings are static views.
    let (sdk, rustc) = unsafe {
        (
            bounded(header.sdk_version).to_string_lossy(),
            bounded(header.rustc_version).to_string_lossy(),
        )
    };
    if !sdk_compatible(&sdk, abi::SDK_VERSION) {
        return Err(mismatch("mission-sdk version", sdk, abi::SDK_VERSION));
    }
    // The compiler is not compared: nothing Rust-specific crosses the
    // boundary (only `#[repr(C)]` tables, `extern "C"` functions and JSON
    // bytes; each side frees what it allocated; panics are caught inside
    // the plugin). It is logged for the record.
    if rustc != abi::RUSTC_VERSION {
        tracing::debug!(
            "{}: built with {rustc}; this runtime with {}",
            path.display(),
            abi::RUSTC_VERSION
        );
    }
    if header.vtable.is_null() {
        return Err(LoadError::Broken {
            path: path.to_owned(),
            reason: "its header has no function table".to_owned(),
        });
    }
    // SAFETY: checked non-null; static in the plugin, which is never unloaded.
    let vtable: &'static PluginVTable = unsafe { &*header.vtable };
    if vtable.size < std::mem::size_of::<PluginVTable>() {
        return Err(LoadError::Broken {
            path: path.to_owned(),
            reason: format!("its function table is too small ({} bytes)", vtable.size),
        });
    }
    // SAFETY: accepted vtable; the buffer is freed by its allocator.
    let bytes = unsafe { (vtable.manifest)().into_vec() };
    let manifest = check_manifest(path, &bytes)?;
    Ok(Library {
        path: path.to_owned(),
        manifest,
        vtable,
    })
}

/// Whether a plugin built against mission-sdk `plugin` can be used by a
/// runtime built against `host`: the same version under Cargo's semver
/// rules (same major; for 0.x, same minor; any patch, older or newer). The
/// JSON documents and the code `export_plugin!` generates only change
/// with such a version, together with the ABI version when the tables do.
pub fn sdk_compatible(plugin: &str, host: &str) -> bool {
    fn parts(v: &str) -> Option<(u64, u64)> {
        let core = v.split(['-', '+']).next()?;
        let mut it = core.split('.').map(|x| x.parse::<u64>());
        let major = it.next()?.ok()?;
        let minor = it.next()?.ok()?;
        it.next()?.ok()?;
        Some((major, minor))
    }
    match (parts(plugin), parts(host)) {
        (Some((0, a)), Some((0, b))) => a == b,
        (Some((a, _)), Some((b, _))) => a == b,
        _ => plugin == host,
    }
}

/// The SDK versions [`sdk_compatible`] accepts for a runtime built against
/// `host`, in words (`0.1.x`).
pub fn sdk_range(host: &str) -> String {
    let mut p = host.split('.');
    match (p.next(), p.next()) {
        (Some("0"), Some(minor)) => format!("0.{minor}.x"),
        (Some(major), _) => format!("{major}.x"),
        _ => host.to_owned(),
    }
}

/// An error with its sources (libloading puts the `dlerror` text there).
fn error_chain(e: &dyn std::error::Error) -> String {
    let mut s = e.to_string();
    let mut cur = e.source();
    while let Some(c) = cur {
        s.push_str(": ");
        s.push_str(&c.to_string());
        cur = c.source();
    }
    s
}

/// Caps a version string read from a foreign header (defence against a
/// garbage length).
fn bounded(s: RStr) -> RStr {
    RStr {
        ptr: s.ptr,
        len: if s.ptr.is_null() { 0 } else { s.len.min(256) },
    }
}

#[cfg(test)]
mod tests {
    use super::sdk_compatible;

    #[test]
    fn sdk_versions_are_compatible_under_semver() {
        assert!(sdk_compatible("0.1.0", "0.1.0"));
        assert!(sdk_compatible("0.1.7", "0.1.0"));
        assert!(sdk_compatible("0.1.0", "0.1.7"));
        assert!(!sdk_compatible("0.2.0", "0.1.0"));
        assert!(!sdk_compatible("1.0.0", "0.1.0"));
        assert!(sdk_compatible("1.4.2", "1.0.0"));
        assert!(!sdk_compatible("2.0.0", "1.9.9"));
        assert!(!sdk_compatible("garbage", "0.1.0"));
    }
}
