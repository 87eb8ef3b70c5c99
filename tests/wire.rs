//! What the simulator puts on the wire is what `docs/robot-interface.md`
//! and the generated schemas say: every message of every world validates
//! against its schema with no field the type lacks and no `null`; a command
//! with an unknown field is refused and counted, and the counts are in
//! `info`; a query on a key the robot does not serve (`step` on a real-time
//! robot among them) gets an error reply instead of silence.

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use mission_bus::{Bus, BusOptions};
use robot_interface::{self as ri, ClockMode};
use serde_json::Value;

use mission_e2e::free_port;
use mission_e2e::schemas::check;

struct Wire {
    host: Bus,
    client: Bus,
    schemas: Vec<(&'static str, Value)>,
}

impl Wire {
    fn new() -> Self {
        let port = free_port();
        let host = Bus::open(&BusOptions::listen_port(port)).unwrap();
        let client = Bus::open(&BusOptions::connect_to(format!("tcp/127.0.0.1:{port}"))).unwrap();
        Self {
            host,
            client,
            schemas: ri::schemas(),
        }
    }

    fn check(&self, what: &str, message: &str, payload: &[u8]) {
        check(&self.schemas, message, what, payload);
    }

    fn ask(&self, robot: &str, suffix: &str, payload: Option<&[u8]>) -> Vec<mission_bus::Reply> {
        self.client
            .query(&ri::key(robot, suffix), payload, Duration::from_secs(3))
            .unwrap()
    }

    fn answer(&self, robot: &str, suffix: &str, payload: Option<&[u8]>, message: &str) -> Value {
        let r = self.ask(robot, suffix, payload);
        assert!(r.len() == 1 && r[0].ok, "{robot}/{suffix}: {r:?}");
        self.check(&format!("{robot}/{suffix}"), message, &r[0].payload);
        serde_json::from_slice(&r[0].payload).unwrap()
    }

