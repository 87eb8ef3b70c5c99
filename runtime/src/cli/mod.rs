//! The `mission` command line.

pub mod embedded;
pub mod sweep;

use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::{Parser, Subcommand};
use serde_json::Value;

use crate::engine::events::{Bus, Journal, Sink, Trace, format_event, read_journal};
use crate::engine::executor::{Executor, RunOptions};
use crate::model::mission::{Body, Machine, load_file};
use crate::plugins::plugin::{Registry, Search};
use mission_bus::Bus as Net;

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
    Validate {
        /// Mission files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Run a mission, printing a live trace and writing a journal.
    Run {
        /// Mission file.
        file: PathBuf,
        /// Journal path (default: runs/RUN-ID.jsonl).
        #[arg(long, value_name = "PATH")]
        journal: Option<PathBuf>,
        /// Seed for every skill's random generator.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Override an initial blackboard value (value is YAML), repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        #[command(flatten)]
        exec: ExecArgs,
        /// Run id (default: MISSION-DATE-TIME-XXXX); monitors name it.
        #[arg(long, value_name = "ID")]
        run_id: Option<String>,
        /// World for the embedded simulator (default: the mission's
        /// `simulator:` when the run is given no network). With --connect
        /// or --zenoh-config it runs on a private session no one else
        /// reaches, and the run drives it, not a robot on the network.
        #[arg(long, value_name = "WORLD")]
        sim: Option<String>,
        /// Clock of the embedded simulator.
        #[arg(long, value_enum, default_value_t = SimClock::Lockstep)]
        sim_clock: SimClock,
    },
    /// Run a mission many times (seeds x worlds, several at once, each a
    /// `mission run` process in lockstep) and write a reliability report:
    /// success rate with a 95% interval, outcomes per state, durations,
    /// and the journals of the failures.
    Sweep {
        /// Mission file.
        file: PathBuf,
        /// Seeds: a count N (0..N), a range A..B, or a list A,B,C.
        #[arg(long, default_value = "10")]
        seeds: String,
        /// Worlds for the embedded simulator (comma-separated names or
        /// scenario files; default: the mission's `simulator:`).
        #[arg(long, value_delimiter = ',')]
        worlds: Vec<String>,
        /// Every scenario file (`*.yaml`) in this directory is a world too.
        #[arg(long, value_name = "DIR")]
        worlds_dir: Option<PathBuf>,
        /// Runs at a time (default: the cores).
        #[arg(long)]
        jobs: Option<usize>,
        /// Where `report.md`, `sweep.svg`, `runs.json` and the journals go.
        #[arg(long, default_value = "sweep")]
        out: PathBuf,
        /// Override an initial blackboard value in every run (YAML), repeatable.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        set: Vec<String>,
        /// Where skills run (passed to every run).
        #[arg(long, value_enum)]
        isolation: Option<crate::plugins::plugin::Isolation>,
        /// Keep the journals of successful runs too.
        #[arg(long)]
        keep_all: bool,
    },
    /// Go on with a run whose runtime died (kill -9, power loss), from its
    /// journal: the blackboard is rebuilt, the states it was in are entered
    /// again, the journal continues with the next seq, the run keeps its id.
    Resume {
        /// The dead run's journal.
        journal: PathBuf,
        #[command(flatten)]
        exec: ExecArgs,
        /// World for the embedded simulator (it starts afresh: resume
        /// against the robot the run used); private with a network.
        #[arg(long, value_name = "WORLD")]
        sim: Option<String>,
    },
    /// Watch a run live: machine tree, events, feedback, gaps, liveliness.
    Monitor {
        /// Run id (default: the only run visible).
        run: Option<String>,
        /// Endpoint of the runtime (or a router) to connect to (default:
        /// the --zenoh-config file's, else tcp/127.0.0.1:7447).
        #[arg(long)]
        connect: Option<String>,
        /// A zenoh JSON5 configuration replacing the default.
        #[arg(long, value_name = "FILE")]
        zenoh_config: Option<PathBuf>,
        /// Write every event, in order, as JSON Lines (the journal's format).
        #[arg(long, value_name = "PATH")]
        record: Option<PathBuf>,
        /// How long to wait for the run to appear.
        #[arg(long, value_parser = humantime::parse_duration, default_value = "10s")]
        wait: std::time::Duration,
        /// Print only the summary.
        #[arg(short, long)]
        quiet: bool,
    },
    /// Serve the browser monitor: every run on the network, live (machine
    /// graph, timeline, feedback plots, map, blackboard, events), and
    /// journals to replay. Prints the page's address.
    Web {
        /// A journal to replay (repeatable). With journals and no
        /// --connect, only the journals are shown (no network).
        #[arg(long, value_name = "FILE")]
        journal: Vec<PathBuf>,
        /// Endpoint of a runtime (or a router) to follow runs on
        /// (repeatable; default tcp/127.0.0.1:7447 unless only journals are
        /// given). The monitor starts at once and keeps trying.
        #[arg(long, value_name = "ENDPOINT")]
        connect: Vec<String>,
        /// A zenoh JSON5 configuration replacing the default.
        #[arg(long, value_name = "FILE")]
        zenoh_config: Option<PathBuf>,
        /// Address of the web server (port 0: any free port).
        #[arg(long, value_name = "ADDR", default_value = "127.0.0.1:8080")]
        http: std::net::SocketAddr,
        /// Allow an address other than 127.0.0.1 / ::1 for --http. Every
        /// request must then carry the access token.
        #[arg(long)]
        allow_remote: bool,
        /// The access token (default with --allow-remote: a random one,
        /// printed in the page's address).
        #[arg(long, env = "MISSION_WEB_TOKEN", hide_env_values = true)]
        token: Option<String>,
        /// Show pause, resume, abort and e-stop on the page and accept them
        /// (journaled as sent by this web monitor).
        #[arg(long)]
        control: bool,
        /// Stop serving after this long (scripts, tests), e.g. 10min.
        #[arg(long, value_parser = humantime::parse_duration)]
        exit_after: Option<std::time::Duration>,
    },
    /// Run a zenoh router (zenohd's routing, without its plugins) for a
    /// deployment: runtimes, robots and monitors connect to it as clients;
    /// its configuration carries user/password authentication and access
    /// control (docs/deployment.md).
    Router {
        /// The router's zenoh JSON5 configuration (`mode: "router"`).
        #[arg(long, value_name = "FILE")]
        zenoh_config: PathBuf,
        /// Stop after this long (scripts, tests), e.g. 10min.
        #[arg(long, value_parser = humantime::parse_duration)]
        exit_after: Option<std::time::Duration>,
    },
    /// List the runs visible on the network.
    Ls {
        /// Endpoint of the runtime (or a router) to connect to (default:
        /// the --zenoh-config file's, else tcp/127.0.0.1:7447).
        #[arg(long)]
        connect: Option<String>,
        /// A zenoh JSON5 configuration replacing the default.
        #[arg(long, value_name = "FILE")]
        zenoh_config: Option<PathBuf>,
    },
    /// Send pause, resume, abort or estop to a run.
    Control {
        /// Run id.
        run: String,
        /// pause | resume | abort | estop
        command: String,
        /// Endpoint of the runtime (or a router) to connect to (default:
        /// the --zenoh-config file's, else tcp/127.0.0.1:7447).
        #[arg(long)]
        connect: Option<String>,
        /// A zenoh JSON5 configuration replacing the default.
        #[arg(long, value_name = "FILE")]
        zenoh_config: Option<PathBuf>,
        /// Send as this user (on `missions/RUN/control/USER`); default: the
        /// configuration's user/password user, else the bare key
        /// (journaled `anonymous`).
        #[arg(long = "as", value_name = "USER")]
        user: Option<String>,
    },
    /// Print the machine as Graphviz DOT (pipe into `dot -Tsvg`).
    Graph {
        /// Mission file.
        file: PathBuf,
    },
    /// List the loaded skills: parameters, outcomes, results, file.
    Skills {
        /// Print the manifests as JSON instead.
        #[arg(long)]
        json: bool,
    },
    /// Print a JSON Schema of the mission format with the loaded skills
    /// (for yaml-language-server).
    Schema {
        /// Print the robot interface's messages' schemas instead, one
        /// object keyed by message name (docs/robot-interface.md).
        #[arg(long)]
        robot_interface: bool,
    },
    /// Print the timeline of a run from its journal.
    Replay {
        /// Journal file (JSON Lines).
        journal: PathBuf,
        /// Also print skill log lines and blackboard writes.
        #[arg(short, long)]
        verbose: bool,
    },
}

