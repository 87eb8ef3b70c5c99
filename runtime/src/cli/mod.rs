//! The `mission` command line: one file per command, each an argument
//! struct with an `execute` that returns its exit status or a
//! [`CliError`], which [`run_cli`] alone prints.
//!
//! - [`run`]: `run` and `resume`; [`drive`]: which robots a run drives.
//! - [`sweep`]: `sweep` and its report.
//! - [`inspect`]: `validate`, `graph`, `skills`, `schema`, `replay`.
//! - [`watch`]: `monitor`, `ls`, `control`; [`web`]: `web`;
//!   [`router`]: `router`.
//! - [`embedded`]: the embedded simulator (feature `embedded-sim`).

pub mod drive;
pub mod embedded;
pub mod error;
pub mod inspect;
pub mod router;
pub mod run;
pub mod sweep;
pub mod watch;
pub mod web;

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use serde_json::Value;

pub use error::{CliError, CliResult};
pub use run::{ExecArgs, NetArgs, ResumeFrom, RunArgs, SimClock, new_run_id};

use crate::plugins::plugin::{Registry, Search};

/// Exit status: the mission ended in a success outcome / the files are valid.
pub const EXIT_OK: u8 = 0;
/// Exit status: the mission ended in a failure outcome.
pub const EXIT_FAILURE: u8 = 1;
/// Exit status: invalid input (mission file, journal, arguments).
pub const EXIT_INVALID: u8 = 2;
/// Exit status: interrupted by Ctrl-C.
pub const EXIT_INTERRUPTED: u8 = 130;

/// Runs missions written as YAML hierarchical state machines, with skills
/// loaded from plugins at run time.
#[derive(Debug, Parser)]
#[command(name = "mission", version = version_text(), about, long_about = None)]
pub struct Cli {
    /// Extra plugin directory or file (repeatable). Also read:
    /// MISSION_PLUGIN_PATH, and this workspace's build output.
    #[arg(long = "plugins", value_name = "PATH", global = true)]
    pub plugins: Vec<PathBuf>,
    /// Do not look for plugins in the runtime's own build directory.
    #[arg(long, global = true)]
    pub no_workspace_plugins: bool,
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
}

/// Subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Check mission files against the loaded skills; exit 2 if any is invalid.
    Validate(inspect::ValidateCmd),
    /// Run a mission, printing a live trace and writing a journal.
    Run(run::RunCmd),
    /// Run a mission many times (seeds x worlds, several at once, each a
    /// `mission run` process in lockstep) and write a reliability report:
    /// success rate with a 95% interval, outcomes per state, durations,
    /// and the journals of the failures.
    Sweep(sweep::SweepCmd),
    /// Go on with a run whose runtime died (kill -9, power loss), from its
    /// journal: the blackboard is rebuilt, the states it was in are entered
    /// again, the journal continues with the next seq, the run keeps its id.
    Resume(run::ResumeCmd),
    /// Watch a run live: machine tree, events, feedback, gaps, liveliness.
    Monitor(watch::MonitorCmd),
    /// Serve the browser monitor: every run on the network, live (machine
    /// graph, timeline, feedback plots, map, blackboard, events), and
    /// journals to replay. Prints the page's address.
    Web(web::WebCmd),
    /// Run a zenoh router (zenohd's routing, without its plugins) for a
    /// deployment: runtimes, robots and monitors connect to it as clients;
    /// its configuration carries user/password authentication and access
    /// control (docs/deployment.md).
    Router(router::RouterCmd),
    /// List the runs visible on the network.
    Ls(watch::LsCmd),
    /// Send pause, resume, abort or estop to a run.
    Control(watch::ControlCmd),
    /// Print the machine as Graphviz DOT (pipe into `dot -Tsvg`).
    Graph(inspect::GraphCmd),
    /// List the loaded skills: parameters, outcomes, results, file.
    Skills(inspect::SkillsCmd),
    /// Print a JSON Schema of the mission format with the loaded skills
    /// (for yaml-language-server).
    Schema(inspect::SchemaCmd),
    /// Print the timeline of a run from its journal.
    Replay(inspect::ReplayCmd),
}

