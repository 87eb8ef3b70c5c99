//! `sim`: serve a simulated world over zenoh, like a robot.

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::mpsc;
use std::time::Duration;

use clap::{Parser, Subcommand, ValueEnum};
use mission_bus::{Bus, BusOptions};
use robot_interface::ClockMode;

#[derive(Parser)]
#[command(
    name = "sim",
    version,
    about = "Planar simulators served over zenoh as robot interface v1"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Clone, Copy, ValueEnum)]
enum Clock {
    /// Advance only when a client sends a step request (deterministic).
    Lockstep,
    /// Advance with the wall clock, one control period at a time.
    Realtime,
}

#[derive(Subcommand)]
enum Command {
    /// Serve WORLD until Ctrl-C (or --max-seconds).
    Serve {
        /// A built-in world (see `sim worlds`).
        world: String,
        /// Endpoint to listen on (repeatable).
        #[arg(long, default_value = "tcp/127.0.0.1:7448")]
        listen: Vec<String>,
        /// Endpoint to connect to (repeatable), e.g. a router.
        #[arg(long)]
        connect: Vec<String>,
        /// A zenoh JSON5 configuration replacing the loopback-only default.
        #[arg(long)]
        zenoh_config: Option<PathBuf>,
        /// Name of the robot: its keys are robots/NAME/...
        #[arg(long, default_value = "base")]
        robot: String,
        /// How simulated time advances.
        #[arg(long, value_enum, default_value_t = Clock::Lockstep)]
        clock: Clock,
        /// Seed of the world's initial jitter.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Exit by itself after this many seconds.
        #[arg(long)]
        max_seconds: Option<f64>,
    },
    /// List the built-in worlds.
    Worlds,
}

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env().unwrap_or_else(|_| "warn,zenoh=error".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    match run(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("sim: error: {e:#}");
            ExitCode::from(2)
        }
    }
}

fn run(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Worlds => {
            for (name, about) in sim::worlds::WORLDS {
                println!("{name:<10} {about}");
            }
            Ok(())
        }
        Command::Serve {
            world,
            listen,
            connect,
            zenoh_config,
            robot,
            clock,
            seed,
            max_seconds,
        } => {
            let spec = sim::worlds::build(&world, seed).map_err(anyhow::Error::msg)?;
            let bus = Bus::open(&BusOptions {
                config_file: zenoh_config,
                listen,
                connect,
                no_listen: false,
            })?;
            let clock = match clock {
                Clock::Lockstep => ClockMode::Lockstep,
                Clock::Realtime => ClockMode::Realtime,
            };
            let server = sim::Server::start(&bus, sim::Sim::new(spec), &robot, clock)?;
            let (tx, rx) = mpsc::channel();
            ctrlc::set_handler(move || {
                let _ = tx.send(());
            })?;
            println!(
                "sim: serving world `{world}` as robot `{robot}` ({} clock) on {}",
                match clock {
                    ClockMode::Lockstep => "lockstep",
                    ClockMode::Realtime => "real-time",
                },
                bus.endpoints()
            );
            let limit = max_seconds.map_or(Duration::MAX, |s| Duration::from_secs_f64(s.max(0.0)));
            let _ = rx.recv_timeout(limit);
            let bad = server.bad_messages();
            drop(server);
            bus.close();
            if bad > 0 {
                eprintln!("sim: {bad} message(s) did not parse");
            }
            Ok(())
        }
    }
}