/// Clock of the embedded simulator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum SimClock {
    /// Advances only when skills step it: faster than real time, repeatable.
    Lockstep,
    /// Advances with the wall clock.
    Realtime,
}

/// How `mission run` and `mission resume` execute and show a run.
#[derive(Debug, Clone, clap::Args)]
pub struct ExecArgs {
    /// Print every feedback sample as JSON (by default: a formatted line
    /// per state and second), skill log lines and blackboard writes.
    #[arg(short, long)]
    pub verbose: bool,
    /// Print only the final line.
    #[arg(short, long)]
    pub quiet: bool,
    #[command(flatten)]
    pub net: NetArgs,
    /// Keep the run visible this long after it ends, so monitors can
    /// fetch the last events (e.g. 500ms).
    #[arg(long, value_parser = humantime::parse_duration, default_value = "300ms")]
    pub linger: std::time::Duration,
    /// Where skills run: `process` (a host process per plugin run: a
    /// crashing skill fails its state) or `inline` (in this process:
    /// fastest). Default: the mission's `isolation:`, else process.
    #[arg(long, value_enum, env = "MISSION_ISOLATION")]
    pub isolation: Option<crate::plugins::plugin::Isolation>,
    /// How long a halted skill may take to return before it is killed
    /// with its host (inline: abandoned, ending the run), e.g. 500ms.
    #[arg(long, value_parser = humantime::parse_duration, default_value = "2s")]
    pub halt_grace: std::time::Duration,
    /// How long the run waits, before anything runs, for each robot its
    /// mission names to answer; none, or two on one name, and it does not
    /// start.
    #[arg(long, value_parser = humantime::parse_duration, default_value = "5s")]
    pub robot_wait: std::time::Duration,
}

