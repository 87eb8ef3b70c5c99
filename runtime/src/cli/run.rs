//! `mission run` and `mission resume`: one run, traced live, journaled,
//! published on zenoh and obeying its control key.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicU32, Ordering};

use serde_json::Value;

use super::context::{Context, parse_set};
use super::drive::{Driven, choose_robots, mission_clock, open_run_session};
use super::error::{CliError, CliResult};
use super::error::{EXIT_FAILURE, EXIT_INTERRUPTED, EXIT_JOURNAL, EXIT_OK};
pub use super::options::{ExecArgs, NetArgs, OnJournalError, ResumeFrom, RunArgs, SimClock};
use crate::engine::events::{Bus, Sink, Trace};
use crate::engine::executor::{Executor, RunOptions, RunSummary, Stop};
use crate::engine::journal::{Journal, JournalHealth};
use crate::model::mission::{Mission, load_file, valid_name};
use crate::net::remote::Telemetry;
use crate::plugins::plugin::Registry;

/// `mission run`'s arguments.
#[derive(Debug, clap::Args)]
pub struct RunCmd {
    /// Mission file.
    pub file: PathBuf,
    /// Journal path (default: runs/RUN-ID.jsonl).
    #[arg(long, value_name = "PATH")]
    pub journal: Option<PathBuf>,
    /// Seed for every skill's random generator.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Override an initial blackboard value (value is YAML), repeatable.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub set: Vec<String>,
    #[command(flatten)]
    pub exec: ExecArgs,
    /// Run id (default: MISSION-DATE-TIME-XXXX); monitors name it.
    #[arg(long, value_name = "ID")]
    pub run_id: Option<String>,
    /// World for the embedded simulator (default: the mission's
    /// `simulator:` when the run is given no network). With --connect
    /// or --zenoh-config it runs on a private session no one else
    /// reaches, and the run drives it, not a robot on the network.
    #[arg(long, value_name = "WORLD")]
    pub sim: Option<String>,
    /// Clock of the embedded simulator.
    #[arg(long, value_enum, default_value_t = SimClock::Lockstep)]
    pub sim_clock: SimClock,
}

/// `mission resume`'s arguments.
#[derive(Debug, clap::Args)]
pub struct ResumeCmd {
    /// The dead run's journal.
    pub journal: PathBuf,
    #[command(flatten)]
    pub exec: ExecArgs,
    /// World for the embedded simulator (it starts afresh: resume
    /// against the robot the run used); private with a network.
    #[arg(long, value_name = "WORLD")]
    pub sim: Option<String>,
}

impl RunCmd {
    /// Runs the mission.
    pub fn execute(&self, cx: &Context<'_>) -> CliResult {
        let mut reg = cx.registry();
        let opts = RunArgs {
            journal: self.journal.as_deref(),
            seed: self.seed,
            set: &self.set,
            exec: &self.exec,
            run_id: self.run_id.as_deref(),
            sim: self.sim.as_deref(),
            sim_clock: self.sim_clock,
            resume: None,
        };
        run_mission(&mut reg, &self.file, &opts)
    }
}

