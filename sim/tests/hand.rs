//! The hand world served over zenoh: its info and state messages, tendon
//! commands clamped, garbage counted and not obeyed, a non-finite force
//! slack, and an e-stop that slackens both tendons at once and holds.

use std::time::{Duration, Instant};

use mission_bus::{Bus, BusOptions};
use robot_interface::{self as ri, HandInfo, HandState, Objects};
use sim::hand::{HandServer, HandSim, hand_world};

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

#[test]
fn the_hand_is_served_and_obeys_the_rules() {
    let port = free_port();
    let host = Bus::open(&BusOptions::listen_port(port)).unwrap();
    let sim = HandSim::new(hand_world("hand-baseline").expect("a shipped world"));
    let server = HandServer::start(&host, sim, "hand", ri::ClockMode::Lockstep).unwrap();
    let client = Bus::open(&BusOptions::connect_to(format!("tcp/127.0.0.1:{port}"))).unwrap();
    std::thread::sleep(Duration::from_millis(300));
    let q = |k: &str, p: Option<&[u8]>| {
        let r = client.query(&ri::key("hand", k), p, Duration::from_secs(3)).unwrap();
        assert!(r.len() == 1 && r[0].ok, "{k}: {r:?}");
        r[0].payload.clone()
    };
    let info: HandInfo = serde_json::from_slice(&q(ri::INFO, None)).unwrap();
    assert_eq!((info.kind.as_str(), info.period), ("bata_hand", 0.01));
    assert_eq!(info.hand.links, [0.04214, 0.03714, 0.03451]);
    let goal = info.goal.expect("the task's goal");
    let objects: Objects = serde_json::from_slice(&q(ri::OBJECTS, None)).unwrap();
    let start = &objects.objects[0];
    assert!(
        start.pose.x < -0.01 && (goal[0] + start.pose.x).abs() < 1e-9,
        "goal mirrors the start"
    );
    let s0: HandState = serde_json::from_slice(&q(ri::STATE, None)).unwrap();
    assert!(s0.contacts.right[2] && s0.contacts.left[2], "starts pinched: {s0:?}");

    let cmd = ri::key("hand", ri::CMD_TENDONS);
    client.put(&cmd, r#"{"right": "hard"}"#).unwrap();
    client.put(&cmd, "not json").unwrap();
    client.put(&cmd, r#"{"right": -25.0, "left": 3.0}"#).unwrap();
    let end = Instant::now() + Duration::from_secs(3);
    while server.bad_messages() < 2 && Instant::now() < end {
        std::thread::sleep(Duration::from_millis(10));
    }
    assert_eq!(server.bad_messages(), 2);
    std::thread::sleep(Duration::from_millis(100));
    let s1: HandState = serde_json::from_slice(&q(ri::STEP, Some(br#"{"periods": 5}"#))).unwrap();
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
    let held: HandState = serde_json::from_slice(&q(ri::STEP, Some(br#"{"periods": 10}"#))).unwrap();
    assert_eq!(
        (held.tendons.right, held.tendons.left),
        (0.0, 0.0),
        "ignored during the hold"
    );
}