/// Network options of `mission run`.
#[derive(Debug, Clone, clap::Args)]
pub struct NetArgs {
    /// Connect to a robot, simulator or router here instead of starting the
    /// embedded simulator (repeatable), e.g. tcp/127.0.0.1:7448.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// Listen here for monitors (repeatable). If the default port is taken,
    /// a free loopback port is used and printed.
    #[arg(long, value_name = "ENDPOINT")]
    pub listen: Vec<String>,
    /// A zenoh JSON5 configuration replacing the loopback-only default.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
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

fn load_registry(cli: &Cli) -> Registry {
    if !cli.no_workspace_plugins {
        build_workspace_plugins();
    }
    let mut search = Search::standard(&cli.plugins);
    search.workspace = !cli.no_workspace_plugins;
    let mut reg = Registry::load(&search);
    reg.worlds = crate::cli::embedded::world_names();
    for p in &reg.problems {
        eprintln!("mission: warning: {p}");
    }
    reg
}

/// Runs a parsed command line; returns the exit status.
pub fn run_cli(cli: Cli) -> u8 {
    match &cli.command {
        Command::Validate { files } => {
            let reg = load_registry(&cli);
            let mut status = EXIT_OK;
            for f in files {
                match load_file(f, Some(&reg)) {
                    Ok(l) => {
                        eprint!("{}", l.warnings);
                        println!("{}: ok ({} states)", f.display(), count_states(&l.mission.root));
                    }
                    Err(report) => {
                        eprint!("{report}");
                        eprintln!("{}: {} error(s)", f.display(), report.error_count());
                        status = EXIT_INVALID;
                    }
                }
            }
            status
        }
        Command::Run {
            file,
            journal,
            seed,
            set,
            exec,
            run_id,
            sim,
            sim_clock,
        } => {
            let mut reg = load_registry(&cli);
            let opts = RunArgs {
                journal: journal.as_deref(),
                seed: *seed,
                set,
                exec,
                run_id: run_id.as_deref(),
                sim: sim.as_deref(),
                sim_clock: *sim_clock,
                resume: None,
            };
            run_mission(&mut reg, file, &opts)
        }
        Command::Sweep {
            file,
            seeds,
            worlds,
            worlds_dir,
            jobs,
            out,
            set,
            isolation,
            keep_all,
        } => {
            let args = SweepCli {
                file,
                seeds,
                worlds,
                worlds_dir: worlds_dir.as_deref(),
                jobs: *jobs,
                out,
                set,
                isolation: *isolation,
                keep_all: *keep_all,
            };
            sweep(&cli, &args)
        }
        Command::Resume { journal, exec, sim } => {
            let from = match ResumeFrom::read(journal) {
                Ok(f) => f,
                Err(e) => {
                    eprintln!("mission resume: error: {}: {e}", journal.display());
                    return EXIT_INVALID;
                }
            };
            let mut reg = load_registry(&cli);
            let opts = RunArgs {
                journal: Some(journal.as_path()),
                seed: from.seed,
                set: &[],
                exec,
                run_id: Some(from.run_id.as_str()),
                sim: sim.as_deref(),
                sim_clock: SimClock::Lockstep,
                resume: Some(&from),
            };
            run_mission(&mut reg, &from.file, &opts)
        }
        Command::Monitor {
            run,
            connect,
            zenoh_config,
            record,
            wait,
            quiet,
        } => {
            // The runtime may not be up yet: keep trying for --wait.
            let end = std::time::Instant::now() + *wait;
            let net = loop {
                let o = mission_bus::BusOptions::client(connect.as_deref(), zenoh_config.clone());
                match Net::open(&o) {
                    Ok(n) => break n,
                    Err(e) if std::time::Instant::now() >= end || !matches!(e, mission_bus::BusError::Open { .. }) => {
                        eprintln!("mission monitor: error: {e}");
                        return EXIT_INVALID;
                    }
                    Err(_) => std::thread::sleep(std::time::Duration::from_millis(200)),
                }
            };
            let opts = crate::net::monitor::MonitorOptions {
                run: run.clone(),
                record: record.clone(),
                wait: *wait,
                print: !quiet,
                queue: 65_536,
                delay: std::time::Duration::ZERO,
            };
            match crate::net::monitor::monitor(&net, &opts) {
                Ok(r) if r.outcome.is_some() => EXIT_OK,
                Ok(_) => EXIT_FAILURE,
                Err(e) => {
                    eprintln!("mission monitor: error: {e}");
                    EXIT_INVALID
                }
            }
        }
        Command::Web {
            journal,
            connect,
            zenoh_config,
            http,
            allow_remote,
            token,
            control,
            exit_after,
        } => {
            let args = WebArgs {
                journals: journal,
                connect,
                zenoh_config,
                http: *http,
                allow_remote: *allow_remote,
                token: token.clone(),
                control: *control,
                exit_after: *exit_after,
            };
            web(&args)
        }
        Command::Router {
            zenoh_config,
            exit_after,
        } => router(zenoh_config, *exit_after),
        Command::Ls { connect, zenoh_config } => {
            let o = mission_bus::BusOptions::client(connect.as_deref(), zenoh_config.clone());
            let ep = o.connect.join(", ");
            // Nothing listens there: no runtime, so no runs (not an error).
            if zenoh_config.is_none() && o.connect.first().is_some_and(|c| nobody_listens(c)) {
                println!("no runs visible on {ep} (nothing listens there)");
                return EXIT_OK;
            }
            let net = match Net::open(&o) {
                Ok(n) => n,
                Err(mission_bus::BusError::Open { .. }) if zenoh_config.is_none() => {
                    println!("no runs visible on {ep} (nothing answers there)");
                    return EXIT_OK;
                }
                Err(e) => {
                    eprintln!("mission ls: error: {e}");
                    return EXIT_INVALID;
                }
            };
            let runs = crate::net::remote::list_runs(&net, std::time::Duration::from_secs(1)).unwrap_or_default();
            if runs.is_empty() {
                println!("no runs visible on {}", net.endpoints());
            }
            for r in runs {
                match crate::net::remote::snapshot(&net, &r, std::time::Duration::from_secs(2)) {
                    Ok(s) => println!(
                        "{r}  mission {}  {}  active {}  last seq {}",
                        s["mission"].as_str().unwrap_or("?"),
                        if s["paused"] == true { "paused" } else { "running" },
                        s["active"],
                        s["last_seq"]
                    ),
                    Err(e) => println!("{r}  (no snapshot: {e})"),
                }
            }
            EXIT_OK
        }
        Command::Control {
            run,
            command,
            connect,
            zenoh_config,
            user,
        } => {
            if let Err(e) = crate::net::remote::parse_control(command.as_bytes()) {
                eprintln!("mission control: error: {e}");
                return EXIT_INVALID;
            }
            let net = match client(connect, zenoh_config) {
                Ok(n) => n,
                Err(code) => return code,
            };
            match crate::net::remote::control(&net, run, command, user.as_deref(), std::time::Duration::from_secs(3)) {
                Ok(v) => {
                    println!("{run}: {command}: {v}");
                    EXIT_OK
                }
                Err(e) => {
                    eprintln!("mission control: error: {e}");
                    EXIT_INVALID
                }
            }
        }
        Command::Graph { file } => match load_file(file, None) {
            Ok(l) => {
                print!("{}", crate::model::graph::dot(&l.mission));
                EXIT_OK
            }
            Err(report) => {
                eprint!("{report}");
                EXIT_INVALID
            }
        },
        Command::Skills { json } => {
            let reg = load_registry(&cli);
            if *json {
                let all: Vec<&mission_sdk::manifest::SkillManifest> =
                    reg.skills.values().map(|s| &s.manifest).collect();
                println!("{}", serde_json::to_string_pretty(&all).unwrap_or_default());
            } else {
                print_skills(&reg);
            }
            EXIT_OK
        }
        Command::Schema { robot_interface: true } => {
            let all: serde_json::Map<String, serde_json::Value> = robot_interface::schemas()
                .into_iter()
                .map(|(n, s)| (n.to_string(), s))
                .collect();
            println!("{}", serde_json::to_string_pretty(&all).unwrap_or_default());
            EXIT_OK
        }
        Command::Schema { robot_interface: false } => {
            let reg = load_registry(&cli);
            let s = crate::model::format_schema::mission_schema(&reg);
            println!("{}", serde_json::to_string_pretty(&s).unwrap_or_default());
            EXIT_OK
        }
        Command::Replay { journal, verbose } => match read_journal(journal) {
            Ok(events) => {
                let mut out = std::io::stdout().lock();
                for e in &events {
                    if let Some(line) = format_event(e, *verbose) {
                        let _ = writeln!(out, "{line}");
                    }
                }
                let gaps = events.windows(2).filter(|w| w[1].seq != w[0].seq + 1).count();
                let finished = events
                    .iter()
                    .rev()
                    .find(|e| e.event == crate::engine::events::Kind::MissionFinished);
                let _ = writeln!(
                    out,
                    "{} events, {} gap(s){}",
                    events.len(),
                    gaps,
                    if finished.is_some() {
                        ""
                    } else {
                        ", no mission_finished (the run was killed?)"
                    }
                );
                EXIT_OK
            }
            Err(e) => {
                eprintln!("{e}");
                EXIT_INVALID
            }
        },
    }
}

struct WebArgs<'a> {
    journals: &'a [PathBuf],
    connect: &'a [String],
    zenoh_config: &'a Option<PathBuf>,
    http: std::net::SocketAddr,
    allow_remote: bool,
    token: Option<String>,
    control: bool,
    exit_after: Option<std::time::Duration>,
}

