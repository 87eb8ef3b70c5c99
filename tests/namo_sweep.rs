//! NAMO in offices it has never seen: writes `--offices N` generated
//! offices (`sim::offices`, seeded), runs `missions/namo.yaml` on each with
//! `mission sweep` (lockstep, `--jobs` at a time), and reads every run back
//! against the office's ground truth: reached the goal, proven blocked
//! (`no_solution` with every blocking table learned static, and whether it
//! truly is), or failed otherwise, each failure given its kind.
//!
//! ```sh
//! cargo build --release --workspace && cargo run --release -p mission-e2e --bin namo-sweep -- --offices 200
//! ```
//!
//! Writes `OUT/offices/` (the scenario files), `OUT/sweep/` (the sweep's
//! report, figure, runs and the failures' journals) and `OUT/namo.md`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use mission_e2e::namo::{analyse, read_journal};
use mission_e2e::{mission_cmd, root};
use serde_json::Value;
use sim::offices::{Casters, Office};

/// Runs the NAMO mission over generated offices and explains every failure.
#[derive(Parser)]
struct Args {
    /// How many offices.
    #[arg(long, default_value_t = 200)]
    offices: usize,
    /// The offices' seed.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Runs at a time (default: the cores).
    #[arg(long)]
    jobs: Option<usize>,
    /// Output directory.
    #[arg(long, default_value = "docs/namo-sweep")]
    out: PathBuf,
    /// Only read back an existing sweep in OUT.
    #[arg(long)]
    analyse_only: bool,
}

/// How one run ended, as the report counts it.
#[derive(Debug, Clone, PartialEq, Eq, PartialOrd, Ord)]
enum Verdict {
    Reached,
    /// `no_solution`, every blocking table learned static and truly braked.
    ProvenBlocked,
    /// `no_solution`, every blocker learned static, one of them movable in
    /// truth: the cause.
    WronglyStatic(String),
    /// Anything else: the kind.
    Failed(String),
}

impl Verdict {
    fn group(&self) -> &'static str {
        match self {
            Self::Reached => "reached the goal",
            Self::ProvenBlocked => "proven blocked (every blocking table learned static, truly braked)",
            Self::WronglyStatic(_) => "ended `no_solution` with every blocker learned static, one of them movable",
            Self::Failed(_) => "failed otherwise",
        }
    }
}

/// The blockers the last `NamoPlan` named without a plan (`name: none`).
fn blockers(events: &[Value]) -> Vec<String> {
    let msg = events
        .iter()
        .rev()
        .find(|e| e["event"] == "state_exited" && e["skill"] == "NamoPlan")
        .and_then(|e| e["message"].as_str())
        .unwrap_or_default();
    let middle = msg.split("; ").nth(1).unwrap_or_default();
    middle
        .split(", ")
        .filter_map(|s| s.strip_suffix(": none"))
        .map(str::to_string)
        .collect()
}

/// Why a movable table was learned static, from its truth and the action
/// that met resistance.
fn static_cause(table: &sim::offices::Table, events: &[Value]) -> String {
    // The last action on it before its update.
    let mut kind = String::new();
    let mut heading_x = None;
    for e in events {
        if e["event"] == "blackboard_set" && e["key"] == "action" && e["value"]["object"] == table.name.as_str() {
            kind = e["value"]["kind"].as_str().unwrap_or_default().to_string();
            let t = &e["value"]["twist"];
            if let (Some(vx), Some(vy)) = (t[0].as_f64(), t[1].as_f64()) {
                heading_x = Some(vx.abs() >= vy.abs());
            }
        }
    }
    match table.casters {
        Casters::Cart(along_x) if heading_x.is_some_and(|hx| hx != along_x) => {
            format!("a {kind} across a cart's wheels (it holds that way) was taken as static")
        }
        Casters::Cart(_) => format!("a cart's {kind} met more force than expected and it was taken as static"),
        _ if table.mass > 55.0 => format!(
            "heavy ({} kg): the {kind} met 1.5x the force the 35 kg prior expects before the table moved",
            table.mass.round()
        ),
        c => format!("{}: the {kind} did not move it before the force limit", c.describe()),
    }
}

