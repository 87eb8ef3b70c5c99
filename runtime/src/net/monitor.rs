//! `mission monitor`: a live, line-oriented view of a run on another
//! process or machine, that proves it lost nothing.
//!
//! It subscribes to the run's events, fetches everything it missed from the
//! run's `history` queryable (so it can join late), and whenever a gap shows
//! (a sequence number skipped because this monitor fell behind and its queue
//! overflowed) it counts it and fills it from the history again. The
//! runtime never waits for a monitor: a slow monitor only loses its own
//! queue.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use mission_bus::{BadMessages, Bus as Net};
use serde_json::Value;

use crate::engine::events::{Event, Kind, format_event};
use crate::net::remote::{self, key};

/// What to watch and how.
#[derive(Debug, Clone)]
pub struct MonitorOptions {
    /// The run id; `None`: the only run visible.
    pub run: Option<String>,
    /// Write every event, in order, as JSON Lines (like the journal).
    pub record: Option<PathBuf>,
    /// How long to wait for the run to appear.
    pub wait: Duration,
    /// Print the event stream (else only the summary).
    pub print: bool,
    /// Queue size for incoming events (a smaller queue loses its view
    /// sooner and resynchronises).
    pub queue: usize,
    /// Time spent on each event after applying it: stands in for a slow
    /// terminal or a slow link in tests (zero in `mission monitor`).
    pub delay: Duration,
    /// How long the run's liveliness token may be gone (a router
    /// restarting) before the run counts as lost; when it comes back
    /// within it, what was missed is filled from the run's history.
    pub reconnect: Duration,
}

/// What a monitor saw.
#[derive(Debug, Clone, Default)]
pub struct MonitorReport {
    /// The run watched.
    pub run: String,
    /// Events applied, in order, from 0.
    pub events: u64,
    /// Last seq applied.
    pub last_seq: Option<u64>,
    /// Gaps detected (each filled from the history).
    pub gaps: u64,
    /// The run's final outcome, if it finished while watched.
    pub outcome: Option<String>,
    /// True when the run's liveliness token disappeared for longer than
    /// [`MonitorOptions::reconnect`].
    pub liveliness_lost: bool,
    /// Times the token came back after it had gone (the gap filled).
    pub reconnections: u64,
    /// The blackboard as the events describe it.
    pub blackboard: BTreeMap<String, Value>,
    /// Messages that did not parse.
    pub bad_messages: u64,
}

struct View {
    report: MonitorReport,
    expected: u64,
    record: Option<std::io::BufWriter<std::fs::File>>,
    print: bool,
}

impl View {
    fn apply(&mut self, e: &Event) {
        if e.seq < self.expected {
            return;
        }
        self.expected = e.seq + 1;
        self.report.events += 1;
        self.report.last_seq = Some(e.seq);
        match e.event {
            Kind::BlackboardSet => {
                if let (Some(k), Some(v)) = (&e.key, &e.value) {
                    self.report.blackboard.insert(k.clone(), v.clone());
                }
            }
            Kind::MissionFinished => self.report.outcome = e.outcome.clone(),
            _ => {}
        }
        if let Some(w) = &mut self.record
            && let Ok(line) = serde_json::to_string(e)
        {
            let _ = writeln!(w, "{line}");
        }
        if self.print
            && let Some(line) = format_event(e, false)
        {
            println!("{line}");
        }
    }
}

/// Draws the machine tree of a snapshot, marking active states.
pub fn render_tree(snapshot: &Value) -> String {
    let active: Vec<&str> = snapshot["active"]
        .as_array()
        .map(|a| a.iter().filter_map(Value::as_str).collect())
        .unwrap_or_default();
    let mut out = String::new();
    fn walk(m: &Value, depth: usize, active: &[&str], out: &mut String) {
        for s in m["states"].as_array().into_iter().flatten() {
            let path = s["path"].as_str().unwrap_or("");
            let on = active.iter().any(|a| *a == path || a.starts_with(&format!("{path}/")));
            let what = s["skill"].as_str().map(|k| format!(" ({k})")).unwrap_or_default();
            out.push_str(&format!(
                "{}{} {}{what}\n",
                "  ".repeat(depth),
                if on { ">" } else { " " },
                s["name"].as_str().unwrap_or("")
            ));
            if s["machine"].is_object() {
                walk(&s["machine"], depth + 1, active, out);
            }
        }
    }
    out.push_str(&format!("{}\n", snapshot["mission"].as_str().unwrap_or("?")));
    walk(&snapshot["machine"], 1, &active, &mut out);
    out
}