/// A token nobody can guess: 128 bits from the kernel.
fn random_token() -> Result<String, String> {
    let mut b = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut b))
        .map_err(|e| format!("cannot make an access token: {e}"))?;
    Ok(b.iter().map(|x| format!("{x:02x}")).collect())
}

/// `mission router`: a zenoh session in router mode, served until
/// `exit_after` (or the process is interrupted).
fn router(config: &Path, exit_after: Option<std::time::Duration>) -> u8 {
    let fail = |e: String| {
        eprintln!("mission router: error: {e}");
        EXIT_INVALID
    };
    let loaded = match mission_bus::load_config(config) {
        Ok(c) => c,
        Err(e) => return fail(e.to_string()),
    };
    let mode = loaded.get_json("mode").unwrap_or_default();
    if mode.trim_matches('"') != "router" {
        return fail(format!(
            "{}: `mode` is {mode}; a router's configuration says mode: \"router\"",
            config.display()
        ));
    }
    let o = mission_bus::BusOptions {
        config_file: Some(config.to_path_buf()),
        ..Default::default()
    };
    let net = match Net::open(&o) {
        Ok(n) => n,
        Err(e) => return fail(e.to_string()),
    };
    println!("mission router: zenoh router {} on {}", net.zid(), net.endpoints());
    let _ = std::io::stdout().flush();
    match exit_after {
        Some(d) => std::thread::sleep(d),
        None => loop {
            std::thread::park();
        },
    }
    net.close();
    EXIT_OK
}

fn web(a: &WebArgs<'_>) -> u8 {
    let fail = |e: String| {
        eprintln!("mission web: error: {e}");
        EXIT_INVALID
    };
    let net = if a.journals.is_empty() || !a.connect.is_empty() {
        let connect = if a.connect.is_empty() {
            vec![format!("tcp/127.0.0.1:{}", mission_bus::DEFAULT_PORT)]
        } else {
            a.connect.to_vec()
        };
        let mut o = mission_bus::BusOptions {
            config_file: a.zenoh_config.clone(),
            connect,
            no_listen: true,
            keep_trying: false,
            ..mission_bus::BusOptions::default()
        };
        // A client of the runs already there (it also sees the runs that
        // joined the one it connects to); with nothing there yet, a peer
        // that keeps trying.
        match Net::open(&o) {
            Ok(n) => Some(n),
            Err(mission_bus::BusError::Open { .. }) => {
                o.keep_trying = true;
                match Net::open(&o) {
                    Ok(n) => Some(n),
                    Err(e) => return fail(e.to_string()),
                }
            }
            Err(e) => return fail(e.to_string()),
        }
    } else {
        None
    };
    let token = match (&a.token, a.allow_remote) {
        (Some(t), _) => Some(t.clone()),
        (None, true) => match random_token() {
            Ok(t) => Some(t),
            Err(e) => return fail(e),
        },
        (None, false) => None,
    };
    let mut opts = crate::net::web::WebOptions {
        bind: a.http,
        allow_remote: a.allow_remote,
        token,
        control: a.control,
        journals: a.journals.to_vec(),
        net: net.clone(),
    };
    let server = match crate::net::web::WebServer::start(opts.clone()) {
        Ok(s) => s,
        // The default port is taken (another monitor?): any free one.
        Err(e) if a.http.port() == 8080 && e.starts_with("cannot listen") => {
            opts.bind.set_port(0);
            match crate::net::web::WebServer::start(opts) {
                Ok(s) => s,
                Err(e) => return fail(e),
            }
        }
        Err(e) => return fail(e),
    };
    println!("{}", server.url());
    let _ = std::io::stdout().flush();
    eprintln!(
        "mission web: serving {} ({}; control {})",
        server.url(),
        match &net {
            Some(n) => format!("following runs on {}", n.endpoints()),
            None => format!("{} journal(s)", a.journals.len()),
        },
        if a.control { "on" } else { "off" }
    );
    match a.exit_after {
        Some(d) => std::thread::sleep(d),
        None => loop {
            std::thread::park();
        },
    }
    server.stop();
    if let Some(n) = net {
        n.close();
    }
    EXIT_OK
}

fn count_states(m: &Machine) -> usize {
    m.states
        .iter()
        .map(|s| {
            1 + match &s.body {
                Body::Machine(mm) => count_states(mm),
                Body::Concurrent(c) => c.branches.len(),
                Body::Skill(_) => 0,
            }
        })
        .sum()
}

