//! Event delivery on loopback: from a transition in the runtime (the event's
//! timestamp, taken when the executor emits it) to its arrival in a monitor
//! in another OS process (this bench re-executes itself as that monitor).
//!
//! - `latency@1000/s`: a mission of `Sleep` states paced to about 1,000
//!   events/s for 3 s; prints p50, p99 and max one-way latency (both
//!   processes read the same system clock).
//! - `throughput`: a chain of `Noop` states emitting events as fast as the
//!   executor can; criterion times each run until the monitor has received
//!   the last event, and the bench prints events/s and events lost.
//!
//! Skills run inline (in the runtime process), so the figures are the
//! telemetry path's, not the skill hosts'.
//!
//! Run: `cargo build --release -p mission-plugin-example`, then
//! `cargo bench -p mission-runtime --bench telemetry`.

#[path = "common.rs"]
mod common;

use common::{chain, plugin};
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant, SystemTime};

use criterion::{Criterion, Throughput};
use mission_bus::{Bus as Net, BusOptions};
use mission_runtime::engine::events::{Bus, Event};
use mission_runtime::engine::executor::{Executor, RunOptions};
use mission_runtime::model::mission::{Mission, load_str};
use mission_runtime::net::remote::Telemetry;
use mission_runtime::plugins::plugin::{Registry, Search};

const ECHO_ENV: &str = "TELEMETRY_BENCH_MONITOR";
const RUN: &str = "bench-run";

/// The monitor process: records, per event, the one-way latency; answers
/// `bench/report` with what it saw since the last report.
#[derive(Default)]
struct Seen {
    count: u64,
    last_seq: Option<u64>,
    latencies_us: Vec<f64>,
    out_of_order: u64,
}

fn monitor_main(endpoint: &str) {
    let net = Net::open(&BusOptions::connect_to(endpoint)).expect("monitor connects");
    let seen = Arc::new(Mutex::new(Seen::default()));
    let s2 = seen.clone();
    let _sub = net
        .subscribe_with(&format!("missions/{RUN}/events"), move |m| {
            let now = SystemTime::now();
            if let Ok(e) = serde_json::from_slice::<Event>(&m.payload) {
                let lat = now.duration_since(e.time).map_or(0.0, |d| d.as_secs_f64() * 1e6);
                let mut s = s2.lock().unwrap();
                if s.last_seq.is_some_and(|l| e.seq != l + 1) {
                    s.out_of_order += 1;
                }
                s.count += 1;
                s.last_seq = Some(e.seq);
                s.latencies_us.push(lat);
            }
        })
        .expect("subscribe");
    let s3 = seen.clone();
    let _q = net
        .queryable("bench/report", move |_| {
            let mut s = s3.lock().unwrap();
            let r = serde_json::json!({"count": s.count, "last_seq": s.last_seq, "latencies_us": s.latencies_us, "out_of_order": s.out_of_order});
            *s = Seen::default();
            Ok(r.to_string().into_bytes())
        })
        .expect("queryable");
    let _t = net.declare_token("bench/monitor").expect("token");
    // Ends by itself when the bench process goes away.
    let alive = net.watch_liveliness("bench/parent", 4).expect("watch");
    let end = Instant::now() + Duration::from_secs(600);
    while Instant::now() < end {
        if let Some(s) = alive.recv_timeout(Duration::from_millis(200))
            && !s.put
        {
            break;
        }
    }
}

fn report(net: &Net) -> serde_json::Value {
    let r = net.query("bench/report", None, Duration::from_secs(5)).expect("report");
    serde_json::from_slice(&r.first().expect("monitor answers").payload).expect("report parses")
}

