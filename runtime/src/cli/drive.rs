//! Which robots a run drives, and on which session: the embedded
//! simulator (private when the run is given a network) or the robots on
//! the network, each checked to be the only one on its name before
//! anything runs.

use std::sync::Arc;
use std::time::Duration;

use mission_bus::{Bus as Net, BusError, BusOptions};

use super::error::CliError;
use super::options::{NetArgs, RunArgs, SimClock};
use crate::engine::clock::Clock;
use crate::engine::robots::{RobotError, RobotGuard, named_robots};
use crate::model::mission::Mission;
use crate::plugins::plugin::Registry;

/// The robots a run drives.
pub(super) struct Driven {
    /// The world of the embedded simulator, if one was started.
    pub world: Option<String>,
    /// The session the skills use.
    pub net: Net,
    /// The embedded simulator, served while this lives.
    pub server: Option<super::embedded::Embedded>,
    /// The guard that has checked every robot the mission names.
    pub guard: Arc<RobotGuard>,
}

fn fail(message: impl Into<String>) -> CliError {
    CliError::failed("mission", message)
}

/// Opens the run's session: the given endpoints, or the default port, or
/// (when that is taken by another run) a free loopback port, connected to
/// the run on the default port; true in that last case (the run joined
/// another's network).
pub(super) fn open_run_session(args: &NetArgs) -> Result<(Net, bool), String> {
    let mut o = BusOptions {
        config_file: args.zenoh_config.clone(),
        listen: args.listen.clone(),
        connect: args.connect.clone(),
        no_listen: false,
        keep_trying: false,
    };
    // Another run holds the default port: take a free one and say so.
    let defaults = args.listen.is_empty() && args.zenoh_config.is_none();
    let use_free_port = |o: &mut BusOptions| -> Result<(), String> {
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
        Err(BusError::Open { message, .. })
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

/// True when every endpoint in `listen` is on a loopback address (none
/// given: the shipped default, `tcp/127.0.0.1:7447`).
pub(super) fn loopback_only(listen: &[String]) -> bool {
    listen.iter().all(|e| {
        let addr = e.split_once('/').map_or(e.as_str(), |(_, a)| a);
        let addr = addr.split('#').next().unwrap_or(addr);
        let host = addr.rsplit_once(':').map_or(addr, |(h, _)| h);
        let host = host.trim_start_matches('[').trim_end_matches(']');
        host == "localhost" || host.parse::<std::net::IpAddr>().is_ok_and(|ip| ip.is_loopback())
    })
}

/// What network the run was given, as the operator wrote it.
fn given_network(n: &NetArgs) -> Option<String> {
    match (&n.zenoh_config, n.connect.is_empty()) {
        (Some(f), _) => Some(format!("--zenoh-config {}", f.display())),
        (None, false) => Some(format!("--connect {}", n.connect.join(" --connect "))),
        (None, true) => None,
    }
}

/// The robot(s) a run drives: the world of the embedded simulator, the
/// session its skills use, the server, and the guard that has checked
/// every robot the mission names.
///
/// The embedded simulator starts when the run is given no robot to drive
/// (no `--connect`, no `--zenoh-config`) and the mission names a
/// `simulator:`, or with `--sim`. On a run given a network (or listening
/// off loopback, or joined to another run), the simulator and the skills
/// get a private session connected to nothing: no one on the network can
/// reach the simulated robot, and the skills' commands reach nothing there.
/// A run given a network otherwise drives the robots it finds on it.
pub(super) fn choose_robots(
    mission: &Mission,
    reg: &Registry,
    net: &Net,
    joined: bool,
    args: &RunArgs<'_>,
) -> Result<Driven, CliError> {
    let n = &args.exec.net;
    let given = given_network(n);
    let world = match (args.sim, &given) {
        (Some(w), _) => Some(w.to_owned()),
        (None, None) => mission.simulator.clone(),
        (None, Some(_)) => None,
    };
    let private = world.is_some() && (given.is_some() || joined || !loopback_only(&n.listen));
    let robot_net = if private {
        Net::open(&BusOptions {
            no_listen: true,
            ..Default::default()
        })
        .map_err(|e| fail(e.to_string()))?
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
        Some(w) => Some(start_embedded(&robot_net, w, args.seed, args.sim_clock).map_err(fail)?),
        None => None,
    };
    if let (None, Some(g), Some(sim)) = (&world, &given, &mission.simulator)
        && !args.exec.quiet
    {
        eprintln!(
            "mission: this run was given a network ({g}): the mission's `simulator: {sim}` is not started; it drives the robots it finds there (--sim {sim} runs the simulator instead, privately)"
        );
    }
    let driven = Driven {
        world,
        guard: RobotGuard::new(robot_net.clone()),
        net: robot_net,
        server,
    };
    match verify_named(mission, reg, &driven, given.as_deref(), args) {
        Ok(()) => Ok(driven),
        Err(e) => {
            let Driven { net, server, .. } = driven;
            drop(server);
            if private {
                net.close();
            }
            Err(e)
        }
    }
}

/// Checks that each robot the mission names answers, alone on its name.
fn verify_named(
    mission: &Mission,
    reg: &Registry,
    d: &Driven,
    given: Option<&str>,
    args: &RunArgs<'_>,
) -> Result<(), CliError> {
    let wait = if d.world.is_some() {
        // The embedded world is up already; a name it does not serve is
        // not going to appear on a private session.
        args.exec.robot_wait.min(Duration::from_secs(2))
    } else {
        args.exec.robot_wait
    };
    for name in named_robots(mission, reg) {
        match d.guard.verify(&name, wait) {
            Ok(zid) => {
                if !args.exec.quiet && d.world.is_none() {
                    eprintln!(
                        "mission: drives robot `{name}` (zenoh id {zid}) on {}",
                        d.net.endpoints()
                    );
                }
            }
            Err(m @ RobotError::NoRobot { .. }) => {
                let what_to_do = match (&d.world, given) {
                    (Some(w), _) => format!("the embedded world `{w}` does not serve robot `{name}`"),
                    (None, Some(g)) => format!(
                        "this run was given a network ({g}) and found no such robot there: start the robot (or `sim serve WORLD` connected to it) first, or run without --connect/--zenoh-config to use the embedded simulator"
                    ),
                    (None, None) => "no simulator was started (the mission names no `simulator:`): give --sim WORLD, or --connect the robot".to_string(),
                };
                return Err(fail(format!("{m}; {what_to_do}; nothing was run")));
            }
            Err(m) => return Err(fail(format!("{m}; nothing was run"))),
        }
    }
    Ok(())
}

/// The mission's clock for a run driving `d`: the embedded world's robot's
/// when it runs in lockstep, else the first robot the mission names that
/// says it runs in lockstep (a `sim serve --clock lockstep` world), else
/// wall time.
pub(super) fn mission_clock(mission: &Mission, reg: &Registry, d: &Driven) -> Clock {
    let candidates: Vec<String> = match &d.server {
        Some(s) => vec![s.robot.clone()],
        None => named_robots(mission, reg),
    };
    for robot in candidates {
        match Clock::lockstep(&d.net, &robot) {
            Ok(c) => return c,
            Err(e) => tracing::debug!("mission clock: {e}"),
        }
    }
    Clock::wall()
}

fn start_embedded(net: &Net, world: &str, seed: u64, clock: SimClock) -> Result<super::embedded::Embedded, String> {
    let clock = match clock {
        SimClock::Lockstep => robot_interface::ClockMode::Lockstep,
        SimClock::Realtime => robot_interface::ClockMode::Realtime,
    };
    super::embedded::start(net, world, seed, clock)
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