fn print_skills(reg: &Registry) {
    if reg.skills.is_empty() {
        println!("no skills loaded (build the plugins, or pass --plugins DIR)");
        return;
    }
    for (name, s) in &reg.skills {
        let m = &s.manifest;
        println!("{name}  -  {}", m.description);
        println!(
            "  from:     {}",
            reg.file_of(name).map(|p| p.display().to_string()).unwrap_or_default()
        );
        let mut outs = m.outcomes.clone();
        outs.push("error".into());
        println!("  outcomes: {}", outs.join(", "));
        let c = crate::model::schema::Checker::new(&m.params);
        let req = c.required(&m.params);
        let props = c.properties(&m.params);
        if props.is_empty() {
            println!("  params:   {}", if c.open(&m.params) { "any keys" } else { "none" });
        } else {
            println!("  params:");
            for (p, ps) in &props {
                let default = c
                    .resolve(ps)
                    .get("default")
                    .map(|d| format!(", default {d}"))
                    .unwrap_or_default();
                let required = if req.contains(p) { ", required" } else { "" };
                let doc = c
                    .resolve(ps)
                    .get("description")
                    .and_then(Value::as_str)
                    .map(|d| format!("  -  {d}"))
                    .unwrap_or_default();
                println!("    {p}: {}{required}{default}{doc}", c.describe(ps));
            }
        }
        let rc = crate::model::schema::Checker::new(&m.results);
        let rprops = rc.properties(&m.results);
        if !rprops.is_empty() {
            let r: Vec<String> = rprops
                .iter()
                .map(|(k, v)| format!("{k} ({})", rc.describe(v)))
                .collect();
            println!("  results:  {}", r.join(", "));
        }
        let fc = crate::model::schema::Checker::new(&m.feedback);
        let fprops = fc.properties(&m.feedback);
        if !fprops.is_empty() {
            let f: Vec<String> = fprops
                .iter()
                .map(|(k, v)| format!("{k} ({})", fc.describe(v)))
                .collect();
            println!("  feedback: {}", f.join(", "));
        } else if rc.returns_unlisted(&m.results) {
            println!("  results:  any keys");
        }
    }
}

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

/// A new run id: mission name, UTC time, and a few random hex digits.
pub fn new_run_id(mission: &str) -> String {
    let now = std::time::SystemTime::now();
    let stamp: String = humantime::format_rfc3339_seconds(now)
        .to_string()
        .chars()
        .filter(char::is_ascii_digit)
        .collect();
    let nanos = now
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    let salt = (nanos ^ std::process::id().rotate_left(16)) & 0xffff;
    format!(
        "{mission}-{}-{}-{salt:04x}",
        &stamp[..8.min(stamp.len())],
        &stamp[8.min(stamp.len())..]
    )
}

/// Options of one `mission run`.
#[derive(Debug)]
pub struct RunArgs<'a> {
    /// Journal path.
    pub journal: Option<&'a Path>,
    /// Seed.
    pub seed: u64,
    /// `--set` values.
    pub set: &'a [String],
    /// Trace, network, isolation and grace options.
    pub exec: &'a ExecArgs,
    /// Run id.
    pub run_id: Option<&'a str>,
    /// World of the embedded simulator.
    pub sim: Option<&'a str>,
    /// Its clock.
    pub sim_clock: SimClock,
    /// `mission resume`: the dead run.
    pub resume: Option<&'a ResumeFrom>,
}

/// A dead run read from its journal, for `mission resume`.
#[derive(Debug)]
pub struct ResumeFrom {
    /// Its events so far.
    pub events: Vec<crate::engine::events::Event>,
    /// Where it stood.
    pub state: crate::engine::executor::Resume,
    /// Its run id.
    pub run_id: String,
    /// Its seed.
    pub seed: u64,
    /// Its mission file.
    pub file: PathBuf,
}

impl ResumeFrom {
    /// Reads a journal; a last line cut short by the dead process is
    /// ignored (and removed when the journal is reopened).
    pub fn read(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| e.to_string())?;
        let complete = match text.rfind('\n') {
            Some(i) => &text[..=i],
            None => "",
        };
        let mut events = Vec::new();
        for (i, line) in complete.lines().enumerate() {
            let e: crate::engine::events::Event =
                serde_json::from_str(line).map_err(|e| format!("line {}: not a journal event: {e}", i + 1))?;
            events.push(e);
        }
        let state = crate::engine::executor::Resume::from_journal(&events)?;
        let first = &events[0];
        Ok(Self {
            run_id: first.run.clone().ok_or("mission_started has no run id")?,
            seed: first.seed.unwrap_or(0),
            file: PathBuf::from(first.file.clone().ok_or("mission_started has no file")?),
            events,
            state,
        })
    }
}

/// True when `endpoint` is `tcp/IP:PORT` and a connection there is
/// refused: no zenoh peer or router can be behind it.
fn nobody_listens(endpoint: &str) -> bool {
    let Some(addr) = endpoint
        .strip_prefix("tcp/")
        .and_then(|a| a.split('#').next())
        .and_then(|a| a.parse::<std::net::SocketAddr>().ok())
    else {
        return false;
    };
    matches!(
        std::net::TcpStream::connect_timeout(&addr, std::time::Duration::from_millis(500)),
        Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused
    )
}

fn client(connect: &Option<String>, config: &Option<PathBuf>) -> Result<Net, u8> {
    let o = mission_bus::BusOptions::client(connect.as_deref(), config.clone());
    Net::open(&o).map_err(|e| {
        eprintln!("mission: error: {e}");
        EXIT_INVALID
    })
}

/// Opens the run's session: the given endpoints, or the default port, or
/// (when that is taken by another run) a free loopback port, connected to
/// the run on the default port; true in that last case (the run joined
/// another's network).
fn open_run_session(args: &NetArgs) -> Result<(Net, bool), String> {
    let mut o = mission_bus::BusOptions {
        config_file: args.zenoh_config.clone(),
        listen: args.listen.clone(),
        connect: args.connect.clone(),
        no_listen: false,
        keep_trying: false,
    };
    // Another run holds the default port: take a free one and say so.
    let defaults = args.listen.is_empty() && args.zenoh_config.is_none();
    let use_free_port = |o: &mut mission_bus::BusOptions| -> Result<(), String> {
        let port = mission_bus::free_loopback_port().map_err(|e| format!("no free loopback port: {e}"))?;
        o.listen = vec![format!("tcp/127.0.0.1:{port}")];
        // Join the network of the run that holds the default port, so
        // `mission ls` and monitors there see this run too.
        if o.connect.is_empty() {
            o.connect = vec![format!("tcp/127.0.0.1:{}", mission_bus::DEFAULT_PORT)];
        }
        eprintln!(
            "mission: port {} is taken (another run?): joining it, listening on tcp/127.0.0.1:{port}",
            mission_bus::DEFAULT_PORT
        );
        Ok(())
    };
    let mut joined = false;
    if defaults && std::net::TcpListener::bind(("127.0.0.1", mission_bus::DEFAULT_PORT)).is_err() {
        use_free_port(&mut o)?;
        joined = args.connect.is_empty();
    }
    match Net::open(&o) {
        Ok(n) => Ok((n, joined)),
        // Lost a race for the default port with another process.
        Err(mission_bus::BusError::Open { message, .. })
            if defaults && o.listen.is_empty() && message.to_lowercase().contains("in use") =>
        {
            use_free_port(&mut o)?;
            Net::open(&o)
                .map(|n| (n, args.connect.is_empty()))
                .map_err(|e| e.to_string())
        }
        Err(e) => Err(e.to_string()),
    }
}