fn find_run(net: &Net, run: Option<&str>, wait: Duration) -> Result<String, String> {
    let end = Instant::now() + wait;
    loop {
        let runs = remote::list_runs(net, Duration::from_millis(300)).map_err(|e| e.to_string())?;
        match run {
            Some(r) if runs.iter().any(|x| x == r) => return Ok(r.to_string()),
            None if runs.len() == 1 => return Ok(runs[0].clone()),
            None if runs.len() > 1 => {
                return Err(format!("several runs are visible, name one: {}", runs.join(", ")));
            }
            _ => {}
        }
        if Instant::now() >= end {
            return Err(match run {
                Some(r) => format!(
                    "run `{r}` is not visible on {} (runs visible: {})",
                    net.endpoints(),
                    if runs.is_empty() {
                        "none".into()
                    } else {
                        runs.join(", ")
                    }
                ),
                None => format!("no run is visible on {}", net.endpoints()),
            });
        }
        std::thread::sleep(Duration::from_millis(100));
    }
}

/// The status line for the newest status received since the last call
/// (none when nothing new came or no skill reports feedback).
pub fn status_line(status: &mission_bus::Latest) -> Option<String> {
    let s = status.take()?;
    let v = serde_json::from_slice::<Value>(&s.payload).ok()?;
    v["feedback"].as_object().filter(|f| !f.is_empty())?;
    Some(format!("   status: active {} feedback {}", v["active"], v["feedback"]))
}

impl View {
    /// The view of `run`, recording to `opts.record` when given.
    fn new(run: &str, opts: &MonitorOptions) -> Result<Self, String> {
        let record = match &opts.record {
            Some(p) => Some(std::io::BufWriter::new(
                std::fs::File::create(p).map_err(|e| format!("{}: {e}", p.display()))?,
            )),
            None => None,
        };
        Ok(Self {
            report: MonitorReport {
                run: run.to_owned(),
                ..MonitorReport::default()
            },
            expected: 0,
            record,
            print: opts.print,
        })
    }

    /// Takes what is still queued (the run may have ended with events in
    /// flight), flushes the record and prints the summary.
    fn finish(&mut self, events: &mission_bus::Subscription, bad_messages: u64) {
        let view = self;
        let run = view.report.run.clone();
        while let Some(s) = events.try_recv() {
            if let Ok(e) = serde_json::from_slice::<Event>(&s.payload) {
                view.apply(&e);
            }
        }
        view.report.bad_messages = bad_messages;
        if let Some(w) = &mut view.record {
            let _ = w.flush();
        }
        let r = &view.report;
        println!(
            "== run {run}: {} events (seq 0..={}), {} gap(s) filled, outcome {}",
            r.events,
            r.last_seq.map_or("-".into(), |s| s.to_string()),
            r.gaps,
            r.outcome.as_deref().unwrap_or("unknown (not finished)")
        );
    }
}

