//! The web monitor under load: a run that publishes `--events` events
//! (default 50,000: eight `Sleep` branches reporting every 2 ms, over and
//! over) watched live by `mission web` and a headless chromium page.
//!
//! ```sh
//! cargo run -p mission-experiments --bin web-bench            # 50,000 events
//! cargo run -p mission-experiments --bin web-bench -- --events 10000
//! ```
//!
//! Prints the page's update rate (renders per second, per one-second
//! window while events stream), the time from an event's publication to
//! the page's DOM update (p50, p99, max), and the monitor process's memory.

use std::process::Stdio;
use std::time::{Duration, Instant};

use clap::Parser;
use mission_experiments::browser::{Browser, Web};
use mission_experiments::{free_port, mission_cmd};

#[derive(Debug, Parser)]
struct Args {
    /// Events the run publishes before it is aborted.
    #[arg(long, default_value_t = 50_000)]
    events: u64,
    /// Concurrent `Sleep` branches reporting feedback.
    #[arg(long, default_value_t = 8)]
    branches: usize,
    /// Seconds between two reports of one branch.
    #[arg(long, default_value_t = 0.002)]
    every: f64,
}

fn mission(branches: usize, every: f64) -> String {
    let mut b = String::new();
    for i in 0..branches {
        b.push_str(&format!(
            "        b{i}: {{skill: Sleep, params: {{seconds: 5.0, report_every: {every}}}}}\n"
        ));
    }
    format!(
        "version: 1\nname: load\nisolation: inline\noutcomes: [done]\nsuccess: [done]\ninitial: load\nstates:\n  load:\n    concurrent:\n      mode: all\n      branches:\n{b}      outcome_map: {{again: {{b0: done}}}}\n      otherwise: stop\n    transitions: {{again: load, stop: done}}\n"
    )
}

fn status_kb(pid: u32, field: &str) -> u64 {
    std::fs::read_to_string(format!("/proc/{pid}/status"))
        .unwrap_or_default()
        .lines()
        .find_map(|l| {
            l.strip_prefix(field)
                .map(|v| v.trim().trim_end_matches(" kB").trim().parse().unwrap_or(0))
        })
        .unwrap_or(0)
}

