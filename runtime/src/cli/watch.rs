//! The commands that look at runs from elsewhere on the network:
//! `monitor`, `ls`, `control`.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use mission_bus::{Bus as Net, BusError, BusOptions};

use super::error::{CliError, CliResult};
use super::error::{EXIT_FAILURE, EXIT_OK};
use crate::net::monitor::{MonitorOptions, monitor};
use crate::net::remote;

/// Where a command finds the runs.
#[derive(Debug, Clone, clap::Args)]
pub struct Endpoint {
    /// Endpoint of the runtime (or a router) to connect to (default:
    /// the --zenoh-config file's, else tcp/127.0.0.1:7447).
    #[arg(long)]
    pub connect: Option<String>,
    /// A zenoh JSON5 configuration replacing the default.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
}

impl Endpoint {
    fn options(&self) -> BusOptions {
        BusOptions::client(self.connect.as_deref(), self.zenoh_config.clone())
    }
}

/// `mission monitor`'s arguments.
#[derive(Debug, clap::Args)]
pub struct MonitorCmd {
    /// Run id (default: the only run visible).
    pub run: Option<String>,
    #[command(flatten)]
    pub at: Endpoint,
    /// Write every event, in order, as JSON Lines (the journal's format).
    #[arg(long, value_name = "PATH")]
    pub record: Option<PathBuf>,
    /// How long to wait for the run to appear.
    #[arg(long, value_parser = humantime::parse_duration, default_value = "10s")]
    pub wait: Duration,
    /// How long the run may be unreachable (a router restarting) before
    /// the monitor gives up on it; when it comes back, what was missed is
    /// filled from its history.
    #[arg(long, value_parser = humantime::parse_duration, default_value = "15s")]
    pub reconnect: Duration,
    /// Print only the summary.
    #[arg(short, long)]
    pub quiet: bool,
}

/// `mission ls`'s arguments.
#[derive(Debug, clap::Args)]
pub struct LsCmd {
    #[command(flatten)]
    pub at: Endpoint,
}

/// `mission control`'s arguments.
#[derive(Debug, clap::Args)]
pub struct ControlCmd {
    /// Run id.
    pub run: String,
    /// pause | resume | abort | estop
    pub command: String,
    #[command(flatten)]
    pub at: Endpoint,
    /// Send as this user (on `missions/RUN/control/USER`); default: the
    /// configuration's user/password user, else the bare key
    /// (journaled `anonymous`).
    #[arg(long = "as", value_name = "USER")]
    pub user: Option<String>,
}

impl MonitorCmd {
    /// Follows the run until it ends.
    pub fn execute(&self) -> CliResult {
        let fail = |e: String| CliError::failed("mission monitor", e);
        // The runtime may not be up yet: keep trying for --wait.
        let end = Instant::now() + self.wait;
        let net = loop {
            match Net::open(&self.at.options()) {
                Ok(n) => break n,
                Err(e) if Instant::now() >= end || !matches!(e, BusError::Open { .. }) => {
                    return Err(fail(e.to_string()));
                }
                Err(_) => std::thread::sleep(Duration::from_millis(200)),
            }
        };
        let opts = MonitorOptions {
            run: self.run.clone(),
            record: self.record.clone(),
            wait: self.wait,
            print: !self.quiet,
            queue: 65_536,
            delay: Duration::ZERO,
            reconnect: self.reconnect,
        };
        match monitor(&net, &opts).map_err(fail)? {
            r if r.outcome.is_some() => Ok(EXIT_OK),
            _ => Ok(EXIT_FAILURE),
        }
    }
}

impl LsCmd {
    /// Lists the runs visible on the network.
    pub fn execute(&self) -> CliResult {
        let o = self.at.options();
        let ep = o.connect.join(", ");
        let plain = self.at.zenoh_config.is_none();
        // Nothing listens there: no runtime, so no runs (not an error).
        if plain && o.connect.first().is_some_and(|c| nobody_listens(c)) {
            println!("no runs visible on {ep} (nothing listens there)");
            return Ok(EXIT_OK);
        }
        let net = match Net::open(&o) {
            Ok(n) => n,
            Err(BusError::Open { .. }) if plain => {
                println!("no runs visible on {ep} (nothing answers there)");
                return Ok(EXIT_OK);
            }
            Err(e) => return Err(CliError::failed("mission ls", e.to_string())),
        };
        let runs = remote::list_runs(&net, Duration::from_secs(1)).unwrap_or_default();
        if runs.is_empty() {
            println!("no runs visible on {}", net.endpoints());
        }
        for r in runs {
            match remote::snapshot(&net, &r, Duration::from_secs(2)) {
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
        Ok(EXIT_OK)
    }
}

impl ControlCmd {
    /// Sends the command and prints the run's reply.
    pub fn execute(&self) -> CliResult {
        let fail = |e: String| CliError::failed("mission control", e);
        remote::parse_control(self.command.as_bytes()).map_err(fail)?;
        let net = Net::open(&self.at.options()).map_err(|e| CliError::failed("mission", e.to_string()))?;
        let v = remote::control(
            &net,
            &self.run,
            &self.command,
            self.user.as_deref(),
            Duration::from_secs(3),
        )
        .map_err(|e| fail(e.to_string()))?;
        println!("{}: {}: {v}", self.run, self.command);
        Ok(EXIT_OK)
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
        std::net::TcpStream::connect_timeout(&addr, Duration::from_millis(500)),
        Err(e) if e.kind() == std::io::ErrorKind::ConnectionRefused
    )
}