fn run_once(net: &Net, mission: &Mission, reg: &Registry) -> (Duration, u64) {
    let exec = Executor::new(
        mission,
        reg,
        Bus::new(Vec::new()),
        RunOptions {
            seed: 1,
            run_id: RUN.into(),
            ..RunOptions::default()
        },
    );
    let (tel, sink) = Telemetry::start(net, RUN, mission, exec.handle()).expect("telemetry");
    exec.bus().add(sink);
    let t0 = Instant::now();
    let summary = exec.run();
    let last = summary.events - 1;
    drop(exec);
    // Wait for the monitor to have the last event (or give up after 10 s).
    let end = Instant::now() + Duration::from_secs(10);
    let mut got = 0;
    let mut done = Duration::ZERO;
    let mut acc = Vec::new();
    while Instant::now() < end {
        let r = report(net);
        got += r["count"].as_u64().unwrap_or(0);
        if let Some(l) = r["latencies_us"].as_array() {
            acc.extend(l.iter().filter_map(serde_json::Value::as_f64));
        }
        assert_eq!(r["out_of_order"], 0, "events arrived out of order");
        if r["last_seq"].as_u64() == Some(last) || got > last {
            done = t0.elapsed();
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    tel.finish(Duration::ZERO);
    LAT.lock().unwrap().extend(acc);
    (done, (last + 1).saturating_sub(got))
}

static LAT: Mutex<Vec<f64>> = Mutex::new(Vec::new());

fn pct(v: &mut [f64], p: f64) -> f64 {
    v.sort_by(f64::total_cmp);
    v[((v.len() as f64 - 1.0) * p).round() as usize]
}

fn main() {
    common::allocator_as_binary();
    if let Ok(ep) = std::env::var(ECHO_ENV) {
        monitor_main(&ep);
        return;
    }
    let port = std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port();
    let ep = format!("tcp/127.0.0.1:{port}");
    let net = Net::open(&BusOptions::listen_port(port)).expect("session");
    let _parent = net.declare_token("bench/parent").expect("token");
    let mut child = std::process::Command::new(std::env::current_exe().unwrap())
        .env(ECHO_ENV, &ep)
        .spawn()
        .expect("monitor process");
    let end = Instant::now() + Duration::from_secs(20);
    while net
        .alive("bench/monitor", Duration::from_millis(200))
        .unwrap_or_default()
        .is_empty()
    {
        assert!(Instant::now() < end, "the monitor process did not come up");
    }
    std::thread::sleep(Duration::from_millis(300));
    // Inline skills: this bench measures event delivery, not the pipe to
    // a skill host (benches/executor.rs times that; hosted, a Noop chain
    // emits about 25 k events/s, which would be all this bench saw).
    let reg = Registry::load_with(
        &Search {
            paths: vec![plugin()],
            workspace: false,
        },
        mission_runtime::plugins::plugin::Isolation::Inline,
    );
    report(&net);

    // Paced: Sleep 1.8 ms per state, two events per state (enter, exit).
    let paced = load_str(
        Path::new("paced.yaml"),
        &chain("Sleep", "{seconds: 0.0018, report_every: 10}", 1500),
        Some(&reg),
    )
    .expect("paced mission")
    .mission;
    LAT.lock().unwrap().clear();
    let t0 = Instant::now();
    let (_, lost) = run_once(&net, &paced, &reg);
    let wall = t0.elapsed().as_secs_f64();
    let mut lat = std::mem::take(&mut *LAT.lock().unwrap());
    let n = lat.len();
    println!(
        "latency@~{:.0}/s: {n} events, lost {lost}, p50 {:.0} us, p99 {:.0} us, max {:.0} us",
        n as f64 / wall,
        pct(&mut lat, 0.5),
        pct(&mut lat, 0.99),
        pct(&mut lat, 1.0)
    );

    // Flat out.
    const STATES: usize = 20_000;
    let flat = load_str(Path::new("flat.yaml"), &chain("Noop", "{}", STATES), Some(&reg))
        .expect("flat")
        .mission;
    let mut c = Criterion::default().sample_size(10).configure_from_args();
    let mut g = c.benchmark_group("telemetry");
    // enter + exit per state, plus started/finished.
    g.throughput(Throughput::Elements(2 * STATES as u64 + 2));
    let lost_total = Arc::new(Mutex::new(0u64));
    let lt = lost_total.clone();
    g.bench_function("throughput", |b| {
        b.iter_custom(|iters| {
            let mut total = Duration::ZERO;
            for _ in 0..iters {
                let (d, lost) = run_once(&net, &flat, &reg);
                *lt.lock().unwrap() += lost;
                total += d;
            }
            total
        })
    });
    g.finish();
    let mut lat = std::mem::take(&mut *LAT.lock().unwrap());
    println!(
        "throughput runs: events lost in total {}, latency under full load p50 {:.0} us, p99 {:.0} us",
        lost_total.lock().unwrap(),
        pct(&mut lat, 0.5),
        pct(&mut lat, 0.99)
    );
    c.final_summary();
    drop(_parent);
    let _ = child.wait();
}
