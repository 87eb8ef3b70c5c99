//! The router deployment of docs/deployment.md, run for real with separate
//! processes on loopback: `mission router` with `docs/deploy/router.json5`
//! (user/password authentication and access control), and `sim serve`, a
//! `mission run`, a monitor and an operator connecting as clients with
//! `docs/deploy/client.json5` and their own credentials.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use mission_e2e::{Proc, free_port, journal_json as journal, mission_cmd, root, sim_bin, wait_exit, wait_for};

struct Deployment {
    dir: tempfile::TempDir,
    port: u16,
}

impl Deployment {
    /// The shipped files, on `port`, with a users file of our own.
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let port = free_port();
        let users = dir.path().join("users.txt");
        std::fs::write(
            &users,
            "runtime:runtime-pw\nrobot:robot-pw\nalice:alice-pw\nmonitor:monitor-pw\n",
        )
        .unwrap();
        let router = std::fs::read_to_string(root().join("docs/deploy/router.json5")).unwrap();
        let router = router
            .replace("tcp/127.0.0.1:7447", &format!("tcp/127.0.0.1:{port}"))
            .replace("/etc/zenoh/users.txt", &users.display().to_string());
        std::fs::write(dir.path().join("router.json5"), router).unwrap();
        Self { dir, port }
    }

    /// A client configuration for `user` with `password`.
    fn client(&self, user: &str, password: &str) -> PathBuf {
        self.client_via(user, password, self.port)
    }

    /// A client configuration for `user` with `password` that connects to
    /// `port` (a fault proxy in front of the router).
    fn client_via(&self, user: &str, password: &str, port: u16) -> PathBuf {
        let text = std::fs::read_to_string(root().join("docs/deploy/client.json5")).unwrap();
        let text = text
            .replace("tcp/127.0.0.1:7447", &format!("tcp/127.0.0.1:{port}"))
            .replace(
                r#"user: "monitor", password: "CHANGE-ME""#,
                &format!(r#"user: "{user}", password: "{password}""#),
            );
        assert!(
            text.contains(password),
            "the client template names its user and password"
        );
        let path = self.dir.path().join(format!("{user}-{password}-{port}.json5"));
        std::fs::write(&path, text).unwrap();
        path
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }
}

fn first_line(child: &mut std::process::Child) -> String {
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    line
}

fn control(config: &Path, cmd: &str, extra: &[&str]) -> (i32, String) {
    let out = mission_cmd()
        .args(["control", "routed", cmd, "--zenoh-config"])
        .arg(config)
        .args(extra)
        .output()
        .unwrap();
    mission_e2e::code_and_text(&out)
}

#[test]
fn a_run_through_the_authenticated_router_is_watched_controlled_as_allowed_and_loses_a_frozen_robot() {
    let d = Deployment::new();
    let _router = start_router(&d);

    // A wrong password is refused, and said so.
    let wrong = d.client("monitor", "not-the-password");
    let out = mission_cmd()
        .args(["ls", "--zenoh-config"])
        .arg(&wrong)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("refused user `monitor`"), "{err}");

    let (sim, _) = serve_room(&d, "120");

    let j = d.path("run.jsonl");
    let mut run = Proc(
        mission_cmd()
            .args([
                "run",
                "tests/missions/remote-circle.yaml",
                "-q",
                "--run-id",
                "routed",
                "--link-grace",
                "1s",
            ])
            .arg("--zenoh-config")
            .arg(d.client("runtime", "runtime-pw"))
            .arg("--journal")
            .arg(&j)
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let rec = d.path("monitor.jsonl");
    let mut monitor = monitor_run(&d, "routed", &rec, Stdio::null());
    wait_for("the run to drive", Duration::from_secs(30), || {
        journal(&j).iter().any(|e| e["event"] == "skill_feedback")
    });

    // The operator's commands pass on her own key only; the monitor's none.
    let alice = d.client("alice", "alice-pw");
    let (code, out) = control(&alice, "pause", &[]);
    assert_eq!(code, 0, "{out}");
    let (code, out) = control(&alice, "resume", &["--as", "bob"]);
    assert_eq!(code, 2, "alice may not speak as bob: {out}");
    assert!(out.contains("access control may deny"), "{out}");
    let (code, out) = control(&d.client("monitor", "monitor-pw"), "abort", &[]);
    assert_eq!(code, 2, "a monitor may not control: {out}");
    let (code, out) = control(&alice, "resume", &[]);
    assert_eq!(code, 0, "{out}");
    let cmds: Vec<(String, String)> = journal(&j)
        .iter()
        .filter(|e| e["event"] == "command")
        .map(|e| {
            (
                e["message"].as_str().unwrap().into(),
                e["from"].as_str().unwrap().into(),
            )
        })
        .collect();
    assert_eq!(
        cmds,
        [("pause".into(), "alice".into()), ("resume".into(), "alice".into())],
        "only alice's commands arrived, journaled as hers"
    );

    // A frozen robot (its process stopped, its socket open) is dropped by the
    // router after its 2 s lease, and the run's 1 s link grace passes: the
    // skill ends link_lost.
    std::thread::sleep(Duration::from_millis(500));
    let stopped = Command::new("kill")
        .args(["-STOP", &sim.0.id().to_string()])
        .status()
        .unwrap();
    assert!(stopped.success());
    // Within the lease (2 s) and the grace (1 s), and a margin.
    link_lost_after(&j, Instant::now(), Duration::from_secs(5));
    assert_eq!(wait_exit(&mut run, Duration::from_secs(10)), 1);
    assert_eq!(journal(&j).last().unwrap()["outcome"], "robot_lost");

    // The monitor, through the router, saw every event as journaled.
    assert_eq!(wait_exit(&mut monitor, Duration::from_secs(10)), 0);
    assert_record_is_the_journal(&rec, &journal(&j), "");
    drop(sim);
}

