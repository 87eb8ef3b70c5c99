//! NAMO performance (issue targets: under 1 s of planning per NAMO planner
//! call on one core; each whole mission under 60 s of wall time in
//! lockstep on a 2-core machine).
//!
//! - `planner/*`: one NAMO planner call (regions, manipulation searches
//!   with Monte Carlo, the MDP) on the office as each experiment starts,
//!   and Exp. 1's replan of the long table as a fixed point.
//! - `mission/*`: `missions/namo.yaml` end to end on the embedded
//!   simulator in lockstep (skills loaded from the release plugin).
//!
//! ```sh
//! cargo build --release -p mission-plugin-namo
//! cargo bench -p mission-e2e --bench namo
//! ```

use std::time::Duration;

use clap::Parser;
use criterion::{Criterion, criterion_group, criterion_main};
use mission_e2e::{cdylib, free_port, root};
use mission_runtime::cli::{Cli, run_cli};
use namo::manip::Belief;
use namo::model::Joint;
use namo::planner::{Config, plan};
use namo::regions::{CLEARANCE, Map};

fn office(world: &str) -> (Map, (f64, f64)) {
    let s = sim::Sim::new(sim::worlds::build(world, 0).expect("a shipped world"));
    let map = Map::from_interface(&s.map(), &s.objects(), s.spec().base.radius + CLEARANCE);
    (map, s.map().goal.expect("a goal"))
}

/// The planner's settings as `NamoPlan` makes them: the map's footprint.
fn config(map: &Map) -> Config {
    let mut cfg = Config::default();
    cfg.robot.radius = map.radius;
    cfg
}

fn planner(c: &mut Criterion) {
    let mut g = c.benchmark_group("planner");
    g.sample_size(20);
    for w in ["namo-exp1", "namo-exp2", "namo-exp3"] {
        let (map, goal) = office(w);
        let cfg = config(&map);
        let beliefs: Vec<Belief> = map
            .obstacles
            .iter()
            .map(|(n, r)| Belief::prior(n, (r.hx, r.hy)))
            .collect();
        g.bench_function(format!("{w}-initial"), |b| {
            b.iter(|| plan(&map, &beliefs, (-3.0, 0.0), goal, &cfg, None, &[]).expect("a decision"))
        });
    }
    let (map, goal) = office("namo-exp1");
    let cfg = config(&map);
    let mut beliefs: Vec<Belief> = map
        .obstacles
        .iter()
        .map(|(n, r)| Belief::prior(n, (r.hx, r.hy)))
        .collect();
    beliefs[1].joint = Joint {
        wx: -0.315,
        wy: 0.63,
        mu_x: 0.5,
        mu_y: 2.8,
        mu_theta: 0.27,
    };
    beliefs[1].updates = 1;
    g.bench_function("namo-exp1-rotate-replan", |b| {
        b.iter(|| plan(&map, &beliefs, (-1.5, -0.6), goal, &cfg, Some("rectangular"), &[]).expect("a decision"))
    });
    g.finish();
}

fn mission(c: &mut Criterion) {
    let mut g = c.benchmark_group("mission");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    let dir = tempfile::tempdir().expect("temp dir");
    let plugin = cdylib("mission_plugin_namo");
    let file = root().join("missions/namo.yaml");
    for w in ["namo-exp1", "namo-exp2", "namo-exp3"] {
        g.bench_function(w, |b| {
            b.iter(|| {
                let journal = dir.path().join(format!("{w}.jsonl"));
                let port = format!("tcp/127.0.0.1:{}", free_port());
                let cli = Cli::parse_from([
                    "mission",
                    "--no-workspace-plugins",
                    "--plugins",
                    &plugin.to_string_lossy(),
                    "run",
                    &file.to_string_lossy(),
                    "--sim",
                    w,
                    "-q",
                    "--listen",
                    &port,
                    "--journal",
                    &journal.to_string_lossy(),
                ]);
                assert_eq!(run_cli(cli), 0, "{w} reaches the goal");
            })
        });
    }
    g.finish();
}

criterion_group!(benches, planner, mission);
criterion_main!(benches);
