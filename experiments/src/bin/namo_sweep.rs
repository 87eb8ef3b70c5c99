//! NAMO in offices it has never seen: writes `--offices N` generated
//! offices (`sim::offices`, seeded), runs `missions/namo.yaml` on each with
//! `mission sweep` (lockstep, `--jobs` at a time), and reads every run back
//! against the office's ground truth: reached the goal, proven blocked
//! (`no_solution` with every blocking table learned static, and whether it
//! truly is), or failed otherwise, each failure given its kind.
//!
//! ```sh
//! cargo build --workspace && cargo run -p mission-experiments --bin namo-sweep -- --offices 200
//! ```
//!
//! Writes `OUT/offices/` (the scenario files), `OUT/sweep/` (the sweep's
//! report, figure, runs and the failures' journals) and `OUT/namo.md`.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use mission_experiments::namo::{NamoRun, analyse, learned_joint, read_journal};
use mission_experiments::{mission_cmd, root};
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
    /// `no_solution`, every blocker learned static and truly braked, or a
    /// pivot table (truly one) that the planner showed boxed in: turned
    /// about its learned wheel either way it meets a wall or a static
    /// table before the way opens. What boxes it in.
    BoxedIn(String),
    /// As `BoxedIn`, but a blocker learned static is movable in truth (the
    /// proof rests on it): its cause.
    BoxedWrongly(String),
    /// Anything else: the kind.
    Failed(String),
}

impl Verdict {
    fn group(&self) -> &'static str {
        match self {
            Self::Reached => "reached the goal",
            Self::ProvenBlocked => "proven blocked (every blocking table learned static, truly braked)",
            Self::WronglyStatic(_) => "ended `no_solution` with every blocker learned static, one of them movable",
            Self::BoxedIn(_) => {
                "proven blocked (a pivot table boxed in by walls and static tables, the others learned static)"
            }
            Self::BoxedWrongly(_) => {
                "ended `no_solution` with a pivot table boxed in, the others learned static, one of them movable"
            }
            Self::Failed(_) => "failed otherwise",
        }
    }
}

/// The last `NamoPlan`'s message.
fn last_plan(events: &[Value]) -> &str {
    events
        .iter()
        .rev()
        .find(|e| e["event"] == "state_exited" && e["skill"] == "NamoPlan")
        .and_then(|e| e["message"].as_str())
        .unwrap_or_default()
}

/// What the last `NamoPlan` said boxes `table` in (`boxed in: NAME (CLASS)
/// meets WHAT whichever way it moves`), if it said so.
fn boxed_in<'e>(events: &'e [Value], table: &str) -> Option<&'e str> {
    let needle = format!("boxed in: {table} (");
    let msg = last_plan(events);
    let at = msg.find(&needle)? + needle.len();
    let rest = &msg[at..];
    let met = rest.find(" meets ")? + " meets ".len();
    let end = rest.find(" whichever way")?;
    rest.get(met..end)
}

/// The blockers the last `NamoPlan` named without a plan (`name: none`).
fn blockers(events: &[Value]) -> Vec<String> {
    let msg = last_plan(events);
    let middle = msg.split("; ").nth(1).unwrap_or_default();
    middle
        .split(", ")
        .filter_map(|s| s.strip_suffix(": none"))
        .map(str::to_string)
        .collect()
}

/// Whether a `NamoPlan` probed `table` along `axis` ("x" or "y").
fn probed_along(events: &[Value], table: &str, axis: &str) -> bool {
    let needle = format!("probing {table} along its {axis}");
    events.iter().any(|e| {
        e["event"] == "state_exited"
            && e["skill"] == "NamoPlan"
            && e["message"].as_str().is_some_and(|m| m.contains(&needle))
    })
}

/// Why a movable table was learned static, from its truth and what the
/// robot tried.
fn static_cause(table: &sim::offices::Table, events: &[Value]) -> String {
    match table.casters {
        Casters::Cart(along_x) => {
            let free = if along_x { "x" } else { "y" };
            if probed_along(events, &table.name, free) {
                "a cart, tried along its wheels too: it did not move that way either".into()
            } else {
                "a cart pulled across its wheels; the planner found no way to move it along them".into()
            }
        }
        // It turned a little and the belief placed its joint at the wheel
        // (static about it): the probe's turn about it found no plan.
        _ if wheel(table)
            .zip(learned_joint(events, &table.name))
            .is_some_and(|(w, j)| (w.0 - j.0).hypot(w.1 - j.1) < 0.05) =>
        {
            format!(
                "{}: learned static about its wheel (a pull turned it a little); no turn about it that opens the way was found",
                table.casters.describe()
            )
        }
        _ if table.mass > 55.0 => format!(
            "heavy ({} kg), {}: it did not move under the probes' forces",
            table.mass.round(),
            table.casters.describe()
        ),
        c => format!("{}: it did not move under the probes' forces", c.describe()),
    }
}