/// A `sim serve room --clock realtime` client of the router, as
/// docs/deployment.md starts it; its first line.
fn serve_room(d: &Deployment, seconds: &str) -> (Proc, String) {
    serve(d, "room", "realtime", seconds)
}

/// A `sim serve WORLD --clock CLOCK` client of the router for at most
/// `seconds`; its first line.
fn serve(d: &Deployment, world: &str, clock: &str, seconds: &str) -> (Proc, String) {
    let mut sim = Command::new(sim_bin())
        .args([
            "serve",
            world,
            "--clock",
            clock,
            "--max-seconds",
            seconds,
            "--zenoh-config",
        ])
        .arg(d.client("robot", "robot-pw"))
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let line = first_line(&mut sim);
    assert!(line.contains("serving"), "{line}");
    (Proc(sim), line)
}

fn start_router(d: &Deployment) -> Proc {
    let mut router = mission_cmd()
        .args(["router", "--exit-after", "120s", "--zenoh-config"])
        .arg(d.path("router.json5"))
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let line = first_line(&mut router);
    assert!(
        line.contains("zenoh router") && line.contains(&d.port.to_string()),
        "{line}"
    );
    Proc(router)
}

/// An observer on the deployment's network (as user `robot`, who may read
/// `robots/`), separate from every process under test.
fn observer(d: &Deployment) -> mission_bus::Bus {
    mission_bus::Bus::open(&mission_bus::BusOptions {
        config_file: Some(d.client("robot", "robot-pw")),
        ..Default::default()
    })
    .unwrap()
}

/// The zenoh ids that answer `robots/base/info` now.
fn answering(obs: &mission_bus::Bus) -> Vec<String> {
    let mut ids: Vec<String> = obs
        .query("robots/base/info", None, Duration::from_secs(1))
        .unwrap()
        .into_iter()
        .map(|r| r.from.expect("zenoh names the replier"))
        .collect();
    ids.sort();
    ids.dedup();
    ids
}

/// Waits until `n` robots answer `robots/base/info`: a served robot's
/// queryable reaches the router a moment after it prints that it serves.
fn answering_n(obs: &mission_bus::Bus, n: usize) -> Vec<String> {
    let mut ids = Vec::new();
    wait_for(
        &format!("{n} robot(s) `base` to answer"),
        Duration::from_secs(5),
        || {
            ids = answering(obs);
            ids.len() == n
        },
    );
    ids
}

fn run_room(d: &Deployment, id: &str, journal: &Path, extra: &[&str]) -> Proc {
    run_via(d, "missions/room.yaml", d.port, id, journal, extra)
}

/// `mission run MISSION` as user `runtime`, connecting to `port` (the
/// router's, or a fault proxy's in front of it).
fn run_via(d: &Deployment, mission: &str, port: u16, id: &str, journal: &Path, extra: &[&str]) -> Proc {
    Proc(
        mission_cmd()
            .args(["run", mission, "-q", "--run-id", id, "--zenoh-config"])
            .arg(d.client_via("runtime", "runtime-pw", port))
            .arg("--journal")
            .arg(journal)
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap(),
    )
}

