//! The web monitor in a real browser (headless chromium over WebDriver)
//! against real `mission run`s of `missions/namo.yaml`: the page lists the
//! run, highlights the states the journal says are active, plots declared
//! feedback, pauses the run from its button (journaled as a command from
//! the web monitor), and replays the journal with the same states at the
//! same times. Plus the server's security rules, over plain HTTP.
//!
//! `MISSION_WEB_SCREENSHOTS=docs cargo test -p mission-e2e --test web`
//! writes the screenshots of docs/monitoring.md (`web-live.png`, `web-replay.png`).

use std::io::{Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::Stdio;
use std::time::{Duration, Instant};

use mission_e2e::{Proc, free_port, mission_cmd, root};
use mission_experiments::browser::{Browser, PAGE_ACTIVE, Web, active_after_each};
use mission_runtime::engine::events::{Event, Kind, read_journal};

fn journal(path: &Path) -> Vec<Event> {
    read_journal(path).unwrap_or_default()
}

fn wait_journal(path: &Path, what: &str, ok: impl Fn(&[Event]) -> bool) -> Vec<Event> {
    let end = Instant::now() + Duration::from_secs(60);
    loop {
        let ev = journal(path);
        if ok(&ev) {
            return ev;
        }
        assert!(
            Instant::now() < end,
            "timed out waiting for {what} in {}",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn shots() -> Option<PathBuf> {
    std::env::var_os("MISSION_WEB_SCREENSHOTS").map(|d| root().join(d))
}

/// Checks every (seq, active) the page showed against the journal.
fn matches_journal(samples: &[(u64, Vec<String>)], events: &[Event]) {
    let reference = active_after_each(events);
    for (seq, active) in samples {
        if *seq == u64::MAX {
            assert!(
                active.is_empty(),
                "nothing is active before the first event: {active:?}"
            );
            continue;
        }
        let r = reference
            .iter()
            .find(|(s, _, _)| s == seq)
            .unwrap_or_else(|| panic!("the page showed seq {seq}, which the journal does not have"));
        assert_eq!(
            &r.2, active,
            "the page's active states at seq {seq} differ from the journal's"
        );
    }
}

fn sample(b: &Browser) -> (u64, Vec<String>) {
    let v = b.js(PAGE_ACTIVE, Vec::new());
    let seq = v[0].as_i64().unwrap_or(-1);
    let active = v[1]
        .as_array()
        .map(|a| a.iter().filter_map(|x| x.as_str().map(str::to_owned)).collect())
        .unwrap_or_default();
    (u64::try_from(seq).unwrap_or(u64::MAX), active)
}

#[test]
fn the_page_follows_a_live_namo_run_and_its_buttons_pause_and_abort_it() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("live.jsonl");
    let port = free_port();
    let endpoint = format!("tcp/127.0.0.1:{port}");
    let web = Web::start(&["--http", "127.0.0.1:0", "--connect", &endpoint, "--control"]);
    let browser = Browser::start(1500, 950);
    browser.goto(&format!("{}?run=web-live", web.url));
    // Real time, so a person (here WebDriver) has time to press buttons.
    let run = mission_cmd()
        .args([
            "run",
            "missions/namo.yaml",
            "--run-id",
            "web-live",
            "--sim-clock",
            "realtime",
            "-q",
        ])
        .args(["--listen", &endpoint, "--journal"])
        .arg(&path)
        .stdout(Stdio::null())
        .spawn()
        .expect("mission run starts");
    let mut run = Proc(run);
    // Follow it until the robot drives (NavToPt's declared feedback plotted).
    let mut samples = Vec::new();
    let end = Instant::now() + Duration::from_secs(60);
    let mut listed = false;
    loop {
        listed = listed
            || browser.js(
                "return document.querySelector('#runs li[data-run=\"web-live\"]') !== null",
                Vec::new(),
            ) == true;
        let s = sample(&browser);
        let driving = s.1.iter().any(|p| p.ends_with("/nav_to_pt"));
        samples.push(s);
        let points = browser.js(
            "const c = document.querySelector('[data-chart=\"NavToPt.base\"]'); return c ? Number(c.dataset.points) : 0;",
            Vec::new(),
        );
        if driving && points.as_u64().unwrap_or(0) >= 3 {
            break;
        }
        assert!(
            Instant::now() < end,
            "the page never showed NavToPt driving with plotted feedback"
        );
        std::thread::sleep(Duration::from_millis(40));
    }
    assert!(listed, "the run is in the list of runs");
    let on_map = browser.js(
        "return Number(document.getElementById('map').dataset.points || 0)",
        Vec::new(),
    );
    assert!(
        on_map.as_u64().unwrap_or(0) >= 1,
        "the robot's path is drawn on the map"
    );
    if let Some(d) = shots() {
        browser.screenshot(&d.join("web-live.png"));
    }

    // Pause from the page: the journal says who paused it.
    browser.wait_for(
        "the pause button",
        Duration::from_secs(10),
        "const b = document.getElementById('btn-pause'); return !document.getElementById('controls').hidden && !b.disabled",
    );
    browser.click("#btn-pause");
    let ev = wait_journal(&path, "paused", |ev| ev.iter().any(|e| e.event == Kind::Paused));
    let cmd = ev
        .iter()
        .find(|e| e.event == Kind::Command && e.message.as_deref() == Some("pause"))
        .expect("the pause command is journaled");
    assert!(
        cmd.from.as_deref() == Some("anonymous")
            && cmd.claimed.as_deref().is_some_and(|f| f.starts_with("web monitor ")),
        "journaled as from the web monitor: {cmd:?}"
    );
    browser.wait_for(
        "the paused badge",
        Duration::from_secs(10),
        "return document.getElementById('badge').textContent === 'paused'",
    );
    // While paused, the robot does not drive: no feedback is journaled.
    std::thread::sleep(Duration::from_millis(800));
    let during = journal(&path);
    std::thread::sleep(Duration::from_millis(800));
    let later = journal(&path);
    let feedback = |ev: &[Event]| ev.iter().filter(|e| e.event == Kind::SkillFeedback).count();
    assert_eq!(
        feedback(&during),
        feedback(&later),
        "no skill made progress while paused"
    );

    browser.click("#btn-resume");
    wait_journal(&path, "resumed", |ev| ev.iter().any(|e| e.event == Kind::Resumed));
    for _ in 0..10 {
        samples.push(sample(&browser));
        std::thread::sleep(Duration::from_millis(50));
    }

    // Abort needs a confirmation.
    browser.click("#btn-abort");
    browser.wait_for(
        "the confirmation",
        Duration::from_secs(5),
        "return !document.getElementById('confirm').hidden",
    );
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        !journal(&path)
            .iter()
            .any(|e| e.event == Kind::Command && e.message.as_deref() == Some("abort")),
        "abort is not sent before it is confirmed"
    );
    browser.click("#confirm-yes");
    let ev = wait_journal(&path, "the end of the run", |ev| {
        ev.iter().any(|e| e.event == Kind::MissionFinished)
    });
    let done = ev.iter().find(|e| e.event == Kind::MissionFinished).unwrap();
    assert_eq!(done.outcome.as_deref(), Some("aborted"), "{done:?}");
    let status = run.0.wait().expect("the run ends");
    assert_eq!(status.code(), Some(1), "an aborted run is a failure");
    browser.wait_for(
        "the final outcome",
        Duration::from_secs(10),
        "return document.getElementById('badge').textContent === 'aborted'",
    );
    samples.push(sample(&browser));

    // Every highlight the page showed is the journal's at that seq, and it
    // moved with the run.
    let ev = journal(&path);
    matches_journal(&samples, &ev);
    let distinct: std::collections::BTreeSet<&Vec<String>> = samples.iter().map(|s| &s.1).collect();
    assert!(distinct.len() >= 3, "the highlight followed the run: {distinct:?}");
    let last = samples.last().unwrap();
    assert_eq!(
        last.0,
        ev.last().unwrap().seq,
        "the page ends on the journal's last event"
    );
}

#[test]
fn a_replayed_journal_shows_the_same_states_at_the_same_times() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("namo.jsonl");
    let out = mission_cmd()
        .args(["run", "missions/namo.yaml", "--run-id", "web-replay", "-q"])
        .args(["--listen", &format!("tcp/127.0.0.1:{}", free_port()), "--journal"])
        .arg(&path)
        .output()
        .expect("mission run");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let events = journal(&path);
    let reference = active_after_each(&events);
    let web = Web::start(&["--http", "127.0.0.1:0", "--journal", path.to_str().unwrap()]);
    let browser = Browser::start(1500, 950);
    browser.goto(&format!("{}?run=web-replay", web.url));
    browser.wait_for("the journal", Duration::from_secs(30), "return window.monitor.synced");
    let bars = browser.wait_for(
        "the timeline",
        Duration::from_secs(10),
        "return document.querySelectorAll('#timeline rect.bar').length",
    );
    let entered = events.iter().filter(|e| e.event == Kind::StateEntered).count();
    assert_eq!(bars.as_u64(), Some(entered as u64), "one bar per state visit");
    assert!(
        browser.js("return document.querySelector('#controls').hidden", Vec::new()) == true,
        "a journal has no controls"
    );

    // Seek to moments inside every state visit and check the highlight.
    let total = events.last().unwrap().elapsed;
    let mut checked = 0;
    for i in (0..reference.len()).step_by((reference.len() / 25).max(1)) {
        let (seq, t, active) = &reference[i];
        // The moment just after this event (before the next one).
        let next = reference.get(i + 1).map_or(total, |r| r.1);
        if next <= *t {
            continue;
        }
        let at = (t + next) / 2.0;
        browser.js("window.monitor.seek(arguments[0])", vec![serde_json::json!(at)]);
        let shown = browser.wait_for(
            "the page to reach the time",
            Duration::from_secs(5),
            &format!(
                "const s = Number(document.getElementById('graph').dataset.seq); return s === {seq} ? s + 1 : null"
            ),
        );
        assert_eq!(shown.as_u64(), Some(seq + 1));
        let (_, page) = sample(&browser);
        assert_eq!(&page, active, "at t = {at:.3} s (after seq {seq})");
        checked += 1;
    }
    assert!(checked >= 10, "only {checked} moments checked");

    // The slider is the same seek, and play advances the clock.
    browser.js(
        "const s = document.getElementById('slider'); s.value = '500'; s.dispatchEvent(new Event('input'));",
        Vec::new(),
    );
    let half = total / 2.0;
    let seq_half = reference.iter().rev().find(|r| r.1 <= half).unwrap().0;
    browser.wait_for(
        "the slider's time",
        Duration::from_secs(5),
        &format!("return Number(document.getElementById('graph').dataset.seq) === {seq_half}"),
    );
    if let Some(d) = shots() {
        browser.screenshot(&d.join("web-replay.png"));
    }
    browser.js("document.getElementById('speed').value = '50'", Vec::new());
    browser.click("#play");
    browser.wait_for(
        "play to reach the end",
        Duration::from_secs(20),
        &format!(
            "return Number(document.getElementById('graph').dataset.seq) === {}",
            events.last().unwrap().seq
        ),
    );
}

// ------------------------------------------------------------- security

fn http(addr: &str, request: &str) -> (u16, String) {
    let mut s = TcpStream::connect(addr).expect("connect");
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    s.write_all(request.as_bytes()).unwrap();
    let mut out = String::new();
    let _ = s.read_to_string(&mut out);
    let code = out.split(' ').nth(1).and_then(|c| c.parse().ok()).unwrap_or(0);
    (code, out)
}

fn get(addr: &str, path: &str, extra: &str) -> u16 {
    http(
        addr,
        &format!("GET {path} HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n{extra}\r\n"),
    )
    .0
}

fn small_journal(dir: &Path) -> PathBuf {
    let path = dir.join("small.jsonl");
    let out = mission_cmd()
        .args([
            "run",
            "missions/demo.yaml",
            "--run-id",
            "web-small",
            "-q",
            "--isolation",
            "inline",
        ])
        .args(["--listen", &format!("tcp/127.0.0.1:{}", free_port()), "--journal"])
        .arg(&path)
        .output()
        .expect("mission run");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    path
}

#[test]
fn off_loopback_every_request_needs_the_token() {
    let dir = tempfile::tempdir().unwrap();
    let j = small_journal(dir.path());
    let out = mission_cmd()
        .args([
            "web",
            "--http",
            "127.0.0.2:0",
            "--journal",
            j.to_str().unwrap(),
            "--exit-after",
            "1s",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--allow-remote"), "{err}");

    let web = Web::start(&[
        "--http",
        "127.0.0.2:0",
        "--allow-remote",
        "--token",
        "s3cret",
        "--journal",
        j.to_str().unwrap(),
    ]);
    let addr = web
        .url
        .trim_start_matches("http://")
        .split('/')
        .next()
        .unwrap()
        .to_owned();
    assert!(web.url.ends_with("/?token=s3cret"), "{}", web.url);
    for path in ["/", "/app.js", "/api/runs", "/api/runs/web-small/events"] {
        assert_eq!(get(&addr, path, ""), 401, "{path} without the token");
        assert_eq!(
            get(&addr, &format!("{path}?token=wrong"), ""),
            401,
            "{path} with a wrong token"
        );
    }
    assert_eq!(get(&addr, "/api/runs?token=s3cret", ""), 200);
    assert_eq!(get(&addr, "/api/runs", "Authorization: Bearer s3cret\r\n"), 200);
    assert_eq!(get(&addr, "/?token=s3cret", ""), 200);

    // A generated token when none is given.
    let web2 = Web::start(&[
        "--http",
        "127.0.0.3:0",
        "--allow-remote",
        "--journal",
        j.to_str().unwrap(),
    ]);
    let token = web2.url.split("token=").nth(1).unwrap_or("");
    assert!(token.len() >= 32, "a long random token: {}", web2.url);
}

#[test]
fn without_control_there_is_no_control_endpoint() {
    let dir = tempfile::tempdir().unwrap();
    let j = small_journal(dir.path());
    let body = r#"{"command":"abort"}"#;
    let post = |addr: &str, kind: &str| {
        http(
            addr,
            &format!(
                "POST /api/runs/web-small/control HTTP/1.1\r\nHost: {addr}\r\nContent-Type: {kind}\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
                body.len()
            ),
        )
    };
    let web = Web::start(&["--http", "127.0.0.1:0", "--journal", j.to_str().unwrap()]);
    let addr = web.url.trim_start_matches("http://").trim_end_matches('/').to_owned();
    assert_eq!(
        post(&addr, "application/json").0,
        404,
        "no control endpoint without --control"
    );
    let (_, info) = http(
        &addr,
        &format!("GET /api/info HTTP/1.1\r\nHost: {addr}\r\nConnection: close\r\n\r\n"),
    );
    assert!(info.contains("\"control\":false"), "{info}");
    // A page on another site cannot reach it through a rebinding host name.
    assert_eq!(get(&addr, "/api/runs", "").min(200), 200);
    let (code, _) = http(
        &addr,
        "GET /api/runs HTTP/1.1\r\nHost: evil.example:80\r\nConnection: close\r\n\r\n",
    );
    assert_eq!(code, 421);

    let web = Web::start(&["--http", "127.0.0.1:0", "--journal", j.to_str().unwrap(), "--control"]);
    let addr = web.url.trim_start_matches("http://").trim_end_matches('/').to_owned();
    assert_eq!(
        post(&addr, "text/plain").0,
        415,
        "a cross-site form cannot send commands"
    );
    let (code, text) = post(&addr, "application/json");
    assert_eq!(code, 409, "a journal cannot be commanded: {text}");
}
