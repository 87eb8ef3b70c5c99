//! `mission router`: a zenoh router for a deployment.

use std::io::Write as _;
use std::path::PathBuf;
use std::time::Duration;

use mission_bus::{Bus as Net, BusOptions};

use super::error::EXIT_OK;
use super::error::{CliError, CliResult};

/// `mission router`'s arguments.
#[derive(Debug, clap::Args)]
pub struct RouterCmd {
    /// The router's zenoh JSON5 configuration (`mode: "router"`).
    #[arg(long, value_name = "FILE")]
    pub zenoh_config: PathBuf,
    /// Stop after this long (scripts, tests), e.g. 10min.
    #[arg(long, value_parser = humantime::parse_duration)]
    pub exit_after: Option<Duration>,
}

/// Serves until `exit_after`, or until the process is interrupted.
pub(super) fn serve_until(exit_after: Option<Duration>) {
    match exit_after {
        Some(d) => std::thread::sleep(d),
        None => loop {
            std::thread::park();
        },
    }
}

impl RouterCmd {
    /// A zenoh session in router mode, served until `--exit-after`.
    pub fn execute(&self) -> CliResult {
        let fail = |e: String| CliError::failed("mission router", e);
        let config = &self.zenoh_config;
        let loaded = mission_bus::load_config(config).map_err(|e| fail(e.to_string()))?;
        let mode = loaded.get_json("mode").unwrap_or_default();
        if mode.trim_matches('"') != "router" {
            return Err(fail(format!(
                "{}: `mode` is {mode}; a router's configuration says mode: \"router\"",
                config.display()
            )));
        }
        let o = BusOptions {
            config_file: Some(config.clone()),
            ..Default::default()
        };
        let net = Net::open(&o).map_err(|e| fail(e.to_string()))?;
        println!("mission router: zenoh router {} on {}", net.zid(), net.endpoints());
        let _ = std::io::stdout().flush();
        serve_until(self.exit_after);
        net.close();
        Ok(EXIT_OK)
    }
}