/// `mission monitor ID` as user `monitor`, recording to `rec`.
fn monitor_run(d: &Deployment, id: &str, rec: &Path, stdout: Stdio) -> Proc {
    Proc(
        mission_cmd()
            .args(["monitor", id, "--wait", "30s", "--zenoh-config"])
            .arg(d.client("monitor", "monitor-pw"))
            .arg("--record")
            .arg(rec)
            .stdout(stdout)
            .spawn()
            .unwrap(),
    )
}

/// Waits for the journal's `link_lost` and says how long after `since`
/// it came; panics past `within`.
fn link_lost_after(j: &Path, since: Instant, within: Duration) -> Duration {
    wait_for("link_lost", within + Duration::from_secs(4), || {
        journal(j)
            .iter()
            .any(|e| e["event"] == "state_exited" && e["outcome"] == "link_lost")
    });
    let took = since.elapsed();
    eprintln!("link_lost {took:?} after the fault");
    assert!(
        took < within,
        "link_lost {took:?} after the fault, not within {within:?}"
    );
    took
}

/// The monitor's record is the journal, event for event.
fn assert_record_is_the_journal(rec: &Path, all: &[serde_json::Value], out: &str) {
    let seen = journal(rec);
    assert_eq!(seen.len(), all.len(), "the monitor missed events: {out}");
    if let Some((a, b)) = seen.iter().zip(all).find(|(a, b)| a != b) {
        panic!("the monitor's events differ from the journal: {a}\n vs the journal's {b}");
    }
}

fn stderr_of(p: &mut Proc) -> String {
    let mut s = String::new();
    std::io::Read::read_to_string(p.0.stderr.as_mut().unwrap(), &mut s).unwrap();
    s
}

#[test]
fn the_readme_deployment_drives_the_served_robot_and_puts_no_robot_of_its_own_on_the_network() {
    // missions/room.yaml names `simulator: room`; given only
    // --zenoh-config, the run must drive the robot served through the
    // router, not an embedded world of its own on the same network.
    let d = Deployment::new();
    let _router = start_router(&d);
    let (_sim, line) = serve_room(&d, "120");
    assert!(
        line.contains("listen []"),
        "a robot that is the router's client listens nowhere else: {line}"
    );
    let obs = observer(&d);
    let served = answering_n(&obs, 1);
    assert_eq!(served.len(), 1, "{served:?}");
    let states = obs.subscribe("robots/base/state", 4096).unwrap();
    let j = d.path("room.jsonl");
    let t0 = Instant::now();
    let mut run = run_room(&d, "room-routed", &j, &[]);
    wait_for("the run to drive", Duration::from_secs(30), || {
        journal(&j).iter().any(|e| e["event"] == "skill_feedback")
    });
    // While the run drives, everything under robots/ on the network is
    // answered by the served robot alone.
    let replies = obs.query("robots/**", None, Duration::from_secs(1)).unwrap();
    assert!(!replies.is_empty());
    for r in &replies {
        assert_eq!(
            r.from.as_ref(),
            Some(&served[0]),
            "{} answered by another process",
            r.key
        );
    }
    assert_eq!(answering(&obs), served, "one robot `base` on the network");
    assert_eq!(
        wait_exit(&mut run, Duration::from_secs(60)),
        0,
        "{}",
        stderr_of(&mut run)
    );
    let took = t0.elapsed();
    // The served robot moved: east to the box and back.
    let mut max_x = f64::MIN;
    while let Some(s) = states.try_recv() {
        let st: robot_interface::RobotState = serde_json::from_slice(&s.payload).unwrap();
        max_x = max_x.max(st.pose.x);
    }
    assert!(max_x > 1.0, "the served robot went east only to x = {max_x}");
    // Its real time: the mission needs about 11 s of robot time.
    assert!(
        took > Duration::from_secs(8),
        "the run took {took:?}: not the real-time robot"
    );
    let ev = journal(&j);
    let drives = &ev[0]["data"]["drives"];
    assert_eq!(drives["source"], "network", "{drives}");
    assert_eq!(drives["robots"]["base"], served[0].as_str(), "{drives}");
    assert!(ev[0]["data"].get("world").is_none(), "no world was started");
    assert_eq!(ev.last().unwrap()["outcome"], "done");
}