/// The locked wheel of a pivot table (table frame).
fn wheel(t: &sim::offices::Table) -> Option<(f64, f64)> {
    let Casters::Pivot(k) = t.casters else { return None };
    Some(sim::scenario::caster_points((t.size.0 / 2.0, t.size.1 / 2.0))[k])
}

/// How a table stands to the others: "beside another table" when one is
/// within 30 cm of it.
fn company(office: &Office, name: &str) -> &'static str {
    let Some(t) = office.tables.iter().find(|t| t.name == name) else {
        return "";
    };
    let near = office
        .tables
        .iter()
        .filter(|u| u.name != name)
        .any(|u| u.rect().gap(&t.rect()) < 0.3);
    if near {
        " (another table within 30 cm of it)"
    } else {
        " (no other table within 30 cm)"
    }
}

/// How run `record` on `office` ended; `events` its kept journal (empty
/// for a success), `run` that journal read back.
fn verdict(office: &Office, record: &Value, events: &[Value], run: &NamoRun) -> Verdict {
    if record["success"].as_bool() == Some(true) {
        return Verdict::Reached;
    }
    let outcome = record["outcome"].as_str().unwrap_or("none").to_string();
    if outcome != "no_solution" {
        // The state that failed the mission.
        let last = record["exits"]
            .as_array()
            .and_then(|x| x.last())
            .map(|x| format!("{} {}", x[0].as_str().unwrap_or("?"), x[1].as_str().unwrap_or("?")))
            .unwrap_or_else(|| "no state".into());
        return Verdict::Failed(format!("{outcome}: {last}"));
    }
    let names = blockers(events);
    let learned: BTreeMap<&str, &str> = run.updates.iter().map(|(o, c)| (o.as_str(), c.as_str())).collect();
    let untried: Vec<&String> = names.iter().filter(|n| !learned.contains_key(n.as_str())).collect();
    if !untried.is_empty() {
        return Verdict::Failed(
            "no_solution: a blocker never grasped (no reachable grasp or no opening under the prior)".into(),
        );
    }
    // A pivot table shown boxed in is settled, if it truly is one.
    let truth = |n: &str| office.tables.iter().find(|t| t.name == n);
    let boxed: Vec<(&String, &str)> = names
        .iter()
        .filter(|n| learned[n.as_str()] == "fixed_point")
        .filter(|n| truth(n).is_some_and(|t| matches!(t.casters, Casters::Pivot(_))))
        .filter_map(|n| boxed_in(events, n).map(|m| (n, m)))
        .collect();
    let movable: Vec<&String> = names
        .iter()
        .filter(|n| learned[n.as_str()] != "static" && !boxed.iter().any(|(b, _)| b == n))
        .collect();
    if let Some(n) = movable.first() {
        let truth = office.tables.iter().find(|t| &&t.name == n);
        return Verdict::Failed(format!(
            "no_solution: {} learned {}; no manipulation of it (every grasp, both ways) opens the way in the planner's belief world{}",
            truth.map_or("a table".into(), |t| t.casters.describe()),
            learned[n.as_str()],
            company(office, n)
        ));
    }
    for n in names.iter().filter(|n| learned[n.as_str()] == "static") {
        if let Some(t) = office.tables.iter().find(|t| &t.name == n)
            && !matches!(t.casters, Casters::Braked(_))
        {
            let cause = format!("{}{}", static_cause(t, events), company(office, &t.name));
            return if boxed.is_empty() {
                Verdict::WronglyStatic(cause)
            } else {
                Verdict::BoxedWrongly(cause)
            };
        }
    }
    if let Some((n, met)) = boxed.first() {
        let what = truth(n).map_or("a table".into(), |t| t.casters.describe());
        return Verdict::BoxedIn(format!("{what}: turned about it either way, it meets {met} first"));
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
        // Relative to the workspace (where `mission` runs), so the report
        // and runs.json name the files as the repository does.
        let rel = |p: &Path| {
            p.strip_prefix(root())
                .map_or_else(|_| p.to_path_buf(), Path::to_path_buf)
        };
        let mut cmd = mission_cmd();
        cmd.args(["sweep", "missions/namo.yaml", "--seeds", "1", "--worlds-dir"])
            .arg(rel(&offices_dir))
            .arg("--out")
            .arg(rel(&sweep_dir));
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
    let mut joint_errors: Vec<f64> = Vec::new();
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
        // The journal, kept for the failures only (a relative path is the
        // workspace's, where `mission sweep` ran).
        let events = r["journal"]
            .as_str()
            .and_then(|j| read_journal(&root().join(j)).ok())
            .unwrap_or_default();
        let run = analyse(&events);
        let v = verdict(&office, r, &events, &run);
        // Identification in the missions: each pivot table learned
        // fixed-point, its joint against the locked wheel.
        for t in &office.tables {
            let last_class = run
                .updates
                .iter()
                .rev()
                .find(|(o, _)| o == &t.name)
                .map(|(_, c)| c.as_str());
            if let (Some(w), Some(j), Some("fixed_point")) = (wheel(t), learned_joint(&events, &t.name), last_class) {
                joint_errors.push((w.0 - j.0).hypot(w.1 - j.1));
            }
        }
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
    let boxed = count(&|v| matches!(v, Verdict::BoxedIn(_)));
    let boxed_wrongly = count(&|v| matches!(v, Verdict::BoxedWrongly(_)));
    let failed = n - reached - proven - wrongly - boxed - boxed_wrongly;
    let pct = |k: usize| 100.0 * k as f64 / n.max(1) as f64;
    let (lo, hi) = mission_runtime::cli::sweep::wilson(reached + proven + wrongly, n);
    let settled = reached + proven + wrongly + boxed + boxed_wrongly;
    let (slo, shi) = mission_runtime::cli::sweep::wilson(settled, n);
    let mut md = String::new();
    md.push_str(&format!(
        "# NAMO over {n} generated offices\n\n`cargo build --workspace && cargo run -p mission-experiments --bin namo-sweep -- --offices {} --seed {}` \
         (offices: `sim offices --count {} --seed {}`; the sweep's own report: [sweep/report.md](sweep/report.md)).\n\n",
        args.offices, args.seed, args.offices, args.seed
    ));
    md.push_str("| | runs | share |\n|---|---|---|\n");
    for (what, k) in [
        ("reached the goal", reached),
        (
            "`no_solution`, every blocking table learned static, truly braked",
            proven,
        ),
        (
            "`no_solution`, every blocking table learned static, one truly movable",
            wrongly,
        ),
        (
            "`no_solution`, a pivot table boxed in by walls and static tables (the others learned static)",
            boxed,
        ),
        (
            "`no_solution`, a pivot table boxed in, the others learned static, one truly movable",
            boxed_wrongly,
        ),
        ("failed otherwise", failed),
    ] {
        md.push_str(&format!("| {what} | {k} | {:.1}% |\n", pct(k)));
    }
    md.push_str(&format!(
        "\nThe issue's measure (reached, or `no_solution` with every blocking table learned static): \
         {} of {n} ({:.1}%, 95% interval {:.1}-{:.1}%). \
         Counting a pivot table shown boxed in (turned about its learned wheel either way, it meets a wall or a table believed \
         static before the way opens) as settled too: {settled} of {n} ({:.1}%, 95% interval {:.1}-{:.1}%). \
         Counting only what is true (reached, or every blocker truly braked or truly boxed in): {} of {n} ({:.1}%).\n",
        reached + proven + wrongly,
        pct(reached + proven + wrongly),
        100.0 * lo,
        100.0 * hi,
        pct(settled),
        100.0 * slo,
        100.0 * shi,
        reached + proven + boxed,
        pct(reached + proven + boxed)
    ));
    joint_errors.sort_by(f64::total_cmp);
    if !joint_errors.is_empty() {
        let within = joint_errors.iter().filter(|e| **e < 0.05).count();
        md.push_str(&format!(
            "\nPivot tables learned fixed-point in the kept journals (the runs that did not reach the goal): {} of {} \
             joints within 5 cm of the locked wheel (median {:.1} cm, worst {:.1} cm).\n",
            within,
            joint_errors.len(),
            100.0 * joint_errors[joint_errors.len() / 2],
            100.0 * joint_errors[joint_errors.len() - 1]
        ));
    }
    md.push_str("\n## Every kind of ending\n\n| ending | cause | runs |\n|---|---|---|\n");
    for (v, k) in &groups {
        let cause = match v {
            Verdict::Reached | Verdict::ProvenBlocked => "-".to_string(),
            Verdict::WronglyStatic(c) | Verdict::BoxedIn(c) | Verdict::BoxedWrongly(c) | Verdict::Failed(c) => {
                c.clone()
            }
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
            Verdict::BoxedIn(c) => format!("boxed in: {c}"),
            Verdict::BoxedWrongly(c) => format!("boxed in, by a table learned static wrongly: {c}"),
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
        "{n} offices: reached {reached}, proven blocked {proven}, learned static wrongly {wrongly}, boxed in {boxed} (wrongly {boxed_wrongly}), failed {failed}; {}",
        file.display()
    );
    ExitCode::SUCCESS
}