impl ResumeCmd {
    /// Goes on with the dead run.
    pub fn execute(&self, cx: &Context<'_>) -> CliResult {
        let from = ResumeFrom::read(&self.journal)
            .map_err(|e| CliError::failed("mission resume", format!("{}: {e}", self.journal.display())))?;
        let mut reg = cx.registry();
        let opts = RunArgs {
            journal: Some(self.journal.as_path()),
            seed: from.seed,
            set: &[],
            exec: &self.exec,
            run_id: Some(from.run_id.as_str()),
            sim: self.sim.as_deref(),
            sim_clock: SimClock::Lockstep,
            resume: Some(&from),
        };
        run_mission(&mut reg, &from.file, &opts)
    }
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

fn fail(message: impl Into<String>) -> CliError {
    CliError::failed("mission", message)
}

/// The mission loaded and checked, its isolation set, and its `--set`
/// values parsed.
fn prepare(reg: &mut Registry, file: &Path, args: &RunArgs<'_>) -> Result<(Mission, Vec<(String, Value)>), CliError> {
    let loaded = load_file(file, Some(reg)).map_err(|report| CliError::Mission {
        report,
        file: file.to_path_buf(),
        ran_nothing: true,
    })?;
    eprint!("{}", loaded.warnings);
    let isolation = args.exec.isolation.or(loaded.mission.isolation).unwrap_or_default();
    for p in reg.set_isolation(isolation) {
        eprintln!("mission: warning: {p}");
    }
    let overrides = args
        .set
        .iter()
        .map(|s| parse_set(s))
        .collect::<Result<Vec<_>, _>>()
        .map_err(fail)?;
    Ok((loaded.mission, overrides))
}

/// The journal (created, or appended to on resume, its disk reserved when
/// asked) and the live trace.
fn sinks(path: &Path, args: &RunArgs<'_>) -> Result<(Vec<Box<dyn Sink>>, JournalHealth), CliError> {
    let opened = match args.resume {
        Some(_) => Journal::append(path),
        None => Journal::create(path),
    };
    let journal = opened
        .map_err(|e| fail(format!("cannot create journal {}: {e}", path.display())))?
        .with_sync(args.exec.journal.journal_sync);
    if let Some(bytes) = args.exec.journal.journal_reserve {
        journal.reserve(bytes).map_err(|e| {
            fail(format!(
                "cannot reserve {bytes} bytes for the journal {}: {e}; nothing was run (free space, or reserve less with --journal-reserve)",
                path.display()
            ))
        })?;
    }
    let health = journal.health();
    let mut sinks: Vec<Box<dyn Sink>> = vec![Box::new(journal)];
    if !args.exec.quiet {
        sinks.push(Box::new(Trace::new(std::io::stdout(), args.exec.verbose)));
    }
    Ok((sinks, health))
}

/// The exit status of a finished run.
fn status_of(summary: &RunSummary) -> u8 {
    match (summary.stopped, summary.success) {
        (Some(Stop::Interrupted), _) => EXIT_INTERRUPTED,
        (_, true) => EXIT_OK,
        _ => EXIT_FAILURE,
    }
}

/// An inline skill that ignored its halt: the watchdog has journaled the
/// end of the run; the executor thread cannot come back, so exit.
fn exit_when_abandoned(exec: &Executor<'_>, mission: &str, journal: &Path, linger: std::time::Duration) {
    let name = mission.to_owned();
    let shown = journal.display().to_string();
    exec.on_abandon(Box::new(move |s| {
        // Let the publisher send the last events to monitors.
        std::thread::sleep(linger);
        println!(
            "{name}: {} (failure: an inline skill was abandoned); journal {shown}",
            s.outcome
        );
        let code = if s.stopped == Some(Stop::Interrupted) {
            EXIT_INTERRUPTED
        } else {
            EXIT_FAILURE
        };
        std::process::exit(i32::from(code));
    }));
}

/// A journal that cannot be written is a fault said to every other sink;
/// by default the run halts (nothing runs unrecorded).
fn halt_on_journal_failure(exec: &Executor<'_>, health: &JournalHealth, journal: &Path, policy: OnJournalError) {
    let handle = exec.handle();
    let shown = journal.display().to_string();
    health.on_failure(move |why| {
        let halt = policy == OnJournalError::Halt;
        let then = if halt {
            "halting the run (--on-journal-error halt)"
        } else {
            "the run goes on without a record (--on-journal-error continue)"
        };
        handle.fault(
            &format!("journal {shown} cannot be written ({why}); {then}"),
            "journal",
            halt,
        );
    });
}

/// Ctrl-C halts the running skills; a second one quits at once.
fn halt_on_ctrl_c(exec: &Executor<'_>) {
    let handle = exec.handle();
    let presses = AtomicU32::new(0);
    let installed = ctrlc::set_handler(move || {
        if presses.fetch_add(1, Ordering::SeqCst) == 0 {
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
}

/// One run: load, choose the robots, journal, publish, execute, report.
fn run_mission(reg: &mut Registry, file: &Path, args: &RunArgs<'_>) -> CliResult {
    let (mission, overrides) = prepare(reg, file, args)?;
    let reg: &Registry = reg;
    let run_id = args.run_id.map_or_else(|| new_run_id(&mission.name), str::to_owned);
    if !valid_name(&run_id) {
        return Err(fail(format!("run id `{run_id}` must be letters, digits, `_` and `-`")));
    }
    let journal_path = args.journal.map_or_else(
        || PathBuf::from("runs").join(format!("{run_id}.jsonl")),
        Path::to_path_buf,
    );
    // The journal first: a disk too full for it is found before the
    // network opens and before any robot is looked for.
    let (sinks, health) = sinks(&journal_path, args)?;
    let (net, joined) = open_run_session(&args.exec.net).map_err(fail)?;
    let driven = match choose_robots(&mission, reg, &net, joined, args) {
        Ok(d) => d,
        Err(e) => {
            net.close();
            return Err(e);
        }
    };
    let bus = match args.resume {
        Some(r) => Bus::continuing(
            sinks,
            r.state.last_seq + 1,
            std::time::Duration::from_secs_f64(r.state.elapsed.max(0.0)),
        ),
        None => Bus::new(sinks),
    };
    let clock = mission_clock(&mission, reg, &driven);
    let Driven {
        world,
        net: robot_net,
        server,
        guard,
    } = driven;
    let exec = Executor::new(
        &mission,
        reg,
        bus,
        RunOptions {
            seed: args.seed,
            run_id: run_id.clone(),
            overrides,
            net: Some(robot_net.clone()),
            halt_grace: Some(args.exec.halt_grace),
            resume: args.resume.map(|r| r.state.clone()),
            world,
            map: server.as_ref().and_then(|s| s.map.clone()),
            robots: Some(Arc::clone(&guard)),
            clock: Some(clock),
            link_grace: args.exec.link_grace,
        },
    );
    exit_when_abandoned(&exec, &mission.name, &journal_path, args.exec.linger);
    halt_on_journal_failure(&exec, &health, &journal_path, args.exec.journal.on_journal_error);
    let (telemetry, sink) = Telemetry::start(&net, &run_id, &mission, exec.handle())
        .map_err(|e| fail(format!("cannot publish the run: {e}")))?;
    if let Some(r) = args.resume {
        telemetry.preload(&r.events);
    }
    exec.bus().add(sink);
    if !args.exec.quiet {
        eprintln!(
            "mission: run {run_id} on {}; watch with `mission monitor {run_id}`",
            net.endpoints()
        );
    }
    halt_on_ctrl_c(&exec);
    guard.watch();
    let summary = exec.run();
    // The hook holds the executor's handle, and the executor the journal:
    // let go of it so the executor (and the journal's last flush) drops.
    health.forget_failure_hook();
    guard.finish();
    drop(exec);
    telemetry.finish(args.exec.linger);
    drop(server);
    robot_net.close();
    net.close();
    // The journal was flushed when the executor's bus was dropped.
    Ok(report(&mission.name, &summary, &journal_path, &health, args))
}

/// The run's last line, and its exit status.
fn report(mission: &str, summary: &RunSummary, journal: &Path, health: &JournalHealth, args: &RunArgs<'_>) -> u8 {
    let kind = if summary.success { "success" } else { "failure" };
    if let Some((why, lost)) = health.problem() {
        // Said last, and in the exit status: a sweep or a supervisor must
        // not take the record for a whole one.
        let policy = match args.exec.journal.on_journal_error {
            // (A write that failed as the run ended halted nothing.)
            OnJournalError::Halt if summary.stopped.is_none() => "the run had ended",
            OnJournalError::Halt => "the run was halted",
            OnJournalError::Continue => "the run went on without it",
        };
        println!(
            "{mission}: {} ({kind}); journal {} is INCOMPLETE: a write failed ({why}); {lost} event(s) not written; {policy}",
            summary.outcome,
            journal.display()
        );
        return EXIT_JOURNAL;
    }
    println!("{mission}: {} ({kind}); journal {}", summary.outcome, journal.display());
    status_of(summary)
}