#[test]
fn a_second_robot_on_the_name_is_refused_before_a_run_and_stops_a_run_it_joins() {
    let d = Deployment::new();
    let _router = start_router(&d);
    let (_first, _) = serve_room(&d, "120");
    let obs = observer(&d);
    let first = answering_n(&obs, 1);
    let twists = obs.subscribe("robots/base/cmd/twist", 65_536).unwrap();

    // A second `base` joins while a run drives the first.
    let j = d.path("joined.jsonl");
    let mut run = run_room(&d, "room-joined", &j, &[]);
    wait_for("the run to drive", Duration::from_secs(30), || {
        journal(&j).iter().any(|e| e["event"] == "skill_feedback")
    });
    let (_second, _) = serve_room(&d, "120");
    let both = answering_n(&obs, 2);
    let second = both.iter().find(|z| !first.contains(z)).unwrap().clone();
    wait_for("the run to report the second robot", Duration::from_secs(5), || {
        journal(&j)
            .iter()
            .any(|e| e["event"] == "robot" && e["data"]["refused"] == true)
    });
    let ev = journal(&j);
    let report = ev
        .iter()
        .find(|e| e["event"] == "robot" && e["data"]["refused"] == true)
        .unwrap();
    let msg = report["message"].as_str().unwrap();
    assert!(
        msg.contains(&first[0]) && msg.contains(&second) && msg.contains("the one this run drove"),
        "{msg}"
    );
    assert_eq!(report["level"], "error");
    assert_eq!(wait_exit(&mut run, Duration::from_secs(10)), 1);
    let err = stderr_of(&mut run);
    assert!(err.contains("2 robots answer as `base`"), "{err}");
    let ev = journal(&j);
    let exited = ev.iter().rev().find(|e| e["event"] == "state_exited").unwrap();
    assert!(
        exited["message"]
            .as_str()
            .unwrap_or("")
            .contains("robots answer as `base`"),
        "the state says why it failed: {exited}"
    );
    // Once reported, no command reaches the name.
    while twists.try_recv().is_some() {}
    std::thread::sleep(Duration::from_millis(500));
    assert!(twists.try_recv().is_none(), "a twist went out after the refusal");

    // With both up, a new run is refused before it sends anything, both named.
    let t0 = Instant::now();
    let mut refused = run_room(&d, "room-refused", &d.path("refused.jsonl"), &[]);
    assert_eq!(wait_exit(&mut refused, Duration::from_secs(10)), 2);
    let err = stderr_of(&mut refused);
    assert!(
        err.contains("2 robots answer as `base`") && err.contains(&first[0]) && err.contains(&second),
        "{err}"
    );
    assert!(err.contains("nothing was run"), "{err}");
    assert!(t0.elapsed() < Duration::from_secs(5), "refused in {:?}", t0.elapsed());
    assert!(twists.try_recv().is_none(), "the refused run sent a twist");
}

#[test]
fn a_run_given_the_network_keeps_its_embedded_simulator_private() {
    // --sim with --zenoh-config: the run drives its own world, which no
    // one on the deployment's network can reach; its telemetry is there.
    let d = Deployment::new();
    let _router = start_router(&d);
    let obs = observer(&d);
    let j = d.path("private.jsonl");
    let run = run_room(&d, "room-private", &j, &["--sim", "room", "--sim-clock", "realtime"]);
    wait_for("the run to drive", Duration::from_secs(30), || {
        journal(&j).iter().any(|e| e["event"] == "skill_feedback")
    });
    assert!(answering(&obs).is_empty(), "the embedded robot answers on the network");
    assert!(
        obs.query("robots/**", None, Duration::from_millis(500))
            .unwrap()
            .is_empty(),
        "something under robots/ answers on the network"
    );
    let tw = obs.subscribe("robots/base/cmd/twist", 1024).unwrap();
    std::thread::sleep(Duration::from_millis(500));
    assert!(tw.try_recv().is_none(), "the run's twists reach the network");
    assert_eq!(
        mission_bus::Bus::alive(&obs, "missions/room-private/alive", Duration::from_secs(1))
            .unwrap()
            .len(),
        1,
        "the run itself is on the network"
    );
    let ev = journal(&j);
    assert_eq!(ev[0]["data"]["drives"]["source"], "embedded");
    assert_eq!(ev[0]["data"]["drives"]["world"], "room");
    drop(run);
}

