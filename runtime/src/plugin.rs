//! Finding, checking and calling skill plugins.
//!
//! Every plugin file is first copied into a private, sealed in-memory
//! snapshot, and probed by a skill host process that loads the snapshot and
//! performs the handshake (ABI version, SDK version); a file the loader
//! crashes on, or that fails the handshake, is reported with its reason and
//! skipped, and the runtime goes on with the plugins that loaded. Skills
//! then run in host processes ([`Isolation::Process`], the default) or in
//! this process ([`Isolation::Inline`]). Libraries loaded into a process
//! are never unloaded.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use std::sync::OnceLock;
use std::time::Duration;

use mission_sdk::abi::{self, EntryFn, HostApi, PluginHeader, PluginVTable, RBytes, RStr, RunArgs};
use mission_sdk::manifest::{PluginManifest, Reply, SkillManifest};

use crate::hosting::client::{Hosted, Snapshot, host_exe};
use crate::mission::Catalog;

/// Where a plugin's skills run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, clap::ValueEnum, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Isolation {
    /// In a skill host process per concurrent run: a skill that crashes,
    /// exits or ignores a halt fails its state, never the runtime.
    #[default]
    Process,
    /// In the runtime process, on the state's thread: the fastest path,
    /// but a crashing skill takes the runtime with it.
    Inline,
}

/// File-name prefix of the plugins this workspace builds; the runtime looks
/// for them in its own build output.
pub const WORKSPACE_PREFIX: &str = "mission_plugin_";

/// Environment variable with extra plugin directories or files
/// (`:`-separated, like `PATH`).
pub const PATH_ENV: &str = "MISSION_PLUGIN_PATH";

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

/// A loaded plugin.
#[derive(Debug)]
pub struct Plugin {
    /// The file it came from.
    pub path: PathBuf,
    /// What it declared.
    pub manifest: PluginManifest,
    /// Where its skills run now.
    pub isolation: Isolation,
    hosted: Option<Hosted>,
    inline: OnceLock<&'static PluginVTable>,
}

impl Plugin {
    /// Runs skill `index` in this process and returns its result frame,
    /// in the plugin's own buffer. Only for a plugin loaded in this process.
    pub(crate) fn run_index(&self, index: u32, args: &RunArgs, host: &HostApi) -> Returned {
        let Some(vtable) = self.inline.get() else {
            return Returned::error("the plugin is not loaded in this process");
        };
        // SAFETY: the vtable was accepted by the handshake; args and host
        // outlive the call; the buffer is freed by the plugin's allocator
        // when the `Returned` is dropped.
        let bytes = unsafe { (vtable.run)(index, args, host) };
        Returned::checked(Frame::Plugin(bytes), &self.path)
    }

    /// Loads the plugin into this process (from its snapshot) so its skills
    /// can run inline.
    fn load_inline(&self) -> Result<(), LoadError> {
        if self.inline.get().is_some() {
            return Ok(());
        }
        let open = match &self.hosted {
            Some(h) => h.snapshot().proc_path(),
            None => self.path.clone(),
        };
        let p = load_plugin_as(&open, &self.path)?;
        if p.manifest != self.manifest {
            return Err(LoadError::Broken {
                path: self.path.clone(),
                reason: "its manifest changed between the probe and loading".to_owned(),
            });
        }
        if let Some(v) = p.inline.get() {
            let _ = self.inline.set(v);
        }
        Ok(())
    }
}

/// A skill offered by a loaded plugin.
#[derive(Debug, Clone)]
pub struct SkillEntry {
    /// Its manifest.
    pub manifest: SkillManifest,
    /// Index of its plugin in [`Registry::plugins`].
    pub plugin: usize,
    /// Its index within the plugin.
    pub index: u32,
}

/// Every loaded plugin and skill, and the files that were refused.
#[derive(Debug, Default)]
pub struct Registry {
    /// Loaded plugins.
    pub plugins: Vec<Plugin>,
    /// Skills by name.
    pub skills: BTreeMap<String, SkillEntry>,
    /// Files that were not loaded, and skills that were ignored.
    pub problems: Vec<String>,
}

impl Catalog for Registry {
    fn manifest(&self, name: &str) -> Option<&SkillManifest> {
        self.skills.get(name).map(|s| &s.manifest)
    }

