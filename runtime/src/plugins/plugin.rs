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

use mission_sdk::abi::{HostApi, RStr, RunArgs};
use mission_sdk::manifest::{PluginManifest, SkillManifest};

use crate::model::mission::Catalog;
use crate::plugins::hosting::client::{Hosted, Snapshot, host_exe};

pub use crate::model::mission::Isolation;
pub use crate::plugins::call::{Call, Returned};
use crate::plugins::library::{Library, check_manifest};
pub use crate::plugins::library::{LoadError, sdk_compatible, sdk_range};

/// File-name prefix of the plugins this workspace builds; the runtime looks
/// for them in its own build output.
pub const WORKSPACE_PREFIX: &str = "mission_plugin_";

/// Environment variable with extra plugin directories or files
/// (`:`-separated, like `PATH`).
pub const PATH_ENV: &str = "MISSION_PLUGIN_PATH";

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
    inline: OnceLock<Library>,
}

impl Plugin {
    /// Runs skill `index` in this process and returns its result frame,
    /// in the plugin's own buffer. Only for a plugin loaded in this process.
    pub(crate) fn run_index(&self, index: u32, args: &RunArgs, host: &HostApi) -> Returned {
        match self.inline.get() {
            Some(lib) => lib.run_index(index, args, host),
            None => Returned::error("the plugin is not loaded in this process"),
        }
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
        let lib = crate::plugins::library::open_as(&open, &self.path)?;
        if lib.manifest != self.manifest {
            return Err(LoadError::Broken {
                path: self.path.clone(),
                reason: "its manifest changed between the probe and loading".to_owned(),
            });
        }
        let _ = self.inline.set(lib);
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
    /// The simulated worlds missions may name (`simulator:`), when the
    /// program that loads them knows its simulator (the `mission` command
    /// fills it from the embedded one); `None`: not checked.
    pub worlds: Option<Vec<String>>,
}

impl Catalog for Registry {
    fn manifest(&self, name: &str) -> Option<&SkillManifest> {
        self.skills.get(name).map(|s| &s.manifest)
    }

    fn skill_names(&self) -> Vec<&str> {
        self.skills.keys().map(String::as_str).collect()
    }

    fn worlds(&self) -> Option<&[String]> {
        self.worlds.as_deref()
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
                crate::plugins::hosting::client::HOST_ENV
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

/// Opens one plugin file in this process and performs the handshake.
pub fn load_plugin(path: &Path) -> Result<Plugin, LoadError> {
    load_plugin_as(path, path)
}

/// Opens `open` in this process and performs the handshake; messages name
/// `path` (the file `open` is a snapshot of).
pub fn load_plugin_as(open: &Path, path: &Path) -> Result<Plugin, LoadError> {
    let lib = crate::plugins::library::open_as(open, path)?;
    Ok(Plugin {
        path: path.to_owned(),
        manifest: lib.manifest.clone(),
        isolation: Isolation::Inline,
        hosted: None,
        inline: OnceLock::from(lib),
    })
}