/// Watches a run until it finishes or its liveliness token goes away.
pub fn monitor(net: &Net, opts: &MonitorOptions) -> Result<MonitorReport, String> {
    let run = find_run(net, opts.run.as_deref(), opts.wait)?;
    let events = net
        .subscribe(&key(&run, "events"), opts.queue)
        .map_err(|e| e.to_string())?;
    let alive = net
        .watch_liveliness(&key(&run, "alive"), 16)
        .map_err(|e| e.to_string())?;
    // Only the newest status counts: a queue read once a second would show
    // an ever older backlog of a 10 Hz stream.
    let status = net.latest(&key(&run, "status")).map_err(|e| e.to_string())?;
    let bad = BadMessages::default();
    let mut view = View::new(&run, opts)?;
    let timeout = Duration::from_secs(3);
    if let Ok(snap) = remote::snapshot(net, &run, timeout)
        && opts.print
    {
        println!("== run {run}\n{}", render_tree(&snap));
    }
    for e in remote::history(net, &run, 0, None, timeout).map_err(|e| e.to_string())? {
        view.apply(&e);
    }
    let mut dropped_seen = 0;
    let mut last_status = Instant::now();
    let mut down: Option<Instant> = None;
    loop {
        if view.report.outcome.is_some() {
            break;
        }
        while let Some(s) = alive.try_recv() {
            if !s.put && down.is_none() {
                down = Some(Instant::now());
                println!(
                    "== run {run}: link down (its liveliness token is gone); waiting up to {:.1} s for it to come back",
                    opts.reconnect.as_secs_f64()
                );
            } else if s.put
                && let Some(t) = down.take()
            {
                println!(
                    "== run {run}: back after {:.1} s; filling what was missed from its history",
                    t.elapsed().as_secs_f64()
                );
                view.report.reconnections += 1;
                resync_from(net, &run, &mut view, None, opts.print)?;
            }
        }
        if down.is_some_and(|t| t.elapsed() >= opts.reconnect) {
            view.report.liveliness_lost = true;
        }
        if view.report.liveliness_lost {
            println!(
                "== run {run}: LIVELINESS LOST (the runtime process is gone or unreachable); last seq {:?}",
                view.report.last_seq
            );
            break;
        }
        let got = events.recv_timeout(Duration::from_millis(100));
        let dropped = events.dropped();
        let mut resync = dropped > dropped_seen;
        dropped_seen = dropped;
        if let Some(s) = got {
            match serde_json::from_slice::<Event>(&s.payload) {
                Ok(e) if e.seq > view.expected => {
                    if !resync_from(net, &run, &mut view, Some(e.seq - 1), opts.print)? {
                        continue;
                    }
                    view.apply(&e);
                    resync = false;
                }
                Ok(e) => view.apply(&e),
                Err(err) => bad.record(&s.key, err),
            }
            if !opts.delay.is_zero() {
                std::thread::sleep(opts.delay);
            }
        }
        if resync {
            resync_from(net, &run, &mut view, None, opts.print)?;
        }
        if opts.print && last_status.elapsed() >= Duration::from_secs(1) {
            last_status = Instant::now();
            if let Some(line) = status_line(&status) {
                println!("{line}");
            }
        }
    }
    view.finish(&events, bad.count());
    Ok(view.report)
}

/// Fills the view from the history up to `to`; false when the run has gone.
fn resync_from(net: &Net, run: &str, view: &mut View, to: Option<u64>, print: bool) -> Result<bool, String> {
    view.report.gaps += 1;
    if print {
        println!(
            "== gap at seq {}: resynchronising from the run's history",
            view.expected
        );
    }
    match remote::history(net, run, view.expected, to, Duration::from_secs(3)) {
        Ok(evs) => {
            for e in &evs {
                view.apply(e);
            }
            Ok(true)
        }
        Err(e) => {
            println!("== could not resynchronise: {e}");
            Ok(false)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `mission monitor` printed the oldest of a backlog of 10 Hz statuses
    /// once a second, so its status line fell further and further behind
    /// the run; it must show the newest.
    #[test]
    fn the_status_line_shows_the_newest_status_not_a_backlog() {
        let port = std::net::TcpListener::bind("127.0.0.1:0")
            .and_then(|l| l.local_addr())
            .map(|a| a.port())
            .expect("a free port");
        let net = Net::open(&mission_bus::BusOptions::listen_port(port)).expect("session");
        let status = net.latest("missions/t/status").expect("subscribe");
        for i in 0..30 {
            let msg = serde_json::json!({"active": [format!("t/s{i}")], "feedback": {"t/s": {"i": i}}});
            net.put("missions/t/status", msg.to_string()).expect("put");
        }
        let end = Instant::now() + Duration::from_secs(5);
        let mut last = None;
        while Instant::now() < end {
            if let Some(l) = status_line(&status) {
                last = Some(l);
                if last.as_deref().is_some_and(|l| l.contains("t/s29")) {
                    break;
                }
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let line = last.expect("a status line");
        assert!(line.contains("\"t/s29\""), "{line}");
        assert_eq!(status_line(&status), None, "nothing new, nothing printed");
        net.close();
    }
}