fn pct(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

fn main() {
    let args = Args::parse();
    let dir = tempfile::tempdir().expect("a temporary directory");
    let file = dir.path().join("load.yaml");
    std::fs::write(&file, mission(args.branches, args.every)).expect("mission written");
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let web = Web::start(&["--http", "127.0.0.1:0", "--connect", &endpoint]);
    let browser = Browser::start(1500, 950);
    browser.goto(&format!("{}?run=web-bench", web.url));
    let mut run = mission_cmd()
        .arg("run")
        .arg(&file)
        .args(["--run-id", "web-bench", "-q", "--listen", &endpoint, "--journal"])
        .arg(dir.path().join("load.jsonl"))
        .stdout(Stdio::null())
        .spawn()
        .expect("mission run starts");
    let end = Instant::now() + Duration::from_secs(30);
    while browser.js(
        "return window.monitor.synced && window.monitor.events.length > 0",
        Vec::new(),
    ) != true
    {
        if let Ok(Some(status)) = run.try_wait() {
            panic!("the load mission ended before the page saw it: {status}");
        }
        assert!(Instant::now() < end, "the page never showed the run");
        std::thread::sleep(Duration::from_millis(100));
    }
    let t0 = Instant::now();
    let mut last_print = Instant::now();
    let mut peak_rss = 0;
    loop {
        let n = browser
            .js("return window.monitor.events.length", Vec::new())
            .as_u64()
            .unwrap_or(0);
        peak_rss = peak_rss.max(status_kb(web.pid(), "VmRSS:"));
        if last_print.elapsed() > Duration::from_secs(2) {
            eprintln!("  {n} events on the page after {:.0} s", t0.elapsed().as_secs_f64());
            last_print = Instant::now();
        }
        if n >= args.events {
            break;
        }
        assert!(
            t0.elapsed() < Duration::from_secs(600),
            "the run never reached {} events",
            args.events
        );
        std::thread::sleep(Duration::from_millis(250));
    }
    let streamed = t0.elapsed().as_secs_f64();
    let page_end = browser
        .js("return Date.now()", Vec::new())
        .as_f64()
        .unwrap_or(f64::INFINITY);
    let out = mission_cmd()
        .args(["control", "web-bench", "abort", "--connect", &endpoint])
        .output()
        .expect("mission control");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let _ = run.wait();
    std::thread::sleep(Duration::from_millis(500));
    let stats = browser.js(
        "const s = window.monitor.stats; return {synced: s.syncedAt, lat: s.latencies, arr: s.arrivals, frames: s.frames, ms: s.renderMs, parts: s.parts, n: window.monitor.events.length};",
        Vec::new(),
    );
    let nums = |k: &str| -> Vec<f64> {
        stats[k]
            .as_array()
            .map(|a| a.iter().filter_map(serde_json::Value::as_f64).collect())
            .unwrap_or_default()
    };
    let mut lat = nums("lat");
    let mut arr = nums("arr");
    let synced = stats["synced"].as_f64().unwrap_or(0.0);
    let frames: Vec<f64> = nums("frames").into_iter().filter(|f| *f >= synced).collect();
    let mut ms = nums("ms");
    // Renders per one-second window while the events streamed.
    let (first, last) = (
        frames.first().copied().unwrap_or(0.0),
        frames.last().copied().unwrap_or(0.0),
    );
    let mut rates = Vec::new();
    let mut w = first;
    while w + 1000.0 <= last.min(page_end) {
        rates.push(frames.iter().filter(|f| **f >= w && **f < w + 1000.0).count() as f64);
        w += 1000.0;
    }
    let mut gaps: Vec<(f64, f64)> = frames
        .windows(2)
        .filter(|w| w[1] <= page_end)
        .map(|w| (w[1] - w[0], (w[0] - first) / 1000.0))
        .collect();
    gaps.sort_by(|a, b| b.0.total_cmp(&a.0));
    eprintln!(
        "longest gaps between page updates (ms, at s): {:?}",
        &gaps[..gaps.len().min(6)]
    );
    let rss = status_kb(web.pid(), "VmRSS:").max(peak_rss);
    let hwm = status_kb(web.pid(), "VmHWM:");
    let n = stats["n"].as_u64().unwrap_or(0);
    eprintln!("time per view over the run (ms): {}", stats["parts"]);
    println!("| measure | value |");
    println!("|---|---|");
    println!(
        "| events on the page | {n} ({:.0} events/s while streaming) |",
        n as f64 / streamed
    );
    println!(
        "| page updates per second (1 s windows) | min {:.0}, median {:.0} |",
        rates.iter().copied().fold(f64::INFINITY, f64::min),
        pct(&mut rates.clone(), 0.5)
    );
    println!(
        "| render time per update | p50 {:.1} ms, p99 {:.1} ms |",
        pct(&mut ms, 0.5),
        pct(&mut ms, 0.99)
    );
    println!(
        "| publication to DOM update ({} events) | p50 {:.0} ms, p99 {:.0} ms, max {:.0} ms |",
        lat.len(),
        pct(&mut lat, 0.5),
        pct(&mut lat, 0.99),
        lat.iter().copied().fold(0.0, f64::max)
    );
    println!(
        "| publication to the page's event handler | p50 {:.0} ms, p99 {:.0} ms |",
        pct(&mut arr, 0.5),
        pct(&mut arr, 0.99)
    );
    println!(
        "| monitor process memory | {:.1} MB resident (peak {:.1} MB) |",
        rss as f64 / 1024.0,
        hwm as f64 / 1024.0
    );
}
