//! Remote operation over zenoh with real OS processes on loopback: a `sim
//! serve` process, a `mission run --connect` process, monitors and control
//! commands from other processes.

use std::io::{BufRead, BufReader};
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use mission_bus::{Bus, BusOptions};
use mission_e2e::{Proc, free_port, journal_json as journal, mission_cmd, root, wait_exit, wait_for};
use robot_interface::{self as ri, RobotState};

fn sim(port: u16, clock: &str) -> Proc {
    mission_e2e::serve_room(port, clock, 120)
}

fn run(mission: &str, sim_port: u16, listen: u16, run_id: &str, journal: &Path, extra: &[&str]) -> Proc {
    let c = mission_cmd()
        .current_dir(root())
        .args(["run", mission, "-q", "--run-id", run_id])
        .args(["--connect", &format!("tcp/127.0.0.1:{sim_port}")])
        .args(["--listen", &format!("tcp/127.0.0.1:{listen}")])
        .arg("--journal")
        .arg(journal)
        .args(extra)
        .stdout(Stdio::null())
        .spawn()
        .expect("mission starts");
    Proc(c)
}

/// Watches the robot's state topic from the test process.
struct Watch {
    bus: Bus,
    sub: mission_bus::Subscription,
}

impl Watch {
    fn new(sim_port: u16) -> Self {
        let bus = Bus::open(&BusOptions::connect_to(format!("tcp/127.0.0.1:{sim_port}"))).unwrap();
        let sub = bus.subscribe(&ri::key("base", ri::STATE), 1024).unwrap();
        Self { bus, sub }
    }

    /// The latest state, waiting for a fresh one.
    fn latest(&self) -> RobotState {
        let mut last = None;
        while let Some(s) = self.sub.try_recv() {
            last = Some(s);
        }
        let s = last
            .or_else(|| self.sub.recv_timeout(Duration::from_secs(2)))
            .expect("robot state");
        serde_json::from_slice(&s.payload).unwrap()
    }
}

fn control(listen: u16, run: &str, cmd: &str) -> (i32, String) {
    control_with(listen, run, cmd, &[])
}

fn control_with(listen: u16, run: &str, cmd: &str, extra: &[&str]) -> (i32, String) {
    let out = mission_cmd()
        .args(["control", run, cmd, "--connect", &format!("tcp/127.0.0.1:{listen}")])
        .args(extra)
        .output()
        .unwrap();
    mission_e2e::code_and_text(&out)
}

#[test]
fn three_processes_monitor_receives_every_event_in_order() {
    let dir = tempfile::tempdir().unwrap();
    let (sp, lp) = (free_port(), free_port());
    let _sim = sim(sp, "lockstep");
    let j = dir.path().join("run.jsonl");
    let rec = dir.path().join("monitor.jsonl");
    let mut m = run("missions/room.yaml", sp, lp, "room-e2e", &j, &["--linger", "5s"]);
    let mon = mission_cmd()
        .args([
            "monitor",
            "room-e2e",
            "--quiet",
            "--connect",
            &format!("tcp/127.0.0.1:{lp}"),
        ])
        .arg("--record")
        .arg(&rec)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&mon.stdout);
    assert_eq!(
        mon.status.code(),
        Some(0),
        "monitor: {text}{}",
        String::from_utf8_lossy(&mon.stderr)
    );
    assert_eq!(
        wait_exit(&mut m, Duration::from_secs(30)),
        0,
        "the room mission should succeed"
    );
    let journal = journal(&j);
    let recorded: Vec<serde_json::Value> = std::fs::read_to_string(&rec)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert!(journal.len() > 10, "journal too short: {}", journal.len());
    for (i, e) in recorded.iter().enumerate() {
        assert_eq!(e["seq"], i as u64, "monitor events out of order at {i}");
    }
    assert_eq!(
        recorded, journal,
        "the monitor's record must equal the journal, event for event"
    );
    assert!(text.contains("outcome done"), "{text}");
}

