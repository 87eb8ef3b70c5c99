//! Helpers shared by the `sim` integration tests.

/// A TCP port on 127.0.0.1 that was free a moment ago.
pub fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// The `room` world served in lockstep as robot `base` on a fresh loopback
/// port: the host's session, the server, and a client connected to it.
#[allow(dead_code)] // each test file compiles this module; not all use it
pub fn served_room() -> (mission_bus::Bus, sim::Server, mission_bus::Bus) {
    use mission_bus::{Bus, BusOptions};
    let port = free_port();
    let host = Bus::open(&BusOptions::listen_port(port)).unwrap();
    let spec = sim::worlds::build("room", 1).unwrap();
    let server = sim::Server::start(&host, sim::Sim::new(spec), "base", robot_interface::ClockMode::Lockstep).unwrap();
    let client = Bus::open(&BusOptions::connect_to(format!("tcp/127.0.0.1:{port}"))).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(300));
    (host, server, client)
}

/// The `hand-baseline` world served in lockstep as robot `hand`, as
/// [`served_room`].
#[allow(dead_code)] // each test file compiles this module; not all use it
pub fn served_hand() -> (mission_bus::Bus, sim::hand::HandServer, mission_bus::Bus) {
    use mission_bus::{Bus, BusOptions};
    let port = free_port();
    let host = Bus::open(&BusOptions::listen_port(port)).unwrap();
    let sim = sim::hand::HandSim::new(sim::hand::hand_world("hand-baseline").expect("a shipped world"));
    let server = sim::hand::HandServer::start(&host, sim, "hand", robot_interface::ClockMode::Lockstep).unwrap();
    let client = Bus::open(&BusOptions::connect_to(format!("tcp/127.0.0.1:{port}"))).unwrap();
    std::thread::sleep(std::time::Duration::from_millis(300));
    (host, server, client)
}
