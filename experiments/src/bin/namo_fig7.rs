//! Fig. 7 of the NAMO paper in this simulator: runs `missions/namo.yaml`
//! on `namo-exp1`, `namo-exp2` and `namo-exp3` (embedded simulator,
//! lockstep), prints the planning and execution statistics next to the
//! paper's, and with `--frames DIR` writes the key frames of each run in
//! the manner of Fig. 6: `DIR/WORLD/frame-NN.svg`, one per key frame, and
//! `DIR/WORLD.svg`, all of them composed.
//!
//! ```sh
//! cargo run --release -p mission-experiments --bin namo-fig7 -- --frames docs/figures
//! ```

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use mission_experiments::namo::{analyse, fig7_table, frames, read_journal};
use mission_runtime::cli::{Cli, run_cli};

/// Reproduces Fig. 7 (and Fig. 6's key frames) of the NAMO paper.
#[derive(Debug, Parser)]
struct Args {
    /// Seed of the runs.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// Write the key frames as SVG into this directory.
    #[arg(long, value_name = "DIR")]
    frames: Option<PathBuf>,
    /// Where the journals go.
    #[arg(long, value_name = "DIR", default_value = "runs")]
    journals: PathBuf,
    /// Worlds (shipped names or scenario files); default the three
    /// experiments.
    worlds: Vec<String>,
}

fn main() -> ExitCode {
    let args = Args::parse();
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let worlds = if args.worlds.is_empty() {
        vec!["namo-exp1".to_string(), "namo-exp2".into(), "namo-exp3".into()]
    } else {
        args.worlds.clone()
    };
    if let Err(e) = std::fs::create_dir_all(&args.journals) {
        eprintln!("namo-fig7: {}: {e}", args.journals.display());
        return ExitCode::from(2);
    }
    let mut runs = Vec::new();
    for (i, w) in worlds.iter().enumerate() {
        let stem = std::path::Path::new(w)
            .file_stem()
            .map_or_else(|| w.clone(), |s| s.to_string_lossy().into_owned());
        let journal = args.journals.join(format!("{stem}-seed{}.jsonl", args.seed));
        eprintln!("namo-fig7: [{}/{}] {w} ...", i + 1, worlds.len());
        let mission = root.join("missions/namo.yaml");
        let cli = Cli::parse_from([
            "mission",
            "run",
            &mission.to_string_lossy(),
            "--sim",
            w,
            "--seed",
            &args.seed.to_string(),
            "--journal",
            &journal.to_string_lossy(),
            "-q",
        ]);
        let status = run_cli(cli);
        let events = match read_journal(&journal) {
            Ok(e) => e,
            Err(e) => {
                eprintln!("namo-fig7: {e} (mission exit {status})");
                return ExitCode::from(2);
            }
        };
        let run = analyse(&events);
        if let Some(dir) = &args.frames {
            let spec = match sim::worlds::build(w, args.seed) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("namo-fig7: {e}");
                    return ExitCode::from(2);
                }
            };
            let svgs: Vec<String> = frames(&spec, &events)
                .iter()
                .map(|f| sim::render::namo_frame_svg(&spec, f))
                .collect();
            let write = |name: String, body: &str| {
                let p = dir.join(name);
                p.parent()
                    .map_or(Ok(()), std::fs::create_dir_all)
                    .and_then(|()| std::fs::write(&p, body))
                    .map(|()| p)
            };
            for (k, s) in svgs.iter().enumerate() {
                if let Err(e) = write(format!("{stem}/frame-{k:02}.svg"), s) {
                    eprintln!("namo-fig7: {e}");
                    return ExitCode::from(2);
                }
            }
            match write(format!("{stem}.svg"), &sim::render::compose_svg(&svgs, 3)) {
                Ok(p) => eprintln!("namo-fig7: wrote {} frames and {}", svgs.len(), p.display()),
                Err(e) => {
                    eprintln!("namo-fig7: {e}");
                    return ExitCode::from(2);
                }
            }
        }
        runs.push((stem, run));
    }
    print!("{}", fig7_table(&runs));
    if runs.iter().all(|(_, r)| r.success) {
        ExitCode::SUCCESS
    } else {
        ExitCode::from(1)
    }
}
