//! `mission sweep`: a mission run over many seeds, two at a time; the
//! report's counts agree with what each seed does on its own, the
//! failures' journals are kept and the successes' removed; bad input is
//! reported once and nothing runs.

use std::path::Path;

use mission_e2e::{cdylib, mission_cmd, state_exits};
use serde_json::Value;

const COIN: &str = "tests/missions/valid-sweep-coin.yaml";

fn sweep(out: &Path, extra: &[&str]) -> std::process::Output {
    mission_cmd()
        .args(["--no-workspace-plugins", "--plugins"])
        .arg(cdylib("mission_plugin_example"))
        .args(["sweep", COIN, "--jobs", "2", "--out"])
        .arg(out)
        .args(extra)
        .output()
        .expect("mission sweep runs")
}

#[test]
fn a_sweep_reports_what_every_seed_does() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let out = dir.path().join("coin");
    let o = sweep(&out, &["--seeds", "12"]);
    assert_eq!(o.status.code(), Some(0), "{}", String::from_utf8_lossy(&o.stderr));
    let runs: Vec<Value> =
        serde_json::from_str(&std::fs::read_to_string(out.join("runs.json")).expect("runs.json")).expect("JSON");
    let mut seeds: Vec<u64> = runs.iter().map(|r| r["seed"].as_u64().expect("a seed")).collect();
    seeds.sort_unstable();
    assert_eq!(seeds, (0..12).collect::<Vec<_>>());
    let failed: Vec<&Value> = runs.iter().filter(|r| r["success"] == false).collect();
    let k = runs.len() - failed.len();
    // A coin of 0.6: both outcomes occur among 12 seeds.
    assert!(k > 0 && !failed.is_empty(), "{k} of 12 succeeded");
    for r in &runs {
        let journal = Path::new(r["journal"].as_str().expect("a journal path"));
        let kept = journal.exists();
        assert_eq!(
            kept,
            r["success"] == false,
            "journal {} kept: {kept}",
            journal.display()
        );
        let toss = &r["exits"][0];
        assert_eq!(toss[0], "coin/toss");
        assert_eq!(toss[1] == "low", r["outcome"] == "failed", "{r}");
    }
    // Each seed on its own ends as the sweep says it did.
    for r in runs.iter().take(4) {
        let seed = r["seed"].as_u64().expect("a seed");
        let j = dir.path().join(format!("alone-{seed}.jsonl"));
        let alone = mission_cmd()
            .args(["--no-workspace-plugins", "--plugins"])
            .arg(cdylib("mission_plugin_example"))
            .args(["run", COIN, "-q", "--seed", &seed.to_string(), "--journal"])
            .arg(&j)
            .args(["--listen", &format!("tcp/127.0.0.1:{}", mission_e2e::free_port())])
            .output()
            .expect("mission run");
        let events = mission_e2e::journal_json(&j);
        let exits = state_exits(&events);
        assert_eq!(exits[0].1 == "high", r["success"] == true, "seed {seed}: {exits:?}");
        assert_eq!(alone.status.code() == Some(0), r["success"] == true, "seed {seed}");
    }
    let md = std::fs::read_to_string(out.join("report.md")).expect("report.md");
    assert!(md.contains(&format!("**Success: {k} of 12 (")), "{md}");
    assert!(md.contains("95% interval") && md.contains("(Wilson)"), "{md}");
    assert!(md.contains(&format!("| coin/toss | low | {} |", failed.len())), "{md}");
    assert!(md.contains(&format!("| coin/toss | high | {k} |")), "{md}");
    assert!(md.contains(&format!("## Failures ({})", failed.len())), "{md}");
    let svg = std::fs::read_to_string(out.join("sweep.svg")).expect("sweep.svg");
    assert!(svg.starts_with("<svg") && svg.contains("success rate"));
}

#[test]
fn a_bad_mission_or_world_is_reported_once_and_nothing_runs() {
    let dir = tempfile::tempdir().expect("a temp dir");
    let out = dir.path().join("bad");
    let o = mission_cmd()
        .args(["--no-workspace-plugins", "--plugins"])
        .arg(cdylib("mission_plugin_example"))
        .args(["sweep", "tests/missions/invalid-params.yaml", "--seeds", "5", "--out"])
        .arg(&out)
        .output()
        .expect("mission sweep runs");
    assert_eq!(o.status.code(), Some(2));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("invalid-params.yaml:9:"), "{err}");
    assert!(err.contains("nothing was run"), "{err}");
    assert!(!out.join("report.md").exists());
    for (args, says) in [
        (&["--worlds", "no-such-world"][..], "world `no-such-world`"),
        (&["--seeds", "3..1"][..], "--seeds `3..1`"),
    ] {
        let o = sweep(&out, args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        let err = String::from_utf8_lossy(&o.stderr);
        assert!(err.contains(says), "{args:?}: {err}");
    }
    assert!(!out.join("report.md").exists());
}
