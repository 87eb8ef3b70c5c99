//! The rope world served as robot `arm`: its messages, a move executed over
//! many periods and reported done, the detected control points, an unreadable
//! move that stops the gripper (fail-safe), the e-stop hold, a reset, and rope
//! scenario files with located errors.

use std::time::{Duration, Instant};

use mission_bus::{Bus, BusOptions};
use robot_interface::{self as ri, ArmState, RopeArmInfo, RopeDetection};

mod common;
use common::free_port;

#[test]
fn the_rope_arm_is_served_and_obeys_the_rules() {
    let port = free_port();
    let host = Bus::open(&BusOptions::listen_port(port)).unwrap();
    let spec = sim::rope::rope_world("rope").expect("a shipped world");
    let sim = sim::rope::RopeSim::new(spec, 3).unwrap();
    let server = sim::rope::RopeServer::start(&host, sim, "arm", ri::ClockMode::Lockstep).unwrap();
    let client = Bus::open(&BusOptions::connect_to(format!("tcp/127.0.0.1:{port}"))).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let q = |k: &str, p: Option<&[u8]>| {
        let r = client.query(&ri::key("arm", k), p, Duration::from_secs(3)).unwrap();
        assert!(r.len() == 1 && r[0].ok, "{k}: {r:?}");
        r[0].payload.clone()
    };
    let step = |n: u32| -> ArmState {
        serde_json::from_slice(&q(ri::STEP, Some(format!("{{\"periods\": {n}}}").as_bytes()))).unwrap()
    };
    let info: RopeArmInfo = serde_json::from_slice(&q(ri::INFO, None)).unwrap();
    assert_eq!(
        (info.kind.as_str(), info.handle, info.rope.control_points),
        ("rope_arm", 0.5, 10)
    );
    assert!(info.can_reset);
    let rope: RopeDetection = serde_json::from_slice(&q(ri::ROPE, None)).unwrap();
    assert_eq!(rope.points.len(), 10);
    assert!((rope.points[0][0] - 0.5).abs() < 0.03 && (rope.points[9][0] - 1.5).abs() < 0.03);

    // A move takes many periods (bounded speed), then is reported done.
    let cmd = ri::key("arm", ri::CMD_MOVE);
    client
        .put(&cmd, r#"{"id": 1, "r": 0.2, "theta": 1.5707963, "phi": 0.0}"#)
        .unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let s = step(10);
    let m = s.last_move.expect("the move is reported");
    assert!(s.moving && !m.done && m.id == 1, "{s:?}");
    assert!(
        m.clipped && (m.executed[0] - 0.09).abs() < 1e-9,
        "r clamped to 0.09: {m:?}"
    );
    assert!(s.gripper.y > 0.0 && s.gripper.y < 0.09, "under way: {:?}", s.gripper);
    let mut s = s;
    let mut periods = 10;
    while s.moving {
        s = step(5);
        periods += 5;
        assert!(periods < 500, "the move never ends");
    }
    let m = s.last_move.unwrap();
    assert!(m.done && !m.stopped);
    assert!(
        (s.gripper.y - 0.09).abs() < 1e-6 && s.gripper.x.abs() < 1e-6,
        "{:?}",
        s.gripper
    );
    // 0.09 m at a cosine profile peaking at 0.1 m/s takes 1.41 s.
    assert!((60..=80).contains(&periods), "{periods} periods");
    let rope: RopeDetection = serde_json::from_slice(&q(ri::ROPE, None)).unwrap();
    assert!(
        (rope.points[0][1] - 0.09).abs() < 0.02,
        "p_0 moved with the gripper: {:?}",
        rope.points[0]
    );

    // An unreadable move stops the gripper where it is and is counted.
    client
        .put(&cmd, r#"{"id": 2, "r": -0.09, "theta": 1.5707963, "phi": 1.0}"#)
        .unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let before = step(10);
    assert!(before.moving);
    client.put(&cmd, r#"[-0.09, 0.0, 0.0]"#).unwrap();
    let end = Instant::now() + Duration::from_secs(3);
    while server.bad_messages() < 1 && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(server.bad_messages(), 1);
    let stopped = step(20);
    let m = stopped.last_move.unwrap();
    assert!(!stopped.moving && m.stopped && m.id == 2, "{stopped:?}");
    assert!(
        (stopped.gripper.y - before.gripper.y).abs() < 1e-9,
        "the gripper stood still"
    );
    // In process, a non-finite move stops it too.
    server.with_sim(|s| {
        s.set_move(ri::GripperMove {
            id: 3,
            r: 0.05,
            theta: 0.0,
            phi: 0.0,
        });
        s.step();
        assert!(s.state().moving);
        s.set_move(ri::GripperMove {
            id: 4,
            r: f64::NAN,
            theta: 0.0,
            phi: 0.0,
        });
        assert!(!s.state().moving && s.state().last_move.unwrap().stopped);
    });

    // E-stop: stands at once, moves ignored for 1 s.
    client
        .put(&cmd, r#"{"id": 5, "r": 0.05, "theta": 0.0, "phi": 0.0}"#)
        .unwrap();
    std::thread::sleep(Duration::from_millis(100));
    step(2);
    client
        .put(&ri::key("arm", ri::CMD_ESTOP), r#"{"from": "test"}"#)
        .unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let e = step(1);
    assert!(e.estopped && !e.moving, "{e:?}");
    client
        .put(&cmd, r#"{"id": 6, "r": 0.05, "theta": 0.0, "phi": 0.0}"#)
        .unwrap();
    std::thread::sleep(Duration::from_millis(100));
    let held = step(10);
    assert!(
        !held.moving && held.last_move.unwrap().id == 5,
        "ignored during the hold: {held:?}"
    );

    // Reset: the gripper home, the rope laid out again (here bent), time goes on.
    let r: ArmState = serde_json::from_slice(&q(ri::RESET, Some(br#"{"curvature": 1.0}"#))).unwrap();
    assert!(r.gripper.x == 0.0 && r.gripper.y == 0.0 && r.t >= held.t, "{r:?}");
    let rope: RopeDetection = serde_json::from_slice(&q(ri::ROPE, None)).unwrap();
    assert!(rope.points[9][1] > 0.3, "bent to the left: {:?}", rope.points[9]);
    let bad = client
        .query(
            &ri::key("arm", ri::RESET),
            Some(br#"{"curvature": 100.0}"#),
            Duration::from_secs(3),
        )
        .unwrap();
    assert!(bad.len() == 1 && !bad[0].ok, "an impossible start is an error reply");
    let bad = client
        .query(
            &ri::key("arm", ri::STEP),
            Some(br#"{"periods": 0}"#),
            Duration::from_secs(3),
        )
        .unwrap();
    assert!(bad.len() == 1 && !bad[0].ok);
}

#[test]
fn rope_scenario_files_set_any_parameter_and_mistakes_are_located() {
    let ok = sim::rope::parse_scenario(
        "cable.yaml",
        "name: stiff-cable\nrope: {length: 0.8, segments: 16, bend_stiffness: 0.05}\n",
    )
    .unwrap();
    assert_eq!(
        (ok.name.as_str(), ok.params.length, ok.params.segments),
        ("stiff-cable", 0.8, 16)
    );
    assert_eq!(ok.params.handle, 0.5, "the rest keep their defaults");
    let e = sim::rope::parse_scenario("cable.yaml", "name: c\nrope:\n  length: 1.0\n  stifness: 2\n").unwrap_err();
    assert!(e.starts_with("cable.yaml:4:") && e.contains("stifness"), "{e}");
    let e = sim::rope::parse_scenario("cable.yaml", "name: c\nrope:\n  length: 1.0\n  segments: 1\n").unwrap_err();
    assert!(e.starts_with("cable.yaml:4:3: error:") && e.contains("segments"), "{e}");
    assert!(e.contains("help:"), "{e}");
}

#[test]
fn a_real_time_rope_arm_runs_by_itself_and_finishes_a_move() {
    let port = free_port();
    let host = Bus::open(&BusOptions::listen_port(port)).unwrap();
    let spec = sim::rope::rope_world("rope-bent").expect("a shipped world");
    let sim = sim::rope::RopeSim::new(spec, 1).unwrap();
    let _server = sim::rope::RopeServer::start(&host, sim, "arm", ri::ClockMode::Realtime).unwrap();
    let client = Bus::open(&BusOptions::connect_to(format!("tcp/127.0.0.1:{port}"))).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let state = || -> ArmState {
        let r = client
            .query(&ri::key("arm", ri::STATE), None, Duration::from_secs(3))
            .unwrap();
        serde_json::from_slice(&r[0].payload).unwrap()
    };
    let s0 = state();
    client
        .put(
            &ri::key("arm", ri::CMD_MOVE),
            r#"{"id": 1, "r": 0.03, "theta": 0.0, "phi": 0.0}"#,
        )
        .unwrap();
    // 3 cm at a cosine profile peaking at 0.1 m/s: 0.47 s of robot time.
    let end = Instant::now() + Duration::from_secs(5);
    let mut s = state();
    while !s.last_move.is_some_and(|m| m.done) && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(50));
        s = state();
    }
    assert!(s.last_move.is_some_and(|m| m.done && !m.stopped), "{s:?}");
    assert!(
        s.seq > s0.seq + 20 && (s.gripper.x - 0.03).abs() < 1e-6,
        "{s0:?} -> {s:?}"
    );
}