/// Runs `mission` (driving `world` served with `clock`) through the
/// router, kills the router once the run has driven a while and starts it
/// again 1.5 s later: the run rides the gap out (its link grace, 5 s by
/// default) and ends `outcome`, and the monitor, which waited for the run
/// to come back, fills what it missed from the run's history: its record
/// equals the journal.
fn ride_out_a_router_restart(mission: &str, world: &str, clock: &str, outcome: &str) {
    let d = Deployment::new();
    let mut router = start_router(&d);
    let (sim, _) = serve(&d, world, clock, "90");
    let id = format!("restart-{world}");
    let j = d.path("restart.jsonl");
    let mut run = run_via(&d, mission, d.port, &id, &j, &[]);
    let rec = d.path("restart-monitor.jsonl");
    let mut monitor = monitor_run(&d, &id, &rec, Stdio::piped());
    wait_for("the run to drive", Duration::from_secs(30), || {
        journal(&j).iter().filter(|e| e["event"] == "skill_feedback").count() >= 3
    });
    router.0.kill().unwrap();
    router.0.wait().unwrap();
    std::thread::sleep(Duration::from_millis(1500));
    let _router = start_router(&d);
    let code = wait_exit(&mut run, Duration::from_secs(60));
    let all = journal(&j);
    assert_eq!(code, 0, "{}{:?}", stderr_of(&mut run), all.last());
    assert_eq!(all.last().unwrap()["outcome"], outcome, "the run reached its goal");
    let said = |text: &str| {
        all.iter()
            .any(|e| e["event"] == "skill_log" && e["message"].as_str().is_some_and(|m| m.contains(text)))
    };
    assert!(
        said("link to robot `base` is down"),
        "the trace says the link went down"
    );
    assert!(said("link to robot `base` is back after"), "and that it came back");
    assert_eq!(wait_exit(&mut monitor, Duration::from_secs(20)), 0);
    let mut out = String::new();
    std::io::Read::read_to_string(monitor.0.stdout.as_mut().unwrap(), &mut out).unwrap();
    assert!(out.contains("link down"), "{out}");
    assert!(out.contains("filling what was missed from its history"), "{out}");
    assert_record_is_the_journal(&rec, &all, &out);
    drop(sim);
}

/// A real-time `missions/room.yaml` run (its robot publishing states).
#[test]
fn a_router_restart_mid_run_is_ridden_out_by_the_run_and_the_monitor() {
    ride_out_a_router_restart("missions/room.yaml", "room", "realtime", "done");
}

/// `missions/namo.yaml` on a lockstep robot: a step asked while the
/// router is gone is asked again once the robot is back.
#[test]
fn namo_rides_out_a_router_restart_on_a_lockstep_robot() {
    ride_out_a_router_restart("missions/namo.yaml", "namo-exp1", "lockstep", "reached");
}

/// With 50 ms added each way between the run and the router, and the
/// link stalled for 1 s (shorter than the 2 s lease) mid-drive, the run
/// still drives the robot to its goal and back.
#[test]
fn a_slow_link_and_a_short_stall_are_ridden_through() {
    let d = Deployment::new();
    let _router = start_router(&d);
    let (sim, _) = serve_room(&d, "60");
    let proxy = mission_e2e::proxy::FaultProxy::start(d.port, Duration::from_secs(90));
    proxy.set_delay(Duration::from_millis(50));
    let j = d.path("slow.jsonl");
    let mut run = run_via(&d, "missions/room.yaml", proxy.port(), "slow", &j, &[]);
    wait_for("the run to drive", Duration::from_secs(30), || {
        journal(&j).iter().filter(|e| e["event"] == "skill_feedback").count() >= 2
    });
    proxy.stall(true);
    std::thread::sleep(Duration::from_secs(1));
    proxy.stall(false);
    assert_eq!(
        wait_exit(&mut run, Duration::from_secs(60)),
        0,
        "{}",
        stderr_of(&mut run)
    );
    let all = journal(&j);
    assert_eq!(all.last().unwrap()["outcome"], "done", "the run reached its goal");
    drop(sim);
}

/// The link stalled for good (the sockets open, nothing passing): the
/// router's lease (2 s) ends the run's session, the robot's token goes, and
/// past the run's link grace (1 s here) the skill ends `link_lost`.
#[test]
fn a_stall_past_the_grace_ends_the_skill_link_lost_within_grace_and_lease() {
    let d = Deployment::new();
    let _router = start_router(&d);
    let (sim, _) = serve_room(&d, "60");
    let proxy = mission_e2e::proxy::FaultProxy::start(d.port, Duration::from_secs(60));
    let j = d.path("stall.jsonl");
    let mut run = run_via(
        &d,
        "missions/room.yaml",
        proxy.port(),
        "stall",
        &j,
        &["--link-grace", "1s"],
    );
    wait_for("the run to drive", Duration::from_secs(30), || {
        journal(&j).iter().any(|e| e["event"] == "skill_feedback")
    });
    proxy.stall(true);
    // The lease (2 s), then the grace (1 s), and a margin.
    link_lost_after(&j, Instant::now(), Duration::from_millis(4500));
    assert_eq!(wait_exit(&mut run, Duration::from_secs(15)), 1);
    assert_eq!(journal(&j).last().unwrap()["outcome"], "robot_lost");
    drop(sim);
}