    fn skill_names(&self) -> Vec<&str> {
        self.skills.keys().map(String::as_str).collect()
    }
}

/// Where to look for plugins.
#[derive(Debug, Clone, Default)]
pub struct Search {
    /// Directories (every shared library in them) or files, in order.
    pub paths: Vec<PathBuf>,
    /// Also look in the directory of the running executable (and its
    /// `deps/`) for `libmission_plugin_*` files: the workspace's own build.
    pub workspace: bool,
}

impl Search {
    /// `--plugins` paths, then [`PATH_ENV`], then the workspace build output.
    pub fn standard(explicit: &[PathBuf]) -> Self {
        let mut paths = explicit.to_vec();
        if let Some(p) = std::env::var_os(PATH_ENV) {
            paths.extend(std::env::split_paths(&p).filter(|p| !p.as_os_str().is_empty()));
        }
        Self { paths, workspace: true }
    }

    /// The candidate files, in load order, without duplicates.
    pub fn candidates(&self) -> (Vec<PathBuf>, Vec<String>) {
        let mut files = Vec::new();
        let mut problems = Vec::new();
        for p in &self.paths {
            if p.is_dir() {
                files.extend(libraries_in(p, None));
            } else if p.is_file() {
                files.push(p.clone());
            } else {
                problems.push(format!("{}: plugin path does not exist", p.display()));
            }
        }
        if self.workspace
            && let Some(dir) = std::env::current_exe()
                .ok()
                .and_then(|e| e.parent().map(Path::to_path_buf))
        {
            // `cargo build` puts cdylibs next to the binary; `cargo test`
            // leaves them in deps/. Take the newest copy of each.
            let mut newest: BTreeMap<String, (std::time::SystemTime, PathBuf)> = BTreeMap::new();
            for d in [dir.clone(), dir.join("deps")] {
                for f in libraries_in(&d, Some(WORKSPACE_PREFIX)) {
                    let name = f
                        .file_name()
                        .map(|n| n.to_string_lossy().into_owned())
                        .unwrap_or_default();
                    let t = f.metadata().and_then(|m| m.modified()).unwrap_or(std::time::UNIX_EPOCH);
                    if newest.get(&name).is_none_or(|(old, _)| t > *old) {
                        newest.insert(name, (t, f));
                    }
                }
            }
            files.extend(newest.into_values().map(|(_, f)| f));
        }
        let mut seen = std::collections::BTreeSet::new();
        files.retain(|f| seen.insert(f.canonicalize().unwrap_or_else(|_| f.clone())));
        (files, problems)
    }
}

/// Shared libraries in `dir` (sorted), optionally only `lib{prefix}*` ones
/// without a cargo hash suffix.
fn libraries_in(dir: &Path, prefix: Option<&str>) -> Vec<PathBuf> {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut out: Vec<PathBuf> = rd
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.is_file())
        .filter(|p| {
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            let Some(stem) = name.strip_suffix(std::env::consts::DLL_SUFFIX) else {
                return false;
            };
            match prefix {
                None => true,
                Some(pre) => stem
                    .strip_prefix(std::env::consts::DLL_PREFIX)
                    .is_some_and(|s| s.starts_with(pre) && !s.contains('-')),
            }
        })
        .collect();
    out.sort();
    out
}

impl Registry {
    /// Loads every candidate of `search` with process isolation, keeping
    /// what loads.
    pub fn load(search: &Search) -> Self {
        Self::load_with(search, Isolation::Process)
    }

    /// Loads every candidate of `search`: each file is snapshotted and
    /// probed by a skill host (in parallel), then, for
    /// [`Isolation::Inline`], loaded into this process too.
    pub fn load_with(search: &Search, isolation: Isolation) -> Self {
        let (files, problems) = search.candidates();
        let mut reg = Registry {
            problems,
            ..Registry::default()
        };
        let exe = host_exe();
        if exe.is_none() {
            reg.problems.push(format!(
                "no skill host executable found (the `mission` binary beside this one, or ${}); plugins are loaded in this process without a safe probe",
                crate::hosting::client::HOST_ENV
            ));
        }
        let probed: Vec<Result<Plugin, String>> = std::thread::scope(|s| {
            let jobs: Vec<_> = files
                .iter()
                .map(|f| {
                    let exe = exe.as_deref();
                    s.spawn(move || probe(f, exe))
                })
                .collect();
            jobs.into_iter()
                .map(|j| j.join().unwrap_or_else(|_| Err("the probe panicked".to_owned())))
                .collect()
        });
        for p in probed {
            match p {
                Ok(p) => reg.add(p),
                Err(e) => reg.problems.push(e),
            }
        }
        let more = reg.set_isolation(isolation);
        reg.problems.extend(more);
        reg
    }