/// What every command may need from the global options.
#[derive(Debug)]
pub struct Context<'a> {
    cli: &'a Cli,
}

impl Context<'_> {
    /// The plugins, loaded (building this workspace's first when run by
    /// `cargo run`), their problems said as warnings.
    pub fn registry(&self) -> Registry {
        if !self.cli.no_workspace_plugins {
            build_workspace_plugins();
        }
        let mut search = Search::standard(&self.cli.plugins);
        search.workspace = !self.cli.no_workspace_plugins;
        let mut reg = Registry::load(&search);
        reg.worlds = embedded::world_names();
        for p in &reg.problems {
            eprintln!("mission: warning: {p}");
        }
        reg
    }

    /// The global options again, for a `mission` process this one starts.
    pub fn global_args(&self) -> Vec<String> {
        let mut args = Vec::new();
        if self.cli.no_workspace_plugins {
            args.push("--no-workspace-plugins".to_string());
        }
        for p in &self.cli.plugins {
            args.push("--plugins".into());
            args.push(p.display().to_string());
        }
        args
    }
}

/// What `mission --version` prints: this runtime's version and what a
/// plugin must match (the ABI exactly, the SDK under semver), plus the
/// compiler it was built with (a plugin may use another).
pub fn version_text() -> &'static str {
    static TEXT: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    TEXT.get_or_init(|| {
        format!(
            "{}\nplugin ABI {} (must match)\nmission-sdk {} (plugins built against {} load)\nbuilt with {} (plugins may use any rustc)",
            env!("CARGO_PKG_VERSION"),
            mission_sdk::abi::ABI_VERSION,
            mission_sdk::abi::SDK_VERSION,
            crate::plugins::plugin::sdk_range(mission_sdk::abi::SDK_VERSION),
            mission_sdk::abi::RUSTC_VERSION
        )
    })
}

/// Entry point of the binary.
pub fn main() -> ExitCode {
    // A closed stdout (`mission monitor RUN | head`) ends the process as it
    // does any Unix tool, instead of panicking in println!.
    // SAFETY: setting a signal's disposition to the default, before any
    // thread is started.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn,zenoh=error"));
    let _ = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .try_init();
    let cli = match Cli::try_parse() {
        Ok(c) => c,
        Err(e) => {
            let _ = e.print();
            return ExitCode::from(if e.use_stderr() { EXIT_INVALID } else { EXIT_OK });
        }
    };
    ExitCode::from(run_cli(cli))
}

/// Runs a parsed command line; returns the exit status. A command's error
/// is printed here, and only here.
pub fn run_cli(cli: Cli) -> u8 {
    let cx = Context { cli: &cli };
    let result = match &cli.command {
        Command::Validate(c) => c.execute(&cx),
        Command::Run(c) => c.execute(&cx),
        Command::Sweep(c) => c.execute(&cx),
        Command::Resume(c) => c.execute(&cx),
        Command::Monitor(c) => c.execute(),
        Command::Web(c) => c.execute(),
        Command::Router(c) => c.execute(),
        Command::Ls(c) => c.execute(),
        Command::Control(c) => c.execute(),
        Command::Graph(c) => c.execute(),
        Command::Skills(c) => c.execute(&cx),
        Command::Schema(c) => c.execute(&cx),
        Command::Replay(c) => c.execute(),
    };
    match result {
        Ok(status) => status,
        Err(e) => {
            let text = e.to_string();
            if text.ends_with('\n') {
                eprint!("{text}");
            } else {
                eprintln!("{text}");
            }
            EXIT_INVALID
        }
    }
}

/// A `--set KEY=VALUE`: the value is YAML (a plain string when it does
/// not parse).
fn parse_set(s: &str) -> Result<(String, Value), String> {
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
