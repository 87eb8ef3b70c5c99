//! The `sim` binary: its worlds, its errors, and one lockstep step over
//! zenoh; the hand world served: its messages, tendon commands clamped,
//! garbage counted and not obeyed, a non-finite force slack, and an e-stop
//! that slackens both tendons at once and holds.

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::time::Duration;

use mission_bus::{Bus, BusOptions};
use robot_interface::{self as ri, RobotInfo, RobotState};

mod common;
use common::free_port;

#[test]
fn unknown_world_is_a_clear_error() {
    let out = Command::new(env!("CARGO_BIN_EXE_sim"))
        .args(["serve", "rooom"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("unknown world `rooom`") && err.contains("room"), "{err}");
}

#[test]
fn lockstep_server_steps_only_when_asked_and_obeys_twists() {
    let port = free_port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let mut child = Command::new(env!("CARGO_BIN_EXE_sim"))
        .args(["serve", "room", "--listen", &ep, "--max-seconds", "30"])
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    assert!(line.contains("serving world `room`"), "{line}");
    let bus = Bus::open(&BusOptions::connect_to(&ep)).unwrap();
    let q = |k: &str, p: Option<&[u8]>| {
        let r = bus.query(&ri::key("base", k), p, Duration::from_secs(3)).unwrap();
        assert!(r.len() == 1 && r[0].ok, "{k}: {r:?}");
        r[0].payload.clone()
    };
    let info: RobotInfo = serde_json::from_slice(&q(ri::INFO, None)).unwrap();
    assert_eq!(info.interface, ri::INTERFACE_VERSION);
    assert_eq!(info.clock, ri::ClockMode::Lockstep);
    let s0: RobotState = serde_json::from_slice(&q(ri::STATE, None)).unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let s1: RobotState = serde_json::from_slice(&q(ri::STATE, None)).unwrap();
    assert_eq!(s0.t, s1.t, "a lockstep world must not advance by itself");
    bus.put(&ri::key("base", ri::CMD_TWIST), r#"{"v": 0.5, "w": 0.0}"#)
        .unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let s2: RobotState = serde_json::from_slice(&q(ri::STEP, Some(br#"{"periods": 25}"#))).unwrap();
    assert_eq!(s2.seq, s1.seq + 25);
    assert!((s2.t - s1.t - 0.5).abs() < 1e-9, "{} -> {}", s1.t, s2.t);
    assert!(
        s2.pose.x - s1.pose.x > 0.2,
        "the robot should have moved: {:?} -> {:?}",
        s1.pose,
        s2.pose
    );
    // Bad requests get error replies, garbage commands are ignored.
    let bad = bus
        .query(
            &ri::key("base", ri::STEP),
            Some(b"{\"periods\": 0}"),
            Duration::from_secs(3),
        )
        .unwrap();
    assert!(bad.len() == 1 && !bad[0].ok);
    bus.put(&ri::key("base", ri::CMD_TWIST), "not json").unwrap();
    let _ = child.kill();
    let _ = child.wait();
}

#[test]
fn garbage_commands_are_counted_not_obeyed_and_estop_stops_at_once() {
    let (_host, server, client) = common::served_room();
    let twist = ri::key("base", ri::CMD_TWIST);
    client.put(&twist, "{\"v\": \"fast\"}").unwrap();
    client.put(&twist, "not json").unwrap();
    client.put(&twist, r#"{"v": 0.5, "w": 0.0}"#).unwrap();
    let end = std::time::Instant::now() + Duration::from_secs(3);
    while server.bad_messages() < 2 && std::time::Instant::now() < end {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(server.bad_messages(), 2);
    let step = |n: u32| -> RobotState {
        let body = format!("{{\"periods\": {n}}}");
        let r = client
            .query(
                &ri::key("base", ri::STEP),
                Some(body.as_bytes()),
                Duration::from_secs(3),
            )
            .unwrap();
        serde_json::from_slice(&r[0].payload).unwrap()
    };
    let moving = step(10);
    assert!(moving.twist.v > 0.4, "the valid twist is obeyed: {moving:?}");
    client
        .put(&ri::key("base", ri::CMD_ESTOP), r#"{"from": "test"}"#)
        .unwrap();
    std::thread::sleep(Duration::from_millis(100));
    server.with_sim(|s| {
        let st = s.state();
        assert!(
            st.estopped && st.twist.v.abs() < 1e-6,
            "stopped before the next period: {st:?}"
        );
    });
    client.put(&twist, r#"{"v": 0.5, "w": 0.0}"#).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let held = step(10);
    assert!(
        held.twist.v.abs() < 1e-3,
        "twists are ignored during the e-stop hold: {held:?}"
    );
}

#[test]
fn scene_draws_the_world_and_a_journal_path() {
    let dir = std::env::temp_dir().join(format!("sim-scene-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let j = dir.join("run.jsonl");
    std::fs::write(
        &j,
        concat!(
            r#"{"seq":0,"event":"mission_started"}"#,
            "\n",
            r#"{"seq":1,"event":"skill_feedback","data":{"x":0.5,"y":0.25}}"#,
            "\n",
            r#"{"seq":2,"event":"skill_feedback","data":{"x":1.0,"y":0.5}}"#,
            "\n",
        ),
    )
    .unwrap();
    let out = dir.join("room.svg");
    let st = Command::new(env!("CARGO_BIN_EXE_sim"))
        .args(["scene", "room", "--journal"])
        .arg(&j)
        .arg("-o")
        .arg(&out)
        .status()
        .unwrap();
    assert!(st.success());
    let svg = std::fs::read_to_string(&out).unwrap();
    assert!(svg.starts_with("<svg") && svg.trim_end().ends_with("</svg>"));
    assert!(svg.contains("box (8 kg)"), "the box is drawn");
    // Start, then the two feedback points, in centimetres with y up.
    assert!(svg.contains(r#"points="-120.0,-0.0 50.0,-25.0 100.0,-50.0""#), "{svg}");
    // A journal that is not one is refused with its line.
    std::fs::write(&j, "not json\n").unwrap();
    let o = Command::new(env!("CARGO_BIN_EXE_sim"))
        .args(["scene", "room", "--journal"])
        .arg(&j)
        .output()
        .unwrap();
    assert_eq!(o.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&o.stderr).contains("run.jsonl:1: not a journal line"));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn the_hand_is_served_and_obeys_the_rules() {
    let (_host, server, client) = common::served_hand();
    let q = |k: &str, p: Option<&[u8]>| {
        let r = client.query(&ri::key("hand", k), p, Duration::from_secs(3)).unwrap();
        assert!(r.len() == 1 && r[0].ok, "{k}: {r:?}");
        r[0].payload.clone()
    };
    let info: ri::HandInfo = serde_json::from_slice(&q(ri::INFO, None)).unwrap();
    assert_eq!((info.kind.as_str(), info.period), ("bata_hand", 0.01));
    assert_eq!(info.hand.links, [0.04214, 0.03714, 0.03451]);
    let goal = info.goal.expect("the task's goal");
    let objects: ri::Objects = serde_json::from_slice(&q(ri::OBJECTS, None)).unwrap();
    let start = &objects.objects[0];
    assert!(
        start.pose.x < -0.01 && (goal[0] + start.pose.x).abs() < 1e-9,
        "goal mirrors the start"
    );
    let s0: ri::HandState = serde_json::from_slice(&q(ri::STATE, None)).unwrap();
    assert!(s0.contacts.right[2] && s0.contacts.left[2], "starts pinched: {s0:?}");

    let cmd = ri::key("hand", ri::CMD_TENDONS);
    client.put(&cmd, r#"{"right": "hard"}"#).unwrap();
    client.put(&cmd, "not json").unwrap();
    client.put(&cmd, r#"{"right": -25.0, "left": 3.0}"#).unwrap();
    let end = std::time::Instant::now() + Duration::from_secs(3);
    while server.bad_messages() < 2 && std::time::Instant::now() < end {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(server.bad_messages(), 2);
    std::thread::sleep(Duration::from_millis(100));
    let s1: ri::HandState = serde_json::from_slice(&q(ri::STEP, Some(br#"{"periods": 5}"#))).unwrap();
    assert_eq!(s1.seq, s0.seq + 5);
    assert_eq!((s1.tendons.right, s1.tendons.left), (-10.0, 0.0), "clamped to [-10, 0]");
    // JSON has no NaN: a value that is not a number is a bad message, and
    // an in-process non-finite force is slack.
    server.with_sim(|s| {
        s.set_tendons(ri::TendonCommand {
            right: f64::NAN,
            left: -4.0,
        });
        let st = s.state();
        assert_eq!((st.tendons.right, st.tendons.left), (0.0, -4.0));
    });
    client
        .put(&ri::key("hand", ri::CMD_ESTOP), r#"{"from": "test"}"#)
        .unwrap();
    std::thread::sleep(Duration::from_millis(100));
    server.with_sim(|s| {
        let st = s.state();
        assert!(
            st.estopped && st.tendons.right == 0.0 && st.tendons.left == 0.0,
            "{st:?}"
        );
    });
    client.put(&cmd, r#"{"right": -5.0, "left": -5.0}"#).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let held: ri::HandState = serde_json::from_slice(&q(ri::STEP, Some(br#"{"periods": 10}"#))).unwrap();
    assert_eq!(
        (held.tendons.right, held.tendons.left),
        (0.0, 0.0),
        "ignored during the hold"
    );
}

/// A robot must fail safe: a twist it cannot read (JSON has no NaN, so
/// `{"v": NaN}` does not parse) or one in the wrong shape (an array) stops
/// the base; it does not leave the previous twist in force until the
/// command timeout. The same holds for the hand's tendons (slack).
#[test]
fn an_unreadable_command_stops_its_actuator() {
    let (_host, server, client) = common::served_room();
    let twist = ri::key("base", ri::CMD_TWIST);
    let step = || -> RobotState {
        let r = client
            .query(
                &ri::key("base", ri::STEP),
                Some(br#"{"periods": 5}"#),
                Duration::from_secs(3),
            )
            .unwrap();
        serde_json::from_slice(&r[0].payload).unwrap()
    };
    let wait_bad = |n: u64| {
        let end = std::time::Instant::now() + Duration::from_secs(3);
        while server.bad_messages() < n && std::time::Instant::now() < end {
            std::thread::sleep(Duration::from_millis(10));
        }
        assert_eq!(server.bad_messages(), n);
    };
    for (i, bad) in [r#"{"v": NaN, "w": 0.0}"#, r#"{"v": Infinity, "w": 0.0}"#, "[0.5, 0.0]"]
        .iter()
        .enumerate()
    {
        client.put(&twist, r#"{"v": 0.5, "w": 0.0}"#).unwrap();
        std::thread::sleep(Duration::from_millis(100));
        assert!(step().twist.v > 0.4, "driving before `{bad}`");
        client.put(&twist, *bad).unwrap();
        wait_bad(i as u64 + 1);
        let st = step();
        assert!(st.twist.v.abs() < 1e-6, "`{bad}` stops the base: {st:?}");
    }
    drop(server);

    let (_host, server, client) = common::served_hand();
    let cmd = ri::key("hand", ri::CMD_TENDONS);
    client.put(&cmd, r#"{"right": -5.0, "left": -5.0}"#).unwrap();
    std::thread::sleep(Duration::from_millis(100));
    server.with_sim(|s| assert_eq!(s.state().tendons.right, -5.0));
    client.put(&cmd, r#"{"right": NaN, "left": -5.0}"#).unwrap();
    let end = std::time::Instant::now() + Duration::from_secs(3);
    while server.bad_messages() < 1 && std::time::Instant::now() < end {
        std::thread::sleep(Duration::from_millis(10));
    }
    server.with_sim(|s| {
        let st = s.state();
        assert_eq!((st.tendons.right, st.tendons.left), (0.0, 0.0), "slack: {st:?}");
    });
}
