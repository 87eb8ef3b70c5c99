//! The `mission` command line: one file per command, each an argument
//! struct with an `execute` that returns its exit status or a
//! [`CliError`], which [`run_cli`] alone prints.
//!
//! - [`run`]: `run` and `resume`, with their [`options`]; [`drive`]:
//!   which robots a run drives.
//! - [`sweep`]: `sweep` and its report.
//! - [`inspect`]: `validate`, `graph`, `skills`, `schema`, `replay`.
//! - [`watch`]: `monitor`, `ls`, `control`; [`web`]: `web`;
//!   [`router`]: `router`.
//! - [`embedded`]: the embedded simulator (feature `embedded-sim`).

pub mod context;
pub mod drive;
pub mod embedded;
pub mod error;
pub mod inspect;
pub mod options;
pub mod router;
pub mod run;
pub mod sweep;
pub mod watch;
pub mod web;

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

pub use context::Context;
pub use error::{CliError, CliResult, EXIT_FAILURE, EXIT_INTERRUPTED, EXIT_INVALID, EXIT_JOURNAL, EXIT_OK};
pub use options::{ExecArgs, NetArgs, ResumeFrom, RunArgs, SimClock};
pub use run::new_run_id;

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
    let cx = Context {
        plugins: &cli.plugins,
        no_workspace_plugins: cli.no_workspace_plugins,
    };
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
