//! The options of one run, shared by `mission run` and `mission resume`
//! and read by `drive` to choose its robots.

use std::path::{Path, PathBuf};

use crate::engine::events::Event;
use crate::engine::executor::Resume;
use crate::engine::journal::JournalSync;
use crate::plugins::plugin::Isolation;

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
    pub isolation: Option<Isolation>,
    /// How long a halted skill may take to return before it is killed
    /// with its host (inline: abandoned, ending the run), e.g. 500ms.
    #[arg(long, value_parser = humantime::parse_duration, default_value = "2s")]
    pub halt_grace: std::time::Duration,
    /// How long the run waits, before anything runs, for each robot its
    /// mission names to answer; none, or two on one name, and it does not
    /// start.
    #[arg(long, value_parser = humantime::parse_duration, default_value = "5s")]
    pub robot_wait: std::time::Duration,
    /// How long a robot's link may be down (its liveliness token gone: a
    /// router restarting) before its skill ends `link_lost`, e.g. 3s;
    /// meanwhile no command goes to it. Default: the mission's
    /// `link_grace:`, else 5s.
    #[arg(long, value_parser = humantime::parse_duration)]
    pub link_grace: Option<std::time::Duration>,
    #[command(flatten)]
    pub journal: JournalArgs,
}

/// What a run does when its journal cannot be written.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum OnJournalError {
    /// Halt the mission through the halt path (skills halted, the robot
    /// stopped as an abort stops it): nothing runs unrecorded.
    #[default]
    Halt,
    /// Go on without a journal (said in the trace, to monitors, on the
    /// last line and in the exit status).
    Continue,
}

/// The journal's options.
#[derive(Debug, Clone, clap::Args)]
pub struct JournalArgs {
    /// When the journal cannot be written (a full disk): halt the mission,
    /// or go on without a record. Either way the last line says so and the
    /// exit status is 3.
    #[arg(long, value_enum, default_value_t = OnJournalError::Halt)]
    pub on_journal_error: OnJournalError,
    /// What is synced to the disk before the run goes on: never (a power
    /// cut loses what the kernel had not written back), state (every state
    /// entry and exit, start, end and commands) or event.
    #[arg(long, value_enum, default_value_t = JournalSync::Never)]
    pub journal_sync: JournalSync,
    /// Disk to reserve for the journal before anything runs (e.g. 64MiB):
    /// a full disk is found before the robot moves.
    #[arg(long, value_name = "SIZE", value_parser = parse_bytes)]
    pub journal_reserve: Option<u64>,
}

/// `64MiB`, `10MB`, `4096`.
fn parse_bytes(s: &str) -> Result<u64, String> {
    parse_size::parse_size(s).map_err(|e| format!("{e} (write a size such as 64MiB, 10MB or 4096)"))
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

/// Options of one run, from `mission run` or `mission resume`.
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
    pub events: Vec<Event>,
    /// Where it stood.
    pub state: Resume,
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
            let e: Event =
                serde_json::from_str(line).map_err(|e| format!("line {}: not a journal event: {e}", i + 1))?;
            events.push(e);
        }
        let state = Resume::from_journal(&events).map_err(|e| e.to_string())?;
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