#[test]
fn pause_resume_estop_and_abort_from_another_process() {
    let dir = tempfile::tempdir().unwrap();
    let (sp, lp) = (free_port(), free_port());
    let _sim = sim(sp, "realtime");
    let watch = Watch::new(sp);
    let j = dir.path().join("a.jsonl");
    let mut m = run("tests/missions/remote-circle.yaml", sp, lp, "circle-a", &j, &[]);
    wait_for("the robot to move", Duration::from_secs(20), || {
        watch.latest().twist.v > 0.2
    });

    // Errors: no such run, bad command.
    let (code, out) = control(lp, "no-such-run", "pause");
    assert_eq!(code, 2, "{out}");
    assert!(
        out.contains("no run `no-such-run` answered") && out.contains("circle-a"),
        "{out}"
    );
    let (code, out) = control(lp, "circle-a", "jump");
    assert_eq!(code, 2, "{out}");
    assert!(out.contains("unknown command `jump`"), "{out}");

    let ls = mission_cmd()
        .args(["ls", "--connect", &format!("tcp/127.0.0.1:{lp}")])
        .output()
        .unwrap();
    let ls = String::from_utf8_lossy(&ls.stdout);
    assert!(ls.contains("circle-a  mission circle  running"), "{ls}");

    let (code, out) = control_with(lp, "circle-a", "pause", &["--as", "alice"]);
    assert_eq!(code, 0, "{out}");
    wait_for("the robot to stop while paused", Duration::from_secs(3), || {
        watch.latest().twist.v.abs() < 0.01
    });
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        watch.latest().twist.v.abs() < 0.01,
        "the robot must stay still while paused"
    );
    let (code, out) = control(lp, "circle-a", "resume");
    assert_eq!(code, 0, "{out}");
    wait_for("the robot to move again", Duration::from_secs(3), || {
        watch.latest().twist.v > 0.2
    });

    let (code, out) = control(lp, "circle-a", "estop");
    assert_eq!(code, 0, "{out}");
    // One control period is 20 ms; allow for the message crossing processes.
    let t0 = Instant::now();
    wait_for("the e-stop to stop the robot", Duration::from_secs(1), || {
        let s = watch.latest();
        s.estopped && s.twist.v.abs() < 1e-3
    });
    assert!(t0.elapsed() < Duration::from_millis(500));
    assert_eq!(wait_exit(&mut m, Duration::from_secs(10)), 1);
    let ev = journal(&j);
    let cmds: Vec<&str> = ev
        .iter()
        .filter(|e| e["event"] == "command")
        .filter_map(|e| e["message"].as_str())
        .collect();
    assert_eq!(cmds, ["pause", "resume", "estop"]);
    // The sender is the user the key names (`control/alice`, or the bare
    // key: anonymous); what the request says is kept apart as a claim.
    let senders: Vec<&str> = ev
        .iter()
        .filter(|e| e["event"] == "command")
        .filter_map(|e| e["from"].as_str())
        .collect();
    assert_eq!(senders, ["alice", "anonymous", "anonymous"]);
    for e in ev.iter().filter(|e| e["event"] == "command") {
        let claimed = e["claimed"].as_str().unwrap_or("");
        assert!(
            claimed.len() >= 16 && claimed.chars().all(|c| c.is_ascii_hexdigit()),
            "the claim is the sender's zenoh id: {claimed}"
        );
    }
    assert!(ev.iter().any(|e| e["event"] == "paused") && ev.iter().any(|e| e["event"] == "resumed"));
    assert_eq!(ev.last().unwrap()["outcome"], "estopped");

    // A second run on the same simulator, aborted.
    let j2 = dir.path().join("b.jsonl");
    let mut m2 = run("tests/missions/remote-circle.yaml", sp, lp, "circle-b", &j2, &[]);
    wait_for(
        "the robot to move (2nd run, after the e-stop hold)",
        Duration::from_secs(20),
        || watch.latest().twist.v > 0.2,
    );
    let (code, out) = control(lp, "circle-b", "abort");
    assert_eq!(code, 0, "{out}");
    assert_eq!(wait_exit(&mut m2, Duration::from_secs(10)), 1);
    wait_for("the robot to stop after the abort", Duration::from_secs(2), || {
        watch.latest().twist.v.abs() < 0.01
    });
    assert_eq!(journal(&j2).last().unwrap()["outcome"], "aborted");
}