fn verdict(office: &Office, record: &Value, dir: &Path) -> Verdict {
    if record["success"].as_bool() == Some(true) {
        return Verdict::Reached;
    }
    let outcome = record["outcome"].as_str().unwrap_or("none").to_string();
    let journal = record["journal"].as_str().map(|j| {
        let p = PathBuf::from(j);
        if p.is_absolute() { p } else { dir.join(p) }
    });
    let events = journal.and_then(|j| read_journal(&j).ok()).unwrap_or_default();
    let run = analyse(&events);
    if outcome != "no_solution" {
        // The state that failed the mission.
        let last = record["exits"]
            .as_array()
            .and_then(|x| x.last())
            .map(|x| format!("{} {}", x[0].as_str().unwrap_or("?"), x[1].as_str().unwrap_or("?")))
            .unwrap_or_else(|| "no state".into());
        return Verdict::Failed(format!("{outcome}: {last}"));
    }
    let names = blockers(&events);
    let learned: BTreeMap<&str, &str> = run.updates.iter().map(|(o, c)| (o.as_str(), c.as_str())).collect();
    let untried: Vec<&String> = names.iter().filter(|n| !learned.contains_key(n.as_str())).collect();
    if !untried.is_empty() {
        return Verdict::Failed(
            "no_solution: a blocker never grasped (no reachable grasp or no opening under the prior)".into(),
        );
    }
    let movable: Vec<&String> = names.iter().filter(|n| learned[n.as_str()] != "static").collect();
    if let Some(n) = movable.first() {
        return Verdict::Failed(format!(
            "no_solution: {} learned {}, no manipulation of it opens the way",
            office
                .tables
                .iter()
                .find(|t| &&t.name == n)
                .map_or("a table".into(), |t| t.casters.describe()),
            learned[n.as_str()]
        ));
    }
    for n in &names {
        if let Some(t) = office.tables.iter().find(|t| &t.name == n)
            && !matches!(t.casters, Casters::Braked(_))
        {
            return Verdict::WronglyStatic(static_cause(t, &events));
        }
    }
    Verdict::ProvenBlocked
}