    /// Runs every plugin's skills with `isolation` from now on. Switching to
    /// inline loads each plugin into this process (a plugin that fails to
    /// load stays hosted, with its reason returned); a plugin without a host
    /// stays inline.
    pub fn set_isolation(&mut self, isolation: Isolation) -> Vec<String> {
        let mut problems = Vec::new();
        for p in &mut self.plugins {
            match isolation {
                Isolation::Inline => match p.load_inline() {
                    Ok(()) => p.isolation = Isolation::Inline,
                    Err(e) => problems.push(format!("{e}; its skills stay in a host process")),
                },
                Isolation::Process if p.hosted.is_some() => p.isolation = Isolation::Process,
                Isolation::Process => {}
            }
        }
        problems
    }

    /// Adds a loaded plugin; skills whose names are taken are ignored.
    pub fn add(&mut self, plugin: Plugin) {
        let idx = self.plugins.len();
        for (i, s) in plugin.manifest.skills.iter().enumerate() {
            if let Some(existing) = self.skills.get(&s.name) {
                self.problems.push(format!(
                    "{}: skill `{}` ignored: already provided by {}",
                    plugin.path.display(),
                    s.name,
                    self.plugins[existing.plugin].path.display()
                ));
                continue;
            }
            self.skills.insert(
                s.name.clone(),
                SkillEntry {
                    manifest: s.clone(),
                    plugin: idx,
                    index: u32::try_from(i).unwrap_or(u32::MAX),
                },
            );
        }
        self.plugins.push(plugin);
    }

    /// The file a skill came from.
    pub fn file_of(&self, skill: &str) -> Option<&Path> {
        self.skills.get(skill).map(|s| self.plugins[s.plugin].path.as_path())
    }

    /// True when the skill runs in this process.
    pub fn is_inline(&self, skill: &SkillEntry) -> bool {
        self.plugins[skill.plugin].isolation == Isolation::Inline
    }

    /// Runs a skill through its plugin, blocking until it returns. A hosted
    /// skill that ignores a halt for `grace` is killed with its host.
    pub fn run(&self, skill: &SkillEntry, call: &Call<'_>, host: &HostApi, grace: Duration) -> Returned {
        let plugin = &self.plugins[skill.plugin];
        if plugin.isolation == Isolation::Process
            && let Some(h) = &plugin.hosted
        {
            return h.run(skill.index, call, host, grace);
        }
        let args = RunArgs {
            size: std::mem::size_of::<RunArgs>(),
            seed: call.seed,
            attempt: call.attempt,
            state: RStr::new(call.state.as_bytes()),
            params: RStr::new(call.params),
        };
        plugin.run_index(skill.index, &args, host)
    }
}

/// The bytes of a result frame.
pub(crate) enum Frame {
    /// The plugin's buffer (inline): read in place, freed by its allocator.
    Plugin(RBytes),
    /// Bytes of this process (from a skill host, or an error made here).
    Own(Vec<u8>),
}

impl Frame {
    fn bytes(&self) -> &[u8] {
        match self {
            // SAFETY: the plugin's `dispatch` built it from a Vec<u8>, and
            // it is freed (by the plugin's own `free`) only on drop.
            Self::Plugin(b) => unsafe { b.as_slice() },
            Self::Own(v) => v,
        }
    }
}

impl Drop for Frame {
    fn drop(&mut self) {
        if let Self::Plugin(b) = self {
            let b = std::mem::replace(b, RBytes::empty());
            // SAFETY: as in bytes; freed once.
            unsafe { b.free() };
        }
    }
}

/// What one skill run returned: its result frame, checked to be readable
/// (an unreadable one is replaced by an `error` naming the plugin), read
/// without copying through [`Returned::reply`].
pub struct Returned(Frame);

