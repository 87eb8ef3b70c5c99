//! `sim`: serve a simulated world over zenoh, like a robot.

use std::path::{Path, PathBuf};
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
        /// A built-in world (see `sim worlds`) or a scenario file.
        world: String,
        /// Endpoint to listen on (repeatable; default tcp/127.0.0.1:7448, or
        /// with --zenoh-config the file's own list: a robot that is a
        /// router's client listens nowhere else, so it is reached only
        /// through the router's authentication).
        #[arg(long)]
        listen: Vec<String>,
        /// Endpoint to connect to (repeatable), e.g. a router.
        #[arg(long)]
        connect: Vec<String>,
        /// A zenoh JSON5 configuration replacing the loopback-only default.
        #[arg(long)]
        zenoh_config: Option<PathBuf>,
        /// Name of the robot: its keys are robots/NAME/... (default: `base`
        /// for office worlds, `hand` for hand worlds, `arm` for rope worlds).
        #[arg(long)]
        robot: Option<String>,
        /// How simulated time advances.
        #[arg(long, value_enum, default_value_t = Clock::Lockstep)]
        clock: Clock,
        /// Seed of the world's initial jitter (and of a rope camera's noise).
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Exit by itself after this many seconds.
        #[arg(long)]
        max_seconds: Option<f64>,
    },
    /// List the built-in worlds.
    Worlds,
    /// Draw WORLD as SVG, with the robot's path from mission journals.
    Scene {
        /// A built-in world.
        world: String,
        /// A mission journal whose skill feedback carries `x`, `y`
        /// (repeatable; one path each).
        #[arg(long)]
        journal: Vec<PathBuf>,
        /// Output file.
        #[arg(short, long, default_value = "scene.svg")]
        out: PathBuf,
        /// Seed of the world's initial jitter.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Write COUNT generated NAMO offices (scenario files) into DIR: one or
    /// two doorways, two or three tables with random sizes, masses, poses,
    /// casters and wrist noise (`sim::offices`).
    Offices {
        /// How many.
        #[arg(long, default_value_t = 200)]
        count: usize,
        /// The family's seed: the same seed writes the same offices.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Where the files go (`office-NNN.yaml`).
        #[arg(long, default_value = "offices")]
        out: PathBuf,
        /// Also draw each office as `office-NNN.svg`.
        #[arg(long)]
        svg: bool,
    },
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
        Command::Offices { count, seed, out, svg } => offices(count, seed, &out, svg),
        Command::Worlds => {
            for (name, about) in sim::worlds::list() {
                println!("{name:<14} {about}");
            }
            Ok(())
        }
        Command::Scene {
            world,
            journal,
            out,
            seed,
        } => scene(&world, &journal, &out, seed),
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
            let spec = sim::worlds::build_any(&world, seed).map_err(anyhow::Error::msg)?;
            let bus = open_bus(listen, connect, zenoh_config)?;
            serve(&bus, (&world, spec), robot, clock, seed, max_seconds)
        }
    }
}

/// `sim offices`: writes `count` generated offices (and their pictures) into `out`.
fn offices(count: usize, seed: u64, out: &Path, svg: bool) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).map_err(|e| anyhow::anyhow!("{}: {e}", out.display()))?;
    for i in 0..count {
        let office = sim::offices::Office::generate(seed, i);
        let file = out.join(format!("{}.yaml", office.name));
        let text = office.to_yaml(seed);
        // Every generated office must load as a user's file would.
        let scenario = sim::scenario::parse(&file.to_string_lossy(), &text).map_err(anyhow::Error::msg)?;
        std::fs::write(&file, text).map_err(|e| anyhow::anyhow!("{}: {e}", file.display()))?;
        if svg {
            let pic = out.join(format!("{}.svg", office.name));
            std::fs::write(&pic, sim::render::scene_svg(&scenario.spec, &[]))
                .map_err(|e| anyhow::anyhow!("{}: {e}", pic.display()))?;
        }
    }
    println!("wrote {count} offices to {}", out.display());
    Ok(())
}

/// `sim scene`: draws `world` with one track per journal into `out`.
fn scene(world: &str, journal: &[PathBuf], out: &Path, seed: u64) -> anyhow::Result<()> {
    let spec = sim::worlds::build(world, seed).map_err(anyhow::Error::msg)?;
    let colours = ["#d62728", "#2ca02c", "#9467bd", "#ff7f0e"];
    let mut tracks = Vec::new();
    for (i, j) in journal.iter().enumerate() {
        tracks.push(sim::render::Track {
            label: j
                .file_name()
                .map(|f| f.to_string_lossy().into_owned())
                .unwrap_or_default(),
            points: journal_points(j, (spec.start.x, spec.start.y))?,
            colour: colours[i % colours.len()].to_string(),
        });
    }
    std::fs::write(out, sim::render::scene_svg(&spec, &tracks))
        .map_err(|e| anyhow::anyhow!("{}: {e}", out.display()))?;
    println!("wrote {}", out.display());
    Ok(())
}

/// The path of journal `j`: `start`, then the `x`, `y` of every skill
/// feedback.
fn journal_points(j: &Path, start: (f64, f64)) -> anyhow::Result<Vec<(f64, f64)>> {
    let text = std::fs::read_to_string(j).map_err(|e| anyhow::anyhow!("{}: {e}", j.display()))?;
    let mut points = vec![start];
    for (n, line) in text.lines().enumerate() {
        let e: serde_json::Value = serde_json::from_str(line)
            .map_err(|e| anyhow::anyhow!("{}:{}: not a journal line: {e}", j.display(), n + 1))?;
        if e["event"] == "skill_feedback"
            && let (Some(x), Some(y)) = (e["data"]["x"].as_f64(), e["data"]["y"].as_f64())
        {
            points.push((x, y));
        }
    }
    Ok(points)
}

/// The bus `sim serve` serves on: the listen endpoints given (the loopback
/// default when none and no configuration file), the connect ones.
fn open_bus(listen: Vec<String>, connect: Vec<String>, zenoh_config: Option<PathBuf>) -> anyhow::Result<Bus> {
    let listen = if listen.is_empty() && zenoh_config.is_none() {
        vec!["tcp/127.0.0.1:7448".to_string()]
    } else {
        listen
    };
    Ok(Bus::open(&BusOptions {
        config_file: zenoh_config,
        listen,
        connect,
        no_listen: false,
        keep_trying: false,
    })?)
}

/// `sim serve`: serves world `world` (built as `spec`) on `bus` until
/// Ctrl-C or `max_seconds`.
fn serve(
    bus: &Bus,
    (world, spec): (&str, sim::worlds::World),
    robot: Option<String>,
    clock: Clock,
    seed: u64,
    max_seconds: Option<f64>,
) -> anyhow::Result<()> {
    let robot = robot.unwrap_or_else(|| spec.robot().to_string());
    let clock = match clock {
        Clock::Lockstep => ClockMode::Lockstep,
        Clock::Realtime => ClockMode::Realtime,
    };
    let server = sim::worlds::serve(bus, spec, Some(&robot), clock, seed)?;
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