#[test]
fn killing_the_simulator_mid_skill_gives_link_lost_within_3_s() {
    let dir = tempfile::tempdir().unwrap();
    let (sp, lp) = (free_port(), free_port());
    let mut simp = sim(sp, "realtime");
    let watch = Watch::new(sp);
    let j = dir.path().join("k.jsonl");
    // A killed robot is a link that went down: the skill holds for the
    // run's link grace (1 s here), then ends link_lost.
    let mut m = run(
        "tests/missions/remote-circle.yaml",
        sp,
        lp,
        "circle-k",
        &j,
        &["--link-grace", "1s"],
    );
    wait_for("the robot to move", Duration::from_secs(20), || {
        watch.latest().twist.v > 0.2
    });
    simp.0.kill().unwrap();
    let killed = Instant::now();
    let _ = simp.0.wait();
    wait_for("link_lost in the journal", Duration::from_secs(5), || {
        journal(&j)
            .iter()
            .any(|e| e["event"] == "state_exited" && e["outcome"] == "link_lost")
    });
    let took = killed.elapsed();
    assert!(took < Duration::from_secs(3), "link_lost took {took:?}");
    assert_eq!(wait_exit(&mut m, Duration::from_secs(10)), 1);
    let ev = journal(&j);
    assert_eq!(
        ev.last().unwrap()["outcome"],
        "robot_lost",
        "the mission follows the link_lost transition"
    );

    // The robot comes back: a new run works without restarting anything else.
    let _sim2 = sim(sp, "lockstep");
    let j2 = dir.path().join("k2.jsonl");
    let mut m2 = run("missions/room.yaml", sp, lp, "room-after", &j2, &[]);
    assert_eq!(wait_exit(&mut m2, Duration::from_secs(30)), 0);
}

