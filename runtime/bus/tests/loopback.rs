//! The shipped default configuration keeps zenoh on loopback: scouting and
//! gossip are off, and the sockets a session really opens are all bound to
//! 127.0.0.1 (no UDP at all, so no multicast).

use std::collections::HashSet;
use std::time::Duration;

use mission_bus::{Bus, BusOptions, DEFAULT_CONFIG, check_endpoint};

fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

fn json(config: &mission_bus::Config, key: &str) -> serde_json::Value {
    serde_json::from_str(&config.get_json(key).unwrap()).unwrap()
}

#[test]
fn shipped_default_has_scouting_and_gossip_off_and_loopback_endpoints() {
    let config = mission_bus::Config::from_json5(DEFAULT_CONFIG).unwrap();
    assert_eq!(json(&config, "mode"), "peer");
    assert_eq!(json(&config, "scouting/multicast/enabled"), false);
    assert_eq!(json(&config, "scouting/gossip/enabled"), false);
    assert_eq!(
        json(&config, "listen/endpoints"),
        serde_json::json!(["tcp/127.0.0.1:7447"])
    );
    assert_eq!(json(&config, "connect/endpoints"), serde_json::json!([]));
    assert_eq!(json(&config, "timestamping/enabled")["peer"], true);
    assert_eq!(json(&config, "transport/link/tx/lease"), 2000);
}

/// Socket inodes this process holds open.
fn own_socket_inodes() -> HashSet<String> {
    std::fs::read_dir("/proc/self/fd")
        .unwrap()
        .filter_map(|e| std::fs::read_link(e.ok()?.path()).ok())
        .filter_map(|l| {
            let l = l.to_string_lossy().into_owned();
            l.strip_prefix("socket:[")?.strip_suffix(']').map(str::to_string)
        })
        .collect()
}

/// (table, local address hex) of every socket of this process in /proc/net.
fn own_sockets() -> Vec<(String, String)> {
    let inodes = own_socket_inodes();
    let mut out = Vec::new();
    for table in ["tcp", "tcp6", "udp", "udp6", "raw", "raw6"] {
        let Ok(text) = std::fs::read_to_string(format!("/proc/net/{table}")) else {
            continue;
        };
        for line in text.lines().skip(1) {
            let f: Vec<&str> = line.split_whitespace().collect();
            if f.len() > 9 && inodes.contains(f[9]) {
                out.push((table.to_string(), f[1].to_string()));
            }
        }
    }
    out
}

#[test]
fn a_default_session_opens_sockets_on_127_0_0_1_only() {
    let before = own_sockets();
    let port = free_port();
    let a = Bus::open(&BusOptions::listen_port(port)).unwrap();
    let b = Bus::open(&BusOptions::connect_to(format!("tcp/127.0.0.1:{port}"))).unwrap();
    // Exchange something so every lazily opened socket exists.
    let sub = a.subscribe("test/loopback", 4).unwrap();
    std::thread::sleep(Duration::from_millis(200));
    b.put("test/loopback", b"x".to_vec()).unwrap();
    assert!(sub.recv_timeout(Duration::from_secs(5)).is_some());
    std::thread::sleep(Duration::from_millis(300));
    let after: Vec<_> = own_sockets().into_iter().filter(|s| !before.contains(s)).collect();
    assert!(!after.is_empty(), "the sessions should hold sockets");
    for (table, local) in &after {
        assert_eq!(table, "tcp", "only TCP sockets are allowed, found {table} {local}");
        // 0100007F is 127.0.0.1 in /proc's little-endian hex.
        assert!(local.starts_with("0100007F:"), "socket bound outside loopback: {local}");
    }
    drop(b);
    drop(a);
}

#[test]
fn malformed_endpoints_are_refused() {
    // (Wildcard addresses are refused too, by check_endpoint; they never
    // appear in tests, by the network rule.)
    for bad in ["127.0.0.1:7447", "tcp/127.0.0.1", "tcp/127.0.0.1:x"] {
        assert!(check_endpoint(bad).is_err(), "{bad} accepted");
    }
    check_endpoint("tcp/127.0.0.1:7447").unwrap();
    let e = Bus::open(&BusOptions::connect_to("tcp/127.0.0.1")).unwrap_err();
    assert!(e.to_string().contains("missing :PORT"), "{e}");
}

#[test]
fn connecting_to_nobody_is_a_clear_error() {
    let port = free_port();
    let e = Bus::open(&BusOptions::connect_to(format!("tcp/127.0.0.1:{port}"))).unwrap_err();
    assert!(e.to_string().contains(&port.to_string()), "{e}");
}

/// A 1 MiB bad request to a queryable whose error quotes it (as the
/// runtime's control queryable did: ``unknown command `...` ``) gets a short
/// error reply, not its own megabyte back.
#[test]
fn error_replies_quote_only_a_short_prefix_of_the_request() {
    let port = free_port();
    let server = Bus::open(&BusOptions::listen_port(port)).unwrap();
    let _q = server
        .queryable("t/echo", |req| {
            Err(format!("unknown command `{}`", String::from_utf8_lossy(&req.payload)))
        })
        .unwrap();
    let client = Bus::open(&BusOptions::connect_to(format!("tcp/127.0.0.1:{port}"))).unwrap();
    std::thread::sleep(Duration::from_millis(200));
    let big = "é".repeat(512 * 1024);
    let replies = client
        .query("t/echo", Some(big.as_bytes()), Duration::from_secs(5))
        .unwrap();
    assert_eq!(replies.len(), 1);
    let r = &replies[0];
    assert!(!r.ok);
    assert!(
        r.payload.len() <= mission_bus::MAX_ERROR_REPLY,
        "{} bytes",
        r.payload.len()
    );
    let text = String::from_utf8(r.payload.clone()).expect("cut at a character boundary");
    assert!(
        text.starts_with("unknown command `éé") && text.ends_with("(cut)"),
        "{text}"
    );
    // A short error is sent whole.
    let replies = client.query("t/echo", Some(b"jump"), Duration::from_secs(5)).unwrap();
    assert_eq!(String::from_utf8_lossy(&replies[0].payload), "unknown command `jump`");
}
