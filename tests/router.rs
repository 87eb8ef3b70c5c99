//! The router deployment of the README, run for real with separate
//! processes on loopback: `mission router` with `docs/deploy/router.json5`
//! (user/password authentication and access control), and `sim serve`, a
//! `mission run`, a monitor and an operator connecting as clients with
//! `docs/deploy/client.json5` and their own credentials.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use mission_e2e::{Proc, free_port, journal_json as journal, mission_cmd, root, sim_bin, wait_exit, wait_for};

struct Deployment {
    dir: tempfile::TempDir,
    port: u16,
}

impl Deployment {
    /// The shipped files, on `port`, with a users file of our own.
    fn new() -> Self {
        let dir = tempfile::tempdir().unwrap();
        let port = free_port();
        let users = dir.path().join("users.txt");
        std::fs::write(
            &users,
            "runtime:runtime-pw\nrobot:robot-pw\nalice:alice-pw\nmonitor:monitor-pw\n",
        )
        .unwrap();
        let router = std::fs::read_to_string(root().join("docs/deploy/router.json5")).unwrap();
        let router = router
            .replace("tcp/127.0.0.1:7447", &format!("tcp/127.0.0.1:{port}"))
            .replace("/etc/zenoh/users.txt", &users.display().to_string());
        std::fs::write(dir.path().join("router.json5"), router).unwrap();
        Self { dir, port }
    }

    /// A client configuration for `user` with `password`.
    fn client(&self, user: &str, password: &str) -> PathBuf {
        let text = std::fs::read_to_string(root().join("docs/deploy/client.json5")).unwrap();
        let text = text
            .replace("tcp/127.0.0.1:7447", &format!("tcp/127.0.0.1:{}", self.port))
            .replace(
                r#"user: "monitor", password: "CHANGE-ME""#,
                &format!(r#"user: "{user}", password: "{password}""#),
            );
        assert!(
            text.contains(password),
            "the client template names its user and password"
        );
        let path = self.dir.path().join(format!("{user}-{password}.json5"));
        std::fs::write(&path, text).unwrap();
        path
    }

    fn path(&self, name: &str) -> PathBuf {
        self.dir.path().join(name)
    }
}

fn first_line(child: &mut std::process::Child) -> String {
    let mut line = String::new();
    BufReader::new(child.stdout.take().unwrap())
        .read_line(&mut line)
        .unwrap();
    line
}

fn control(config: &Path, cmd: &str, extra: &[&str]) -> (i32, String) {
    let out = mission_cmd()
        .args(["control", "routed", cmd, "--zenoh-config"])
        .arg(config)
        .args(extra)
        .output()
        .unwrap();
    mission_e2e::code_and_text(&out)
}

#[test]
fn a_run_through_the_authenticated_router_is_watched_controlled_as_allowed_and_loses_a_frozen_robot() {
    let d = Deployment::new();
    let mut router = mission_cmd()
        .args(["router", "--exit-after", "120s", "--zenoh-config"])
        .arg(d.path("router.json5"))
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    let line = first_line(&mut router);
    assert!(
        line.contains("zenoh router") && line.contains(&d.port.to_string()),
        "{line}"
    );
    let _router = Proc(router);

    // A wrong password is refused, and said so.
    let wrong = d.client("monitor", "not-the-password");
    let out = mission_cmd()
        .args(["ls", "--zenoh-config"])
        .arg(&wrong)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(err.contains("refused user `monitor`"), "{err}");

    let mut sim = Command::new(sim_bin())
        .args([
            "serve",
            "room",
            "--clock",
            "realtime",
            "--max-seconds",
            "120",
            "--zenoh-config",
        ])
        .arg(d.client("robot", "robot-pw"))
        .stdout(Stdio::piped())
        .spawn()
        .unwrap();
    assert!(first_line(&mut sim).contains("serving"));
    let sim = Proc(sim);

    let j = d.path("run.jsonl");
    let mut run = Proc(
        mission_cmd()
            .args(["run", "tests/missions/remote-circle.yaml", "-q", "--run-id", "routed"])
            .arg("--zenoh-config")
            .arg(d.client("runtime", "runtime-pw"))
            .arg("--journal")
            .arg(&j)
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );
    let rec = d.path("monitor.jsonl");
    let mut monitor = Proc(
        mission_cmd()
            .args(["monitor", "routed", "--wait", "30s", "--zenoh-config"])
            .arg(d.client("monitor", "monitor-pw"))
            .arg("--record")
            .arg(&rec)
            .stdout(Stdio::null())
            .spawn()
            .unwrap(),
    );
    wait_for("the run to drive", Duration::from_secs(30), || {
        journal(&j).iter().any(|e| e["event"] == "skill_feedback")
    });

    // The operator's commands pass on her own key only; the monitor's none.
    let alice = d.client("alice", "alice-pw");
    let (code, out) = control(&alice, "pause", &[]);
    assert_eq!(code, 0, "{out}");
    let (code, out) = control(&alice, "resume", &["--as", "bob"]);
    assert_eq!(code, 2, "alice may not speak as bob: {out}");
    assert!(out.contains("access control may deny"), "{out}");
    let (code, out) = control(&d.client("monitor", "monitor-pw"), "abort", &[]);
    assert_eq!(code, 2, "a monitor may not control: {out}");
    let (code, out) = control(&alice, "resume", &[]);
    assert_eq!(code, 0, "{out}");
    let cmds: Vec<(String, String)> = journal(&j)
        .iter()
        .filter(|e| e["event"] == "command")
        .map(|e| {
            (
                e["message"].as_str().unwrap().into(),
                e["from"].as_str().unwrap().into(),
            )
        })
        .collect();
    assert_eq!(
        cmds,
        [("pause".into(), "alice".into()), ("resume".into(), "alice".into())],
        "only alice's commands arrived, journaled as hers"
    );

    // A frozen robot (its process stopped, its socket open) is dropped by the
    // router after its 2 s lease: the skill ends link_lost.
    std::thread::sleep(Duration::from_millis(500));
    let stopped = Command::new("kill")
        .args(["-STOP", &sim.0.id().to_string()])
        .status()
        .unwrap();
    assert!(stopped.success());
    let frozen = Instant::now();
    wait_for("link_lost", Duration::from_secs(6), || {
        journal(&j)
            .iter()
            .any(|e| e["event"] == "state_exited" && e["outcome"] == "link_lost")
    });
    let took = frozen.elapsed();
    eprintln!("link_lost {took:?} after the robot froze");
    assert!(
        took < Duration::from_secs(4),
        "link_lost {took:?} after the robot froze"
    );
    assert_eq!(wait_exit(&mut run, Duration::from_secs(10)), 1);
    assert_eq!(journal(&j).last().unwrap()["outcome"], "robot_lost");

    // The monitor, through the router, saw every event as journaled.
    assert_eq!(wait_exit(&mut monitor, Duration::from_secs(10)), 0);
    let seen = journal(&rec);
    let all = journal(&j);
    assert_eq!(seen.len(), all.len(), "the monitor missed events");
    assert!(
        seen.iter().zip(&all).all(|(a, b)| a == b),
        "the monitor's events differ from the journal"
    );
    drop(sim);
}