#[test]
fn a_slow_monitor_loses_its_queue_resynchronises_and_never_slows_the_run() {
    let dir = tempfile::tempdir().unwrap();
    // A pause first, so the monitor is attached when the burst comes.
    let mut y = String::from(
        "version: 1\nname: burst\noutcomes: [ok]\nsuccess: [ok]\ninitial: wait\nstates:\n  wait: {skill: Sleep, params: {seconds: 1.5}, transitions: {done: s0}}\n",
    );
    const N: usize = 400;
    for i in 0..N {
        let next = if i + 1 == N {
            "ok".to_string()
        } else {
            format!("s{}", i + 1)
        };
        y.push_str(&format!("  s{i}: {{skill: Noop, transitions: {{done: {next}}}}}\n"));
    }
    let file = dir.path().join("burst.yaml");
    std::fs::write(&file, y).unwrap();
    let lp = free_port();
    let j = dir.path().join("burst.jsonl");
    let mut m = Proc(
        mission_cmd()
            .current_dir(root())
            .arg("run")
            .arg(&file)
            .args([
                "-q",
                "--run-id",
                "burst",
                "--linger",
                "4s",
                "--listen",
                &format!("tcp/127.0.0.1:{lp}"),
            ])
            .arg("--journal")
            .arg(&j)
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let net = {
        let end = Instant::now() + Duration::from_secs(10);
        loop {
            match Bus::open(&BusOptions::connect_to(format!("tcp/127.0.0.1:{lp}"))) {
                Ok(n) => break n,
                Err(e) => assert!(Instant::now() < end, "{e}"),
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    };
    let rec = dir.path().join("slow.jsonl");
    let opts = mission_runtime::net::monitor::MonitorOptions {
        run: Some("burst".into()),
        record: Some(rec.clone()),
        wait: Duration::from_secs(10),
        print: false,
        queue: 2,
        delay: Duration::from_millis(5),
        reconnect: Duration::from_secs(5),
    };
    let report = mission_runtime::net::monitor::monitor(&net, &opts).unwrap();
    assert_eq!(wait_exit(&mut m, Duration::from_secs(20)), 0);
    let journal = journal(&j);
    let recorded: Vec<serde_json::Value> = std::fs::read_to_string(&rec)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(
        recorded, journal,
        "after resynchronising, the slow monitor has every event"
    );
    assert_eq!(report.outcome.as_deref(), Some("ok"));
    assert!(report.gaps >= 1, "the burst should have overflowed the 2-event queue");
    // The run itself went at full speed: 800 events in well under the
    // ~4 s this monitor would need to process them one by one.
    let burst_start = journal.iter().find(|e| e["state"] == "burst/s0").unwrap()["elapsed"]
        .as_f64()
        .unwrap();
    let burst = journal.last().unwrap()["elapsed"].as_f64().unwrap() - burst_start;
    assert!(
        burst < 1.0,
        "the burst took {burst} s: a slow monitor slowed the run down"
    );
}

#[test]
fn a_monitor_says_so_when_the_run_disappears() {
    let dir = tempfile::tempdir().unwrap();
    let (sp, lp) = (free_port(), free_port());
    let _sim = sim(sp, "realtime");
    let watch = Watch::new(sp);
    let j = dir.path().join("gone.jsonl");
    let mut m = run("tests/missions/remote-circle.yaml", sp, lp, "circle-gone", &j, &[]);
    let mut mon = Proc(
        mission_cmd()
            // It waits 1 s (`--reconnect`) for a run that went away to
            // come back (a router restarting), then says it is gone.
            .args([
                "monitor",
                "circle-gone",
                "--reconnect",
                "1s",
                "--connect",
                &format!("tcp/127.0.0.1:{lp}"),
            ])
            .stdout(Stdio::piped())
            .spawn()
            .unwrap(),
    );
    // Follow the monitor's output; kill the run once the monitor shows it.
    let stdout = mon.0.stdout.take().unwrap();
    let (tx, rx) = std::sync::mpsc::channel::<String>();
    let reader = std::thread::spawn(move || {
        let mut all = String::new();
        for line in BufReader::new(stdout).lines().map_while(Result::ok) {
            all.push_str(&line);
            all.push('\n');
            let _ = tx.send(line);
        }
        all
    });
    let end = Instant::now() + Duration::from_secs(20);
    loop {
        let line = rx
            .recv_timeout(end.saturating_duration_since(Instant::now()))
            .expect("the monitor shows the run");
        if line.contains("circle/circle: {") {
            break; // a feedback line: the monitor is live
        }
    }
    assert!(watch.latest().twist.v > 0.2, "the robot is moving");
    m.0.kill().unwrap();
    let _ = m.0.wait();
    let killed = Instant::now();
    let code = wait_exit(&mut mon, Duration::from_secs(5));
    let took = killed.elapsed();
    let out = reader.join().unwrap();
    assert_eq!(code, 1, "a monitor whose run vanished exits 1:\n{out}");
    assert!(took < Duration::from_secs(3), "{took:?}");
    assert!(out.contains("circle/circle"), "the tree and events are shown:\n{out}");
    assert!(out.contains("== run circle-gone: link down"), "{out}");
    assert!(out.contains("== run circle-gone: LIVELINESS LOST"), "{out}");
    // The robot's own watchdog stops it once commands stop coming.
    wait_for("the watchdog to stop the robot", Duration::from_secs(3), || {
        watch.latest().twist.v.abs() < 0.01
    });
}

#[test]
fn network_mistakes_are_clear_errors() {
    let dir = tempfile::tempdir().unwrap();
    // Nothing listens on the port we connect to.
    let nobody = free_port();
    let out = mission_cmd()
        .current_dir(root())
        .args([
            "run",
            "missions/room.yaml",
            "-q",
            "--connect",
            &format!("tcp/127.0.0.1:{nobody}"),
        ])
        .args(["--listen", &format!("tcp/127.0.0.1:{}", free_port())])
        .arg("--journal")
        .arg(dir.path().join("x.jsonl"))
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("could not open the zenoh session") && err.contains(&nobody.to_string()),
        "{err}"
    );
    // An endpoint without a port is refused before anything is opened.
    let out = mission_cmd()
        .args(["ls", "--connect", "tcp/127.0.0.1"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(err.contains("missing :PORT"), "{err}");
    // A zenoh configuration that does not parse names its file.
    let cfg = dir.path().join("bad.json5");
    std::fs::write(&cfg, "{ mode: \"peer\", listen: { endpoints: [ }").unwrap();
    let out = mission_cmd()
        .args(["ls", "--connect", "tcp/127.0.0.1:1", "--zenoh-config"])
        .arg(&cfg)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(err.contains(&cfg.display().to_string()), "{err}");
    // A monitor for a run nobody publishes.
    let lp = free_port();
    let _host = Bus::open(&BusOptions::listen_port(lp)).unwrap();
    let out = mission_cmd()
        .args([
            "monitor",
            "ghost",
            "--wait",
            "1s",
            "--connect",
            &format!("tcp/127.0.0.1:{lp}"),
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2));
    assert!(err.contains("run `ghost` is not visible"), "{err}");
}

/// `missions/RUN/history` answers in pages (at most 1000 events and 256 KiB
/// per reply), not one reply of the whole run; the client puts the pages
/// back together in order.
#[test]
fn history_comes_in_bounded_pages() {
    use mission_runtime::engine::events::Bus as Events;
    use mission_runtime::engine::executor::Executor;
    use mission_runtime::net::remote::{PAGE_BYTES, PAGE_EVENTS, Telemetry, history, key};
    let reg = mission_e2e::registry();
    let mut yaml = String::from("version: 1\nname: long\noutcomes: [ok]\nsuccess: [ok]\ninitial: s0\nstates:\n");
    let n = 1500;
    for i in 0..n {
        let next = if i + 1 == n {
            "ok".to_owned()
        } else {
            format!("s{}", i + 1)
        };
        yaml.push_str(&format!("  s{i}: {{skill: Noop, transitions: {{done: {next}}}}}\n"));
    }
    let mission = mission_e2e::mission(&reg, &yaml);
    let port = free_port();
    let net = Bus::open(&BusOptions::listen_port(port)).unwrap();
    let mut opts = mission_e2e::options(1);
    opts.run_id = "paged".into();
    let exec = Executor::new(&mission, &reg, Events::new(Vec::new()), opts);
    let (tel, sink) = Telemetry::start(&net, "paged", &mission, exec.handle()).unwrap();
    exec.bus().add(sink);
    let summary = exec.run();
    assert!(summary.events > 3000, "{}", summary.events);
    let client = Bus::open(&BusOptions::connect_to(format!("tcp/127.0.0.1:{port}"))).unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let replies = client
        .query(
            &format!("{}?from=0", key("paged", "history")),
            None,
            Duration::from_secs(5),
        )
        .unwrap();
    assert!(replies.len() >= 4, "{} replies", replies.len());
    for r in &replies {
        assert!(r.ok && r.payload.len() <= PAGE_BYTES, "{} bytes", r.payload.len());
        let page: Vec<serde_json::Value> = serde_json::from_slice(&r.payload).unwrap();
        assert!(page.len() <= PAGE_EVENTS, "{} events", page.len());
    }
    let all = history(&client, "paged", 0, None, Duration::from_secs(5)).unwrap();
    assert_eq!(all.len() as u64, summary.events);
    assert!(
        all.iter().enumerate().all(|(i, e)| e.seq == i as u64),
        "gapless, in order"
    );
    let some = history(&client, "paged", 1200, Some(1210), Duration::from_secs(5)).unwrap();
    assert_eq!(
        some.iter().map(|e| e.seq).collect::<Vec<_>>(),
        (1200..=1210).collect::<Vec<_>>()
    );
    tel.finish(Duration::ZERO);
}

#[test]
fn a_robot_without_a_liveliness_token_is_not_commanded() {
    // A driver that answers info and state but never declares
    // robots/base/alive: skills must refuse it, saying why, and never
    // send it a twist.
    let dir = tempfile::tempdir().unwrap();
    let (sp, lp) = (free_port(), free_port());
    let host = Bus::open(&BusOptions::listen_port(sp)).unwrap();
    let sim = sim::Sim::new(sim::worlds::build("room", 1).unwrap());
    let info = serde_json::to_vec(&sim.info("base", ri::ClockMode::Realtime)).unwrap();
    let state = serde_json::to_vec(&sim.state()).unwrap();
    let _info = host
        .queryable(&ri::key("base", ri::INFO), move |_| Ok(info.clone()))
        .unwrap();
    let _state = host
        .queryable(&ri::key("base", ri::STATE), move |_| Ok(state.clone()))
        .unwrap();
    let twists = host.subscribe(&ri::key("base", ri::CMD_TWIST), 64).unwrap();
    let j = dir.path().join("t.jsonl");
    let mut m = run("tests/missions/remote-circle.yaml", sp, lp, "no-token", &j, &[]);
    assert_eq!(wait_exit(&mut m, Duration::from_secs(20)), 1);
    let ev = journal(&j);
    let failed = ev
        .iter()
        .find(|e| e["event"] == "state_exited")
        .expect("the state ends");
    let msg = failed["message"].as_str().unwrap_or("");
    assert!(
        msg.contains("holds no liveliness token `robots/base/alive`"),
        "the state says why: {failed}"
    );
    assert!(twists.try_recv().is_none(), "a robot without a token got a twist");
}

#[test]
fn a_mission_naming_a_simulator_run_with_connect_drives_the_served_robot_in_its_real_time() {
    // missions/room.yaml names `simulator: room`; with --connect the run
    // starts no world of its own: it drives the one `sim serve` serves.
    let dir = tempfile::tempdir().unwrap();
    let (sp, lp) = (free_port(), free_port());
    let _sim = sim(sp, "realtime");
    let watch = Watch::new(sp);
    let start = watch.latest().pose.x;
    let served: Vec<String> = watch
        .bus
        .query(&ri::key("base", ri::INFO), None, Duration::from_secs(1))
        .unwrap()
        .into_iter()
        .filter_map(|r| r.from)
        .collect();
    assert_eq!(served.len(), 1);
    let j = dir.path().join("connect.jsonl");
    let t0 = Instant::now();
    let mut m = run("missions/room.yaml", sp, lp, "room-connect", &j, &[]);
    wait_for("the push", Duration::from_secs(30), || {
        journal(&j)
            .iter()
            .any(|e| e["event"] == "state_exited" && e["state"] == "room/push")
    });
    let east = watch.latest().pose.x;
    assert!(east > start + 1.5, "the served robot is at x = {east}, from {start}");
    // Only the served robot answers on the network the run connected to.
    let answers = watch.bus.query("robots/**", None, Duration::from_secs(1)).unwrap();
    assert!(
        answers.iter().all(|r| r.from.as_ref() == Some(&served[0])),
        "{answers:?}"
    );
    assert_eq!(wait_exit(&mut m, Duration::from_secs(60)), 0);
    assert!(
        t0.elapsed() > Duration::from_secs(8),
        "{:?}: not real time",
        t0.elapsed()
    );
    let ev = journal(&j);
    assert_eq!(ev[0]["data"]["drives"]["source"], "network");
    assert_eq!(ev[0]["data"]["drives"]["robots"]["base"], served[0].as_str());
}