fn main() -> ExitCode {
    let args = Args::parse();
    let out = if args.out.is_absolute() {
        args.out.clone()
    } else {
        root().join(&args.out)
    };
    let offices_dir = out.join("offices");
    let sweep_dir = out.join("sweep");
    if !args.analyse_only {
        if let Err(e) = std::fs::create_dir_all(&offices_dir) {
            eprintln!("namo-sweep: {}: {e}", offices_dir.display());
            return ExitCode::from(2);
        }
        for i in 0..args.offices {
            let o = Office::generate(args.seed, i);
            let file = offices_dir.join(format!("{}.yaml", o.name));
            if let Err(e) = std::fs::write(&file, o.to_yaml(args.seed)) {
                eprintln!("namo-sweep: {}: {e}", file.display());
                return ExitCode::from(2);
            }
        }
        let mut cmd = mission_cmd();
        cmd.args(["sweep", "missions/namo.yaml", "--seeds", "1", "--worlds-dir"])
            .arg(&offices_dir)
            .arg("--out")
            .arg(&sweep_dir);
        if let Some(j) = args.jobs {
            cmd.args(["--jobs", &j.to_string()]);
        }
        match cmd.status() {
            Ok(s) if s.code().is_some_and(|c| c <= 1) => {}
            Ok(s) => {
                eprintln!("namo-sweep: mission sweep ended with {s}");
                return ExitCode::from(2);
            }
            Err(e) => {
                eprintln!("namo-sweep: cannot run mission: {e}");
                return ExitCode::from(2);
            }
        }
    }
    let runs: Vec<Value> = match std::fs::read_to_string(sweep_dir.join("runs.json"))
        .map_err(|e| e.to_string())
        .and_then(|s| serde_json::from_str(&s).map_err(|e| e.to_string()))
    {
        Ok(r) => r,
        Err(e) => {
            eprintln!("namo-sweep: {}: {e}", sweep_dir.join("runs.json").display());
            return ExitCode::from(2);
        }
    };
    let mut rows = Vec::new();
    for r in &runs {
        let world = r["world"].as_str().unwrap_or_default();
        let Some(index) = Path::new(world)
            .file_stem()
            .and_then(|s| s.to_str())
            .and_then(|s| s.strip_prefix("office-"))
            .and_then(|s| s.parse::<usize>().ok())
        else {
            continue;
        };
        let office = Office::generate(args.seed, index);
        let v = verdict(&office, r, &root());
        rows.push((office, v));
    }
    let n = rows.len();
    let mut groups: BTreeMap<Verdict, usize> = BTreeMap::new();
    for (_, v) in &rows {
        *groups.entry(v.clone()).or_default() += 1;
    }
    let count = |f: &dyn Fn(&Verdict) -> bool| rows.iter().filter(|(_, v)| f(v)).count();
    let reached = count(&|v| *v == Verdict::Reached);
    let proven = count(&|v| *v == Verdict::ProvenBlocked);
    let wrongly = count(&|v| matches!(v, Verdict::WronglyStatic(_)));
    let failed = n - reached - proven - wrongly;
    let pct = |k: usize| 100.0 * k as f64 / n.max(1) as f64;
    let (lo, hi) = mission_runtime::sweep::wilson(reached + proven + wrongly, n);
    let mut md = String::new();
    md.push_str(&format!(
        "# NAMO over {n} generated offices\n\n`cargo run --release -p mission-e2e --bin namo-sweep -- --offices {} --seed {}` \
         (offices: `sim offices --count {} --seed {}`; the sweep's own report: [sweep/report.md](sweep/report.md)).\n\n",
        args.offices, args.seed, args.offices, args.seed
    ));
    md.push_str("| | runs | share |\n|---|---|---|\n");
    md.push_str(&format!("| reached the goal | {reached} | {:.1}% |\n", pct(reached)));
    md.push_str(&format!(
        "| `no_solution`, every blocking table learned static, truly braked | {proven} | {:.1}% |\n",
        pct(proven)
    ));
    md.push_str(&format!(
        "| `no_solution`, every blocking table learned static, one truly movable | {wrongly} | {:.1}% |\n",
        pct(wrongly)
    ));
    md.push_str(&format!("| failed otherwise | {failed} | {:.1}% |\n", pct(failed)));
    md.push_str(&format!(
        "\nThe issue's measure (reached, or `no_solution` with every blocking table learned static): \
         {} of {n} ({:.1}%, 95% interval {:.1}-{:.1}%). Counting only tables that are truly braked: {} of {n} ({:.1}%).\n",
        reached + proven + wrongly,
        pct(reached + proven + wrongly),
        100.0 * lo,
        100.0 * hi,
        reached + proven,
        pct(reached + proven)
    ));
    md.push_str("\n## Every kind of ending\n\n| ending | cause | runs |\n|---|---|---|\n");
    for (v, k) in &groups {
        let cause = match v {
            Verdict::Reached | Verdict::ProvenBlocked => "-".to_string(),
            Verdict::WronglyStatic(c) | Verdict::Failed(c) => c.clone(),
        };
        md.push_str(&format!("| {} | {cause} | {k} |\n", v.group()));
    }
    md.push_str("\n## Runs that did not reach the goal\n\n| office | doorways | tables (ground truth) | ending |\n|---|---|---|---|\n");
    for (o, v) in &rows {
        if *v == Verdict::Reached {
            continue;
        }
        let tables: Vec<String> = o
            .tables
            .iter()
            .map(|t| format!("{} {} kg, {}", t.name, t.mass.round(), t.casters.describe()))
            .collect();
        let ending = match v {
            Verdict::Reached => String::new(),
            Verdict::ProvenBlocked => "proven blocked".into(),
            Verdict::WronglyStatic(c) => format!("learned static: {c}"),
            Verdict::Failed(c) => c.clone(),
        };
        md.push_str(&format!(
            "| [{}](offices/{}.yaml) | {} | {} | {ending} |\n",
            o.name,
            o.name,
            o.doors.len(),
            tables.join("; ")
        ));
    }
    let file = out.join("namo.md");
    if let Err(e) = std::fs::write(&file, &md) {
        eprintln!("namo-sweep: {}: {e}", file.display());
        return ExitCode::from(2);
    }
    println!(
        "{n} offices: reached {reached}, proven blocked {proven}, learned static wrongly {wrongly}, failed {failed}; {}",
        file.display()
    );
    ExitCode::SUCCESS
}