/// `mission sweep`'s arguments.
struct SweepCli<'a> {
    file: &'a Path,
    seeds: &'a str,
    worlds: &'a [String],
    worlds_dir: Option<&'a Path>,
    jobs: Option<usize>,
    out: &'a Path,
    set: &'a [String],
    isolation: Option<crate::plugins::plugin::Isolation>,
    keep_all: bool,
}

/// Parses `N` (0..N), `A..B` or `A,B,C`.
fn parse_seeds(s: &str) -> Result<Vec<u64>, String> {
    let bad = || format!("--seeds `{s}`: give a count N, a range A..B or a list A,B,C");
    let num = |t: &str| t.trim().parse::<u64>().map_err(|_| bad());
    let v: Vec<u64> = if let Some((a, b)) = s.split_once("..") {
        (num(a)?..num(b)?).collect()
    } else if s.contains(',') {
        s.split(',').map(num).collect::<Result<_, _>>()?
    } else {
        (0..num(s)?).collect()
    };
    if v.is_empty() || v.len() > 100_000 {
        return Err(format!("--seeds `{s}` gives {} seeds; give 1-100000", v.len()));
    }
    Ok(v)
}

fn sweep(cli: &Cli, a: &SweepCli<'_>) -> u8 {
    let fail = |m: String| {
        eprintln!("mission sweep: error: {m}");
        EXIT_INVALID
    };
    let seeds = match parse_seeds(a.seeds) {
        Ok(s) => s,
        Err(e) => return fail(e),
    };
    // Check the mission once here, rather than fail it in every run.
    let reg = load_registry(cli);
    if let Err(report) = load_file(a.file, Some(&reg)) {
        eprint!("{report}");
        eprintln!(
            "{}: {} error(s); nothing was run",
            a.file.display(),
            report.error_count()
        );
        return EXIT_INVALID;
    }
    for s in a.set {
        if let Err(e) = parse_set(s) {
            return fail(e);
        }
    }
    let mut worlds: Vec<Option<String>> = a.worlds.iter().map(|w| Some(w.clone())).collect();
    if let Some(dir) = a.worlds_dir {
        let mut files: Vec<String> = match std::fs::read_dir(dir) {
            Ok(d) => d
                .filter_map(|e| e.ok().map(|e| e.path()))
                .filter(|p| p.extension().is_some_and(|x| x == "yaml" || x == "yml"))
                .map(|p| p.display().to_string())
                .collect(),
            Err(e) => return fail(format!("--worlds-dir {}: {e}", dir.display())),
        };
        if files.is_empty() {
            return fail(format!("--worlds-dir {}: no *.yaml scenario files", dir.display()));
        }
        files.sort();
        worlds.extend(files.into_iter().map(Some));
    }
    for w in worlds.iter().flatten() {
        if let Err(e) = crate::cli::embedded::check(w) {
            return fail(format!("world `{w}`: {e}"));
        }
    }
    if worlds.is_empty() {
        worlds.push(None);
    }
    let exe = match std::env::current_exe() {
        Ok(e) => e,
        Err(e) => return fail(format!("cannot find this executable: {e}")),
    };
    let mut global_args = Vec::new();
    if cli.no_workspace_plugins {
        global_args.push("--no-workspace-plugins".to_string());
    }
    for p in &cli.plugins {
        global_args.push("--plugins".into());
        global_args.push(p.display().to_string());
    }
    let mut run_args = Vec::new();
    for s in a.set {
        run_args.push("--set".to_string());
        run_args.push(s.clone());
    }
    if let Some(i) = a.isolation {
        run_args.push("--isolation".into());
        run_args.push(
            clap::ValueEnum::to_possible_value(&i).map_or_else(|| "process".into(), |v| v.get_name().to_string()),
        );
    }
    let jobs = a
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from))
        .max(1);
    let plan = crate::cli::sweep::SweepPlan {
        file: a.file.to_path_buf(),
        seeds,
        worlds,
        jobs,
        out: a.out.to_path_buf(),
        global_args,
        run_args,
        keep_all: a.keep_all,
    };
    if let Err(e) = std::fs::create_dir_all(plan.out.join("journals")) {
        return fail(format!("{}: {e}", plan.out.display()));
    }
    let total = plan.seeds.len() * plan.worlds.len();
    println!(
        "sweeping {} over {} seeds x {} worlds ({total} runs, {jobs} at a time) into {}",
        plan.file.display(),
        plan.seeds.len(),
        plan.worlds.len(),
        plan.out.display()
    );
    let t0 = std::time::Instant::now();
    let runs = crate::cli::sweep::run_all(&plan, &exe, |n, total, r| {
        println!(
            "[{n}/{total}] {}seed {}: {}{} ({:.1} s)",
            r.world.as_deref().map_or(String::new(), |w| format!("{w} ")),
            r.seed,
            r.outcome.as_deref().unwrap_or("no outcome"),
            if r.success { "" } else { " (failure)" },
            r.duration
        );
        if let Some(p) = &r.problem {
            println!("    {p}");
        }
    });
    let wall = t0.elapsed().as_secs_f64();
    let md = crate::cli::sweep::report(&plan, &runs, wall);
    let written = std::fs::write(plan.out.join("report.md"), &md)
        .and_then(|()| std::fs::write(plan.out.join("sweep.svg"), crate::cli::sweep::figure(&plan, &runs)))
        .and_then(|()| {
            std::fs::write(
                plan.out.join("runs.json"),
                serde_json::to_string_pretty(&runs).unwrap_or_default(),
            )
        });
    if let Err(e) = written {
        return fail(format!("{}: {e}", plan.out.display()));
    }
    let k = runs.iter().filter(|r| r.success).count();
    let (lo, hi) = crate::cli::sweep::wilson(k, runs.len());
    println!(
        "success {k} of {} ({:.1}%, 95% interval {:.1}-{:.1}%); report {}",
        runs.len(),
        100.0 * k as f64 / runs.len().max(1) as f64,
        100.0 * lo,
        100.0 * hi,
        plan.out.join("report.md").display()
    );
    EXIT_OK
}

