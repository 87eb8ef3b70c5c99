//! Feeds thousands of randomly corrupted versions of the shipped missions
//! to the loader: it must never panic, every error must carry a location
//! inside the file, and the binary must exit 2 (or 0 for a mutant that
//! is still a valid mission), never crash.

use std::panic::{AssertUnwindSafe, catch_unwind};
use std::path::Path;

use mission_e2e::{mission_cmd, registry, root};
use mission_runtime::model::mission::load_str;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

const NOISE: &[&str] = &[
    " ", ":", "-", "{", "}", "[", "]", "$", "&a", "*a", "<<: *x", "#", "\n", "\t", "'", "\"", "x", "0", "-1", "1e999",
    "~", "!!str ", "|", ">", "?", ",", "%", "@", "`", "\u{feff}", "é", "\0",
];

fn mutate(rng: &mut StdRng, text: &str) -> String {
    let mut chars: Vec<char> = text.chars().collect();
    for _ in 0..rng.random_range(1..4) {
        if chars.is_empty() {
            break;
        }
        let at = rng.random_range(0..chars.len());
        match rng.random_range(0..6) {
            0 => {
                chars.remove(at);
            }
            1 => {
                let n = NOISE[rng.random_range(0..NOISE.len())];
                for (i, c) in n.chars().enumerate() {
                    chars.insert(at + i, c);
                }
            }
            2 => chars.truncate(at),
            3 => {
                let end = (at + rng.random_range(1..40)).min(chars.len());
                chars.drain(at..end);
            }
            4 => {
                // Duplicate a line.
                let s: String = chars.iter().collect();
                let lines: Vec<&str> = s.lines().collect();
                let i = rng.random_range(0..lines.len());
                let mut v: Vec<String> = lines.iter().map(|l| (*l).to_owned()).collect();
                v.insert(i, lines[i].to_owned());
                chars = v.join("\n").chars().collect();
            }
            _ => {
                // Swap two lines.
                let s: String = chars.iter().collect();
                let mut v: Vec<String> = s.lines().map(str::to_owned).collect();
                let (i, j) = (rng.random_range(0..v.len()), rng.random_range(0..v.len()));
                v.swap(i, j);
                chars = v.join("\n").chars().collect();
            }
        }
    }
    chars.into_iter().collect()
}

fn sources() -> Vec<(String, String)> {
    let mut out = Vec::new();
    for dir in ["missions", "tests/missions"] {
        for e in std::fs::read_dir(root().join(dir)).expect("dir").filter_map(Result::ok) {
            let p = e.path();
            let name = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            if p.extension().is_some_and(|x| x == "yaml") && !name.starts_with("invalid-") {
                out.push((name, std::fs::read_to_string(&p).expect("read")));
            }
        }
    }
    out.sort();
    out
}

#[test]
fn corrupted_missions_never_panic_and_always_point_into_the_file() {
    let reg = registry();
    let srcs = sources();
    let mut rng = StdRng::seed_from_u64(20261212);
    let (mut rejected, total) = (0usize, 3000usize);
    for n in 0..total {
        let (name, text) = &srcs[n % srcs.len()];
        let bad = mutate(&mut rng, text);
        let r = catch_unwind(AssertUnwindSafe(|| load_str(Path::new(name), &bad, Some(&reg))));
        let r = r.unwrap_or_else(|_| panic!("loader panicked on mutant {n} of {name}:\n{bad}"));
        if let Err(report) = r {
            rejected += 1;
            let lines = bad.lines().count().max(1) as u32;
            for d in &report.diagnostics {
                assert!(d.pos.line >= 1 && d.pos.col >= 1, "{d:?}");
                assert!(
                    d.pos.line <= lines + 1,
                    "line {} beyond the file ({lines} lines): {d:?}",
                    d.pos.line
                );
            }
            let rendered = catch_unwind(AssertUnwindSafe(|| report.to_string()))
                .unwrap_or_else(|_| panic!("rendering panicked on mutant {n} of {name}:\n{bad}"));
            assert!(rendered.starts_with(&format!("{name}:")), "{rendered}");
            assert!(rendered.contains(": error: "), "{rendered}");
        }
    }
    // Most corruptions break a mission; a few (in a comment, say) do not.
    assert!(
        rejected * 10 >= total * 6,
        "only {rejected} of {total} mutants were rejected"
    );
}

#[test]
fn the_binary_exits_2_on_corrupted_missions() {
    let srcs = sources();
    let mut rng = StdRng::seed_from_u64(7);
    let dir = tempfile::tempdir().expect("tempdir");
    let reg = registry();
    for n in 0..40 {
        let (name, text) = &srcs[n % srcs.len()];
        let bad = mutate(&mut rng, text);
        let expect_invalid = load_str(Path::new(name), &bad, Some(&reg)).is_err();
        let f = dir.path().join(format!("mutant-{n}.yaml"));
        std::fs::write(&f, &bad).expect("write");
        // The same plugins as the in-process registry.
        let out = mission_cmd()
            .args(["--no-workspace-plugins", "--plugins"])
            .arg(mission_e2e::example_plugin())
            .arg("validate")
            .arg(&f)
            .output()
            .expect("run");
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert!(!stderr.contains("panicked"), "{stderr}");
        let want = if expect_invalid { 2 } else { 0 };
        assert_eq!(out.status.code(), Some(want), "mutant {n}:\n{bad}\n{stderr}");
    }
}
