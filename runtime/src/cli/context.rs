//! What every command may need: the global options, the plugins they
//! name, and the `--set` values.

use std::path::{Path, PathBuf};

use serde_json::Value;

use crate::plugins::plugin::{Registry, Search};

/// What every command may need from the global options.
#[derive(Debug)]
pub struct Context<'a> {
    /// `--plugins`.
    pub plugins: &'a [PathBuf],
    /// `--no-workspace-plugins`.
    pub no_workspace_plugins: bool,
}

impl Context<'_> {
    /// The plugins, loaded (building this workspace's first when run by
    /// `cargo run`), their problems said as warnings.
    pub fn registry(&self) -> Registry {
        if !self.no_workspace_plugins {
            build_workspace_plugins();
        }
        let mut search = Search::standard(self.plugins);
        search.workspace = !self.no_workspace_plugins;
        let mut reg = Registry::load(&search);
        reg.worlds = super::embedded::world_names();
        for p in &reg.problems {
            eprintln!("mission: warning: {p}");
        }
        reg
    }

    /// The global options again, for a `mission` process this one starts.
    pub fn global_args(&self) -> Vec<String> {
        let mut args = Vec::new();
        if self.no_workspace_plugins {
            args.push("--no-workspace-plugins".to_string());
        }
        for p in self.plugins {
            args.push("--plugins".into());
            args.push(p.display().to_string());
        }
        args
    }
}

/// A `--set KEY=VALUE`: the value is YAML (a plain string when it does
/// not parse).
pub(super) fn parse_set(s: &str) -> Result<(String, Value), String> {
    let (k, v) = s
        .split_once('=')
        .ok_or_else(|| format!("--set {s}: expected KEY=VALUE"))?;
    if !crate::model::mission::valid_name(k) {
        return Err(format!("--set {s}: `{k}` is not a valid blackboard key"));
    }
    let value = crate::model::yaml::parse(v)
        .and_then(|t| crate::model::yaml::from_node::<Value>(&t))
        .unwrap_or_else(|_| Value::String(v.to_owned()));
    Ok((k.to_owned(), value))
}

/// When run through `cargo run` inside this workspace, build the
/// workspace's plugin libraries first: `cargo run` builds only the binary's
/// own package, and plugins are loaded at run time, not linked in. Skipped
/// when `MISSION_NO_BUILD` is set or when not run by cargo.
fn build_workspace_plugins() {
    let Some(cargo) = std::env::var_os("CARGO") else { return };
    if std::env::var_os("MISSION_NO_BUILD").is_some() {
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).parent().map(Path::to_path_buf);
    let (Some(root), Ok(exe)) = (root, std::env::current_exe()) else {
        return;
    };
    let Some(profile_dir) = exe.parent() else { return };
    let in_workspace = profile_dir
        .parent()
        .is_some_and(|target| target.starts_with(&root) || std::env::var_os("CARGO_TARGET_DIR").is_some());
    if !in_workspace || !root.join("Cargo.toml").is_file() {
        return;
    }
    let profile = match profile_dir.file_name().and_then(|n| n.to_str()) {
        Some("debug") => "dev".to_owned(),
        Some(p) => p.to_owned(),
        None => return,
    };
    eprintln!("mission: building this workspace's plugins (cargo build --workspace --lib --profile {profile})");
    let status = std::process::Command::new(cargo)
        .args(["build", "--workspace", "--lib", "--profile", &profile])
        .current_dir(&root)
        .stdout(std::process::Stdio::null())
        .status();
    match status {
        Ok(s) if s.success() => {}
        Ok(s) => eprintln!("mission: warning: building the plugins failed ({s}); using what is already built"),
        Err(e) => eprintln!("mission: warning: cannot run cargo to build the plugins: {e}"),
    }
}
