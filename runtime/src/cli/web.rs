//! `mission web`: the browser monitor's server.

use std::io::Write as _;
use std::path::PathBuf;
use std::time::Duration;

use mission_bus::{Bus as Net, BusError, BusOptions};

use super::error::EXIT_OK;
use super::error::{CliError, CliResult};
use super::router::serve_until;
use crate::net::web::{WebError, WebOptions, WebServer};

/// `mission web`'s arguments.
#[derive(Debug, clap::Args)]
pub struct WebCmd {
    /// A journal to replay (repeatable). With journals and no
    /// --connect, only the journals are shown (no network).
    #[arg(long, value_name = "FILE")]
    pub journal: Vec<PathBuf>,
    /// Endpoint of a runtime (or a router) to follow runs on
    /// (repeatable; default tcp/127.0.0.1:7447 unless only journals are
    /// given). The monitor starts at once and keeps trying.
    #[arg(long, value_name = "ENDPOINT")]
    pub connect: Vec<String>,
    /// A zenoh JSON5 configuration replacing the default.
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: Option<PathBuf>,
    /// Address of the web server (port 0: any free port).
    #[arg(long, value_name = "ADDR", default_value = "127.0.0.1:8080")]
    pub http: std::net::SocketAddr,
    /// Allow an address other than 127.0.0.1 / ::1 for --http. Every
    /// request must then carry the access token.
    #[arg(long)]
    pub allow_remote: bool,
    /// The access token (default with --allow-remote: a random one,
    /// printed in the page's address).
    #[arg(long, env = "MISSION_WEB_TOKEN", hide_env_values = true)]
    pub token: Option<String>,
    /// Show pause, resume, abort and e-stop on the page and accept them
    /// (journaled as sent by this web monitor).
    #[arg(long)]
    pub control: bool,
    /// Stop serving after this long (scripts, tests), e.g. 10min.
    #[arg(long, value_parser = humantime::parse_duration)]
    pub exit_after: Option<Duration>,
}

fn fail(e: impl Into<String>) -> CliError {
    CliError::failed("mission web", e)
}

/// A token nobody can guess: 128 bits from the kernel.
fn random_token() -> Result<String, String> {
    let mut b = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut b))
        .map_err(|e| format!("cannot make an access token: {e}"))?;
    Ok(b.iter().map(|x| format!("{x:02x}")).collect())
}

impl WebCmd {
    /// The session the monitor follows runs on: none when it only replays
    /// journals.
    fn session(&self) -> Result<Option<Net>, CliError> {
        if !self.journal.is_empty() && self.connect.is_empty() {
            return Ok(None);
        }
        let connect = if self.connect.is_empty() {
            vec![format!("tcp/127.0.0.1:{}", mission_bus::DEFAULT_PORT)]
        } else {
            self.connect.clone()
        };
        let mut o = BusOptions {
            config_file: self.zenoh_config.clone(),
            connect,
            no_listen: true,
            keep_trying: false,
            ..BusOptions::default()
        };
        // A client of the runs already there (it also sees the runs that
        // joined the one it connects to); with nothing there yet, a peer
        // that keeps trying.
        match Net::open(&o) {
            Ok(n) => Ok(Some(n)),
            Err(BusError::Open { .. }) => {
                o.keep_trying = true;
                Net::open(&o).map(Some).map_err(|e| fail(e.to_string()))
            }
            Err(e) => Err(fail(e.to_string())),
        }
    }

    /// Serves the page until `--exit-after`.
    pub fn execute(&self) -> CliResult {
        let net = self.session()?;
        let token = match (&self.token, self.allow_remote) {
            (Some(t), _) => Some(t.clone()),
            (None, true) => Some(random_token().map_err(fail)?),
            (None, false) => None,
        };
        let mut opts = WebOptions {
            bind: self.http,
            allow_remote: self.allow_remote,
            token,
            control: self.control,
            journals: self.journal.clone(),
            net: net.clone(),
        };
        let server = match WebServer::start(opts.clone()) {
            Ok(s) => s,
            // The default port is taken (another monitor?): any free one.
            Err(WebError::Listen { .. }) if self.http.port() == 8080 => {
                opts.bind.set_port(0);
                WebServer::start(opts).map_err(|e| fail(e.to_string()))?
            }
            Err(e) => return Err(fail(e.to_string())),
        };
        println!("{}", server.url());
        let _ = std::io::stdout().flush();
        eprintln!(
            "mission web: serving {} ({}; control {})",
            server.url(),
            match &net {
                Some(n) => format!("following runs on {}", n.endpoints()),
                None => format!("{} journal(s)", self.journal.len()),
            },
            if self.control { "on" } else { "off" }
        );
        serve_until(self.exit_after);
        server.stop();
        if let Some(n) = net {
            n.close();
        }
        Ok(EXIT_OK)
    }
}