impl std::fmt::Debug for Returned {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.reply().fmt(f)
    }
}

impl Returned {
    /// An `error` outcome with `message`, made by the runtime.
    pub fn error(message: impl AsRef<str>) -> Self {
        Self(Frame::Own(Reply::error(message.as_ref()).encode()))
    }

    /// As [`Returned::error`], for a skill stopped by a halt.
    pub fn halted_error(message: impl AsRef<str>) -> Self {
        Self(Frame::Own(
            Reply {
                halted: true,
                ..Reply::error(message.as_ref())
            }
            .encode(),
        ))
    }

    /// A frame from a skill host process, checked.
    pub(crate) fn from_host(bytes: Vec<u8>, plugin: &Path) -> Self {
        Self::checked(Frame::Own(bytes), plugin)
    }

    fn checked(frame: Frame, plugin: &Path) -> Self {
        match Reply::parse(frame.bytes()) {
            Ok(_) => Self(frame),
            Err(e) => Self::error(format!(
                "plugin {} returned an unreadable result: {e}",
                plugin.display()
            )),
        }
    }

    /// The result, borrowed from the frame.
    pub fn reply(&self) -> Reply<'_> {
        Reply::parse(self.0.bytes()).unwrap_or(Reply {
            outcome: mission_sdk::ERROR_OUTCOME,
            message: Some("unreadable result"),
            results: None,
            halted: false,
            panicked: false,
        })
    }

    /// The frame's bytes (what a skill host sends back).
    pub(crate) fn frame_bytes(&self) -> &[u8] {
        self.0.bytes()
    }
}

/// One skill call's arguments.
#[derive(Debug)]
pub struct Call<'a> {
    /// Full state path.
    pub state: &'a str,
    /// Parameters as JSON.
    pub params: &'a [u8],
    /// Seed for the skill's generator.
    pub seed: u64,
    /// Attempt number.
    pub attempt: u32,
}

/// Snapshots one plugin file and probes it in a skill host (without a host
/// executable: loads it in this process).
fn probe(file: &Path, exe: Option<&Path>) -> Result<Plugin, String> {
    let snap = Snapshot::take(file).map_err(|e| format!("{}: cannot read it: {e}", file.display()))?;
    let Some(exe) = exe else {
        let p = load_plugin_as(&snap.proc_path(), file).map_err(|e| e.to_string())?;
        // Keep the snapshot open for as long as the library is mapped.
        std::mem::forget(snap);
        return Ok(p);
    };
    let (hosted, manifest) = Hosted::probe(exe, snap).map_err(|e| {
        if e.starts_with(&format!("{}:", file.display())) {
            e
        } else {
            format!("{}: refused: {e}", file.display())
        }
    })?;
    let manifest = check_manifest(file, &manifest).map_err(|e| e.to_string())?;
    Ok(Plugin {
        path: file.to_owned(),
        manifest,
        isolation: Isolation::Process,
        hosted: Some(hosted),
        inline: OnceLock::new(),
    })
}

fn check_manifest(path: &Path, bytes: &[u8]) -> Result<PluginManifest, LoadError> {
    let manifest: PluginManifest = serde_json::from_slice(bytes).map_err(|e| LoadError::Broken {
        path: path.to_owned(),
        reason: format!("its manifest is not readable: {e}"),
    })?;
    for s in &manifest.skills {
        if !crate::mission::valid_name(&s.name) {
            return Err(LoadError::Broken {
                path: path.to_owned(),
                reason: format!("it declares a skill with an invalid name `{}`", s.name),
            });
        }
    }
    Ok(manifest)
}

/// Opens one plugin file in this process and performs the handshake.
pub fn load_plugin(path: &Path) -> Result<Plugin, LoadError> {
    load_plugin_as(path, path)
}

/// Opens `open` in this process and performs the handshake; messages name
/// `path` (the file `open` is a snapshot of).
pub fn load_plugin_as(open: &Path, path: &Path) -> Result<Plugin, LoadError> {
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
    let inline = OnceLock::new();
    let _ = inline.set(vtable);
    Ok(Plugin {
        path: path.to_owned(),
        manifest,
        isolation: Isolation::Inline,
        hosted: None,
        inline,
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