fn run_mission(reg: &mut Registry, file: &Path, args: &RunArgs<'_>) -> u8 {
    let RunArgs { journal, seed, set, .. } = *args;
    let ExecArgs { verbose, quiet, .. } = *args.exec;
    let loaded = match load_file(file, Some(reg)) {
        Ok(l) => l,
        Err(report) => {
            eprint!("{report}");
            eprintln!("{}: {} error(s); nothing was run", file.display(), report.error_count());
            return EXIT_INVALID;
        }
    };
    eprint!("{}", loaded.warnings);
    let isolation = args.exec.isolation.or(loaded.mission.isolation).unwrap_or_default();
    for p in reg.set_isolation(isolation) {
        eprintln!("mission: warning: {p}");
    }
    let reg: &Registry = reg;
    let mut overrides = Vec::new();
    for s in set {
        match parse_set(s) {
            Ok(kv) => overrides.push(kv),
            Err(e) => {
                eprintln!("mission: error: {e}");
                return EXIT_INVALID;
            }
        }
    }
    let mission = loaded.mission;
    let run_id = args.run_id.map_or_else(|| new_run_id(&mission.name), str::to_owned);
    if !crate::model::mission::valid_name(&run_id) {
        eprintln!("mission: error: run id `{run_id}` must be letters, digits, `_` and `-`");
        return EXIT_INVALID;
    }
    let (net, joined) = match open_run_session(&args.exec.net) {
        Ok(n) => n,
        Err(e) => {
            eprintln!("mission: error: {e}");
            return EXIT_INVALID;
        }
    };
    let Some((world, robot_net, _server, guard)) = choose_robots(&mission, reg, &net, joined, args) else {
        net.close();
        return EXIT_INVALID;
    };
    let journal_path = journal.map_or_else(
        || PathBuf::from("runs").join(format!("{run_id}.jsonl")),
        Path::to_path_buf,
    );
    let mut sinks: Vec<Box<dyn Sink>> = Vec::new();
    let opened = match args.resume {
        Some(_) => Journal::append(&journal_path),
        None => Journal::create(&journal_path),
    };
    match opened {
        Ok(j) => sinks.push(Box::new(j)),
        Err(e) => {
            eprintln!("mission: error: cannot create journal {}: {e}", journal_path.display());
            return EXIT_INVALID;
        }
    }
    if !quiet {
        sinks.push(Box::new(Trace::new(std::io::stdout(), verbose)));
    }
    let bus = match args.resume {
        Some(r) => Bus::continuing(
            sinks,
            r.state.last_seq + 1,
            std::time::Duration::from_secs_f64(r.state.elapsed.max(0.0)),
        ),
        None => Bus::new(sinks),
    };
    let exec = Executor::new(
        &mission,
        reg,
        bus,
        RunOptions {
            seed,
            run_id: run_id.clone(),
            overrides,
            net: Some(robot_net.clone()),
            halt_grace: Some(args.exec.halt_grace),
            resume: args.resume.map(|r| r.state.clone()),
            world: world.clone(),
            map: _server.as_ref().and_then(|s| s.map.clone()),
            robots: Some(guard.clone()),
        },
    );
    // An inline skill that ignored its halt: the watchdog has journaled the
    // end of the run; the executor thread cannot come back, so exit.
    let name = mission.name.clone();
    let shown = journal_path.display().to_string();
    let linger = args.exec.linger;
    exec.on_abandon(Box::new(move |s| {
        // Let the publisher send the last events to monitors.
        std::thread::sleep(linger);
        println!(
            "{name}: {} (failure: an inline skill was abandoned); journal {shown}",
            s.outcome
        );
        let code = if s.stopped == Some(crate::engine::executor::Stop::Interrupted) {
            EXIT_INTERRUPTED
        } else {
            EXIT_FAILURE
        };
        std::process::exit(i32::from(code));
    }));
    let telemetry = match crate::net::remote::Telemetry::start(&net, &run_id, &mission, exec.handle()) {
        Ok((t, sink)) => {
            if let Some(r) = args.resume {
                t.preload(&r.events);
            }
            exec.bus().add(sink);
            t
        }
        Err(e) => {
            eprintln!("mission: error: cannot publish the run: {e}");
            return EXIT_INVALID;
        }
    };
    if !quiet {
        eprintln!(
            "mission: run {run_id} on {}; watch with `mission monitor {run_id}`",
            net.endpoints()
        );
    }
    let handle = exec.handle();
    let presses = std::sync::atomic::AtomicU32::new(0);
    let installed = ctrlc::set_handler(move || {
        if presses.fetch_add(1, std::sync::atomic::Ordering::SeqCst) == 0 {
            eprintln!("\nmission: interrupted: halting running skills (Ctrl-C again to quit at once)");
            handle.interrupt();
        } else {
            eprintln!("mission: quitting without waiting for skills to halt");
            std::process::exit(i32::from(EXIT_INTERRUPTED));
        }
    });
    if let Err(e) = installed {
        tracing::warn!("cannot install the Ctrl-C handler: {e}");
    }
    guard.watch();
    let summary = exec.run();
    guard.finish();
    drop(exec);
    telemetry.finish(args.exec.linger);
    drop(_server);
    robot_net.close();
    net.close();
    println!(
        "{}: {} ({}); journal {}",
        mission.name,
        summary.outcome,
        if summary.success { "success" } else { "failure" },
        journal_path.display()
    );
    match (summary.stopped, summary.success) {
        (Some(crate::engine::executor::Stop::Interrupted), _) => EXIT_INTERRUPTED,
        (_, true) => EXIT_OK,
        _ => EXIT_FAILURE,
    }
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

/// True when every endpoint in `listen` is on a loopback address (none
/// given: the shipped default, `tcp/127.0.0.1:7447`).
fn loopback_only(listen: &[String]) -> bool {
    listen.iter().all(|e| {
        let addr = e.split_once('/').map_or(e.as_str(), |(_, a)| a);
        let addr = addr.split('#').next().unwrap_or(addr);
        let host = addr.rsplit_once(':').map_or(addr, |(h, _)| h);
        let host = host.trim_start_matches('[').trim_end_matches(']');
        host == "localhost" || host.parse::<std::net::IpAddr>().is_ok_and(|ip| ip.is_loopback())
    })
}

/// The robot(s) a run drives: the world of the embedded simulator, the
/// session its skills use, the server, and the guard that has checked
/// every robot the mission names. `None` after saying why the run cannot
/// start.
///
/// The embedded simulator starts when the run is given no robot to drive
/// (no `--connect`, no `--zenoh-config`) and the mission names a
/// `simulator:`, or with `--sim`. On a run given a network (or listening
/// off loopback, or joined to another run), the simulator and the skills
/// get a private session connected to nothing: no one on the network can
/// reach the simulated robot, and the skills' commands reach nothing there.
/// A run given a network otherwise drives the robots it finds on it.
#[allow(clippy::type_complexity)]
fn choose_robots(
    mission: &crate::model::mission::Mission,
    reg: &Registry,
    net: &Net,
    joined: bool,
    args: &RunArgs<'_>,
) -> Option<(
    Option<String>,
    Net,
    Option<crate::cli::embedded::Embedded>,
    std::sync::Arc<crate::engine::robots::RobotGuard>,
)> {
    let n = &args.exec.net;
    let fail = |m: String| {
        eprintln!("mission: error: {m}");
    };
    let given = match (&n.zenoh_config, n.connect.is_empty()) {
        (Some(f), _) => Some(format!("--zenoh-config {}", f.display())),
        (None, false) => Some(format!("--connect {}", n.connect.join(" --connect "))),
        (None, true) => None,
    };
    let world = match (args.sim, &given) {
        (Some(w), _) => Some(w.to_owned()),
        (None, None) => mission.simulator.clone(),
        (None, Some(_)) => None,
    };
    let private = world.is_some() && (given.is_some() || joined || !loopback_only(&n.listen));
    let robot_net = if private {
        match Net::open(&mission_bus::BusOptions {
            no_listen: true,
            ..Default::default()
        }) {
            Ok(n) => n,
            Err(e) => {
                fail(e.to_string());
                return None;
            }
        }
    } else {
        net.clone()
    };
    if args.resume.is_some()
        && let Some(w) = &world
    {
        eprintln!(
            "mission resume: warning: the embedded simulator starts `{w}` afresh; resume against the robot or `sim serve` the run used (--connect)"
        );
    }
    let server = match &world {
        Some(w) => match start_embedded(&robot_net, w, args.seed, args.sim_clock) {
            Ok(s) => Some(s),
            Err(e) => {
                fail(e);
                return None;
            }
        },
        None => None,
    };
    if let (None, Some(g), Some(sim)) = (&world, &given, &mission.simulator)
        && !args.exec.quiet
    {
        eprintln!(
            "mission: this run was given a network ({g}): the mission's `simulator: {sim}` is not started; it drives the robots it finds there (--sim {sim} runs the simulator instead, privately)"
        );
    }
    let guard = crate::engine::robots::RobotGuard::new(robot_net.clone());
    let wait = if world.is_some() {
        // The embedded world is up already; a name it does not serve is
        // not going to appear on a private session.
        args.exec.robot_wait.min(std::time::Duration::from_secs(2))
    } else {
        args.exec.robot_wait
    };
    for name in crate::engine::robots::named_robots(mission, reg) {
        match guard.verify(&name, wait) {
            Ok(zid) => {
                if !args.exec.quiet && world.is_none() {
                    eprintln!(
                        "mission: drives robot `{name}` (zenoh id {zid}) on {}",
                        robot_net.endpoints()
                    );
                }
            }
            Err(m) => {
                let what_to_do = match (&world, &given) {
                    (Some(w), _) => format!("the embedded world `{w}` does not serve robot `{name}`"),
                    (None, Some(g)) => format!(
                        "this run was given a network ({g}) and found no such robot there: start the robot (or `sim serve WORLD` connected to it) first, or run without --connect/--zenoh-config to use the embedded simulator"
                    ),
                    (None, None) => "no simulator was started (the mission names no `simulator:`): give --sim WORLD, or --connect the robot".to_string(),
                };
                if m.starts_with("no robot") {
                    fail(format!("{m}; {what_to_do}; nothing was run"));
                } else {
                    fail(format!("{m}; nothing was run"));
                }
                drop(server);
                if private {
                    robot_net.close();
                }
                return None;
            }
        }
    }
    Some((world, robot_net, server, guard))
}

fn start_embedded(net: &Net, world: &str, seed: u64, clock: SimClock) -> Result<crate::cli::embedded::Embedded, String> {
    let clock = match clock {
        SimClock::Lockstep => robot_interface::ClockMode::Lockstep,
        SimClock::Realtime => robot_interface::ClockMode::Realtime,
    };
    crate::cli::embedded::start(net, world, seed, clock)
}

#[cfg(test)]
mod tests {
    #[test]
    fn only_loopback_listeners_count_as_loopback() {
        assert!(super::loopback_only(&[]), "the default listens on 127.0.0.1");
        assert!(super::loopback_only(&[
            "tcp/127.0.0.1:7447".into(),
            "tcp/127.0.0.3:9".into(),
            "tcp/[::1]:7447".into(),
            "tcp/localhost:1".into(),
        ]));
        assert!(!super::loopback_only(&["tcp/192.168.1.5:7447".into()]));
        assert!(!super::loopback_only(&[
            "tcp/127.0.0.1:7447".into(),
            "tcp/10.0.0.2:7447".into()
        ]));
        assert!(!super::loopback_only(&["tcp/robot.example:7447".into()]));
    }
}