    /// The messages the robot publishes during one step, checked.
    fn published(&self, robot: &str, keys: &[(&str, &str)]) {
        let subs: Vec<_> = keys
            .iter()
            .map(|(k, _)| self.client.subscribe(&ri::key(robot, k), 64).unwrap())
            .collect();
        std::thread::sleep(Duration::from_millis(200));
        self.answer(robot, ri::STEP, Some(br#"{"periods": 3}"#), keys[0].1);
        for ((k, m), sub) in keys.iter().zip(&subs) {
            let s = sub
                .recv_timeout(Duration::from_secs(3))
                .unwrap_or_else(|| panic!("nothing on {robot}/{k}"));
            self.check(&format!("{robot}/{k} (published)"), m, &s.payload);
        }
    }
}

#[test]
fn every_world_sends_what_the_schemas_say() {
    let w = Wire::new();
    let world = |name: &str| sim::worlds::build_any(name, 1).unwrap();
    let _room = sim::worlds::serve(&w.host, world("room"), None, ClockMode::Lockstep, 1).unwrap();
    let _namo = sim::worlds::serve(&w.host, world("namo-exp2"), Some("namo"), ClockMode::Lockstep, 1).unwrap();
    let _hand = sim::worlds::serve(&w.host, world("hand-baseline"), None, ClockMode::Lockstep, 1).unwrap();
    let _rope = sim::worlds::serve(&w.host, world("rope"), None, ClockMode::Lockstep, 1).unwrap();
    std::thread::sleep(Duration::from_millis(300));

    for robot in ["base", "namo"] {
        let info = w.answer(robot, ri::INFO, None, "RobotInfo");
        assert_eq!(info["rejected"], serde_json::json!({}));
        w.answer(robot, ri::STATE, None, "RobotState");
        w.answer(robot, ri::OBJECTS, None, "Objects");
        w.answer(robot, ri::MAP, None, "WorldMap");
        w.published(
            robot,
            &[
                (ri::STATE, "RobotState"),
                (ri::OBJECTS, "Objects"),
                (ri::CLOCK, "Clock"),
            ],
        );
        w.answer(robot, ri::RELEASE, None, "GraspReply");
    }
    // The office robot with arms, grasping: grippers, grasped and wrist on
    // the wire, each documented.
    let info: ri::RobotInfo = serde_json::from_value(w.answer("namo", ri::INFO, None, "RobotInfo")).unwrap();
    assert!(info.arms.is_some(), "the NAMO robot has arms");
    let room: Value = w.answer("base", ri::INFO, None, "RobotInfo");
    assert!(
        room.get("arms").is_none(),
        "a robot without arms leaves `arms` out: {room}"
    );

    w.answer("hand", ri::INFO, None, "HandInfo");
    w.answer("hand", ri::OBJECTS, None, "Objects");
    w.published(
        "hand",
        &[(ri::STATE, "HandState"), (ri::OBJECTS, "Objects"), (ri::CLOCK, "Clock")],
    );

    w.answer("arm", ri::INFO, None, "RopeArmInfo");
    w.answer("arm", ri::ROPE, None, "RopeDetection");
    w.published(
        "arm",
        &[
            (ri::STATE, "ArmState"),
            (ri::ROPE, "RopeDetection"),
            (ri::CLOCK, "Clock"),
        ],
    );
    w.answer("arm", ri::RESET, Some(b"{}"), "ArmState");
}

#[test]
fn unknown_fields_are_refused_counted_per_key_and_stop_the_actuator() {
    let w = Wire::new();
    let room = sim::worlds::build_any("room", 1).unwrap();
    let served = sim::worlds::serve(&w.host, room, None, ClockMode::Lockstep, 1).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let twist = ri::key("base", ri::CMD_TWIST);
    w.client.put(&twist, r#"{"v": 0.5, "w": 0.0}"#).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let moving: ri::RobotState =
        serde_json::from_value(w.answer("base", ri::STEP, Some(br#"{"periods": 5}"#), "RobotState")).unwrap();
    assert!(moving.cmd.v > 0.4, "{moving:?}");
    // A misspelt field: refused, and the base stops instead of driving on.
    w.client.put(&twist, r#"{"v": 0.5, "omega": 0.3}"#).unwrap();
    w.client.put(&ri::key("base", ri::CMD_GRIPPERS), "[1, 2]").unwrap();
    let end = Instant::now() + Duration::from_secs(3);
    while served.bad_messages() < 2 && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(10));
    }
    let stopped: ri::RobotState =
        serde_json::from_value(w.answer("base", ri::STEP, Some(br#"{"periods": 1}"#), "RobotState")).unwrap();
    assert_eq!(stopped.cmd.v, 0.0, "an unreadable twist stops the base: {stopped:?}");
    let info: ri::RobotInfo = serde_json::from_value(w.answer("base", ri::INFO, None, "RobotInfo")).unwrap();
    assert_eq!(
        info.rejected,
        BTreeMap::from([("cmd/twist".to_string(), 1), ("cmd/grippers".to_string(), 1)]),
        "refused messages are readable per key in info"
    );
}

#[test]
fn keys_a_robot_does_not_serve_get_an_error_reply() {
    let w = Wire::new();
    let room = sim::worlds::build_any("room", 1).unwrap();
    let hand = sim::worlds::build_any("hand-baseline", 1).unwrap();
    let _rt = sim::worlds::serve(&w.host, room, None, ClockMode::Realtime, 1).unwrap();
    let _hand = sim::worlds::serve(&w.host, hand, None, ClockMode::Lockstep, 1).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let refused = |robot: &str, suffix: &str, says: &str| {
        let t = Instant::now();
        let r = w.ask(robot, suffix, Some(br#"{"periods": 1}"#));
        assert!(
            r.len() == 1 && !r[0].ok,
            "{robot}/{suffix} should get one error reply: {r:?}"
        );
        let msg = String::from_utf8_lossy(&r[0].payload);
        assert!(msg.contains(says) && msg.contains("info"), "{robot}/{suffix}: {msg}");
        assert!(t.elapsed() < Duration::from_secs(1), "answered, not timed out");
    };
    refused("base", ri::STEP, "runs in real time");
    refused("hand", ri::MAP, "does not serve `map`");
    refused("hand", "stat", "does not serve `stat`");
    // Served keys still get exactly their one good answer.
    let ok = w.ask("hand", ri::STATE, None);
    assert!(ok.len() == 1 && ok[0].ok, "{ok:?}");
    let ok = w.ask("base", ri::STATE, None);
    assert!(ok.len() == 1 && ok[0].ok, "{ok:?}");
}

#[test]
fn a_run_sends_what_the_mission_interface_schemas_say() {
    let schemas = mission_runtime::net::remote::schemas();
    let dir = tempfile::tempdir().unwrap();
    let port = free_port();
    let run = "wire-run";
    let _m = mission_e2e::Proc(
        mission_e2e::mission_cmd()
            .args([
                "run",
                "missions/room.yaml",
                "--sim-clock",
                "realtime",
                "-q",
                "--run-id",
                run,
            ])
            .args(["--listen", &format!("tcp/127.0.0.1:{port}"), "--journal"])
            .arg(dir.path().join("j.jsonl"))
            .stdout(std::process::Stdio::null())
            .spawn()
            .unwrap(),
    );
    let bus = Bus::open(&BusOptions {
        keep_trying: true,
        ..BusOptions::connect_to(format!("tcp/127.0.0.1:{port}"))
    })
    .unwrap();
    let events = bus.subscribe(&format!("missions/{run}/events"), 4096).unwrap();
    let status = bus.subscribe(&format!("missions/{run}/status"), 4096).unwrap();
    let key = |s: &str| format!("missions/{run}/{s}");
    let end = Instant::now() + Duration::from_secs(20);
    let snapshot = loop {
        let r = bus.query(&key("state"), None, Duration::from_secs(1)).unwrap();
        if let Some(r) = r.into_iter().find(|r| r.ok) {
            break r.payload;
        }
        assert!(Instant::now() < end, "the run never answered");
        std::thread::sleep(Duration::from_millis(100));
    };
    check(&schemas, "Snapshot", "the state snapshot", &snapshot);
    for cmd in ["pause", "resume"] {
        let body = serde_json::json!({"command": cmd, "from": "wire test"}).to_string();
        let r = bus
            .query(&key("control/tester"), Some(body.as_bytes()), Duration::from_secs(3))
            .unwrap();
        assert!(r.len() == 1 && r[0].ok, "{r:?}");
        let reply = check(&schemas, "ControlReply", "a control reply", &r[0].payload);
        assert_eq!(reply["from"], "tester");
    }
    let mut seen = 0;
    let mut finished = false;
    while !finished {
        let e = events.recv_timeout(Duration::from_secs(20)).expect("the run's events");
        let v = check(&schemas, "Event", "an event", &e.payload);
        finished = v["event"] == "mission_finished";
        seen += 1;
    }
    let mut statuses = 0;
    while let Some(s) = status.try_recv() {
        check(&schemas, "Status", "a status", &s.payload);
        statuses += 1;
    }
    assert!(seen > 10 && statuses > 10, "{seen} events, {statuses} statuses");
    let page = bus
        .query(&format!("{}?from=0", key("history")), None, Duration::from_secs(3))
        .unwrap();
    let events: Vec<Value> = serde_json::from_slice(&page[0].payload).unwrap();
    for e in &events {
        check(&schemas, "Event", "a history event", e.to_string().as_bytes());
    }
}
