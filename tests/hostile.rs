//! Hostile and broken input to the mission reader and the scenario reader:
//! the files of `tests/corpus/` (tabs, bad indentation, duplicate keys, an
//! unknown alias, a billion laughs, bad UTF-8, garbage, an empty file,
//! unterminated collections, tags and complex keys, valid missions and a
//! valid scenario), documents at each of the reader's limits, and seeded
//! mutations of the corpus. Every input is read without a panic, in
//! bounded time, and every refusal is an error with its place.
//!
//! `MISSION_FUZZ_ITERATIONS=200000 cargo test --release -p mission-e2e
//! --test hostile` is the longer run (docs/mission-format.md, "How the
//! file is read").

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use mission_runtime::model::mission::load_str;
use rand::rngs::StdRng;
use rand::{RngExt, SeedableRng};

/// What one input may take at most here (a debug build on a shared
/// machine; the release figures are in the docs).
const SLOW: Duration = Duration::from_secs(3);

fn corpus(kind: &str) -> Vec<(PathBuf, Vec<u8>)> {
    let dir = mission_e2e::root().join("tests/corpus").join(kind);
    let mut files: Vec<_> = std::fs::read_dir(&dir)
        .expect("the corpus")
        .map(|e| e.expect("entry").path())
        .collect();
    files.sort();
    files
        .into_iter()
        .map(|p| {
            let bytes = std::fs::read(&p).expect("readable");
            (p, bytes)
        })
        .collect()
}

/// Reads `bytes` as a mission (the structure only: no plugins); `Err` is
/// the first diagnostic's line and message.
fn read_mission(bytes: &[u8]) -> Result<(), String> {
    let text = String::from_utf8_lossy(bytes);
    match load_str(Path::new("fuzz.yaml"), &text, None) {
        Ok(_) => Ok(()),
        Err(report) => {
            let d = report.diagnostics.first().expect("a refusal says why");
            assert!(d.pos.line >= 1 && d.pos.col >= 1, "a place: {d:?}");
            assert!(!d.message.is_empty(), "a message");
            Err(format!("{}:{}: {}", d.pos.line, d.pos.col, d.message))
        }
    }
}

fn read_scenario(bytes: &[u8]) -> Result<(), String> {
    let text = String::from_utf8_lossy(bytes);
    match sim::scenario::parse("fuzz.yaml", &text) {
        Ok(_) => Ok(()),
        Err(e) => {
            assert!(e.starts_with("fuzz.yaml:"), "an error names its place: {e}");
            Err(e)
        }
    }
}

/// Runs `read` on `input`, failing on a panic or a slow read; keeps the
/// input in the temp directory for a rerun when it fails.
fn check(what: &str, input: &[u8], read: fn(&[u8]) -> Result<(), String>) -> (Duration, bool) {
    let t = Instant::now();
    let r = std::panic::catch_unwind(|| read(input));
    let took = t.elapsed();
    let keep = || {
        let p = std::env::temp_dir().join(format!("hostile-{}.yaml", std::process::id()));
        let _ = std::fs::write(&p, input);
        p.display().to_string()
    };
    match r {
        Ok(r) => {
            assert!(took < SLOW, "{what}: {took:?} to read (input kept in {})", keep());
            (took, r.is_ok())
        }
        Err(_) => panic!("{what}: the reader panicked (input kept in {})", keep()),
    }
}

#[test]
fn the_corpus_is_read_or_refused_with_a_place() {
    for (p, bytes) in corpus("mission") {
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        let r = read_mission(&bytes);
        assert_eq!(name.starts_with("valid-"), r.is_ok(), "{name}: {r:?}");
    }
    for (p, bytes) in corpus("scenario") {
        let name = p.file_name().unwrap().to_string_lossy().to_string();
        let r = read_scenario(&bytes);
        assert_eq!(name.starts_with("valid-"), r.is_ok(), "{name}: {r:?}");
    }
}

/// Documents at each limit of the mission reader: refused at once, with
/// the limit named and its place.
#[test]
fn each_limit_is_a_located_error_naming_it() {
    use mission_runtime::model::yaml::{MAX_BYTES, MAX_DEPTH, MAX_NODES};
    let deep = format!("version: 1\nstates: {}", "[".repeat(100_000));
    let many = format!("version: 1\nstates: [{}]\n", "0,".repeat(MAX_NODES + 10));
    let big = format!("version: 1\n#{}\n", "x".repeat(MAX_BYTES));
    for (what, text, says, line) in [
        ("nesting", deep, format!("more than {MAX_DEPTH} collections deep"), 2),
        ("nodes", many, format!("more than {MAX_NODES} nodes"), 2),
        ("size", big, format!("more than the {} MiB", MAX_BYTES >> 20), 2),
    ] {
        let t = Instant::now();
        let err = read_mission(text.as_bytes()).expect_err(what);
        eprintln!("{what}: refused in {:?}: {err}", t.elapsed());
        assert!(err.contains(&says), "{what}: {err}");
        assert!(err.starts_with(&format!("{line}:")), "{what} at line {line}: {err}");
    }
    // A file larger than the limit is not even read.
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("big.yaml");
    std::fs::File::create(&f)
        .unwrap()
        .set_len(MAX_BYTES as u64 + 1)
        .unwrap();
    let t = Instant::now();
    let err = mission_runtime::model::mission::load_file(&f, None).expect_err("too big");
    assert!(t.elapsed() < Duration::from_millis(100), "{:?}", t.elapsed());
    assert!(
        err.diagnostics[0].message.contains("MiB a mission file may be"),
        "{err:?}"
    );
}

const TOKENS: &[&str] = &[
    "[",
    "]",
    "{",
    "}",
    ":",
    ": ",
    "- ",
    ",",
    "&a ",
    "*a",
    "<<: *a\n",
    "\t",
    "\n",
    "\n  ",
    "\"",
    "'",
    "!!str ",
    "!!binary ",
    "? ",
    "---\n",
    "...\n",
    "#",
    "\0",
    "${",
    "}",
    "$x.0",
    "${x +}",
    "%YAML 1.1\n",
    "|\n",
    ">-\n",
    "~",
    "-1e999",
    "0x7fffffffffffffffff",
    "\u{feff}",
    "\u{2028}",
    "é",
];

/// One random change to `b`.
fn mutate(rng: &mut StdRng, b: &mut Vec<u8>) {
    let at = |rng: &mut StdRng, b: &Vec<u8>| if b.is_empty() { 0 } else { rng.random_range(0..=b.len()) };
    match rng.random_range(0..6) {
        0 if !b.is_empty() => {
            let i = rng.random_range(0..b.len());
            b[i] ^= 1 << rng.random_range(0..8);
        }
        1 if !b.is_empty() => {
            let i = at(rng, b).min(b.len() - 1);
            let n = rng.random_range(1..=16).min(b.len() - i);
            b.drain(i..i + n);
        }
        2 if !b.is_empty() => {
            let i = at(rng, b).min(b.len() - 1);
            let n = rng.random_range(1..=64).min(b.len() - i);
            let piece: Vec<u8> = b[i..i + n].to_vec();
            let j = at(rng, b);
            b.splice(j..j, piece);
        }
        3 => {
            let t = TOKENS[rng.random_range(0..TOKENS.len())].as_bytes();
            let j = at(rng, b);
            b.splice(j..j, t.iter().copied());
        }
        4 => {
            let j = at(rng, b);
            b.truncate(j);
        }
        _ => {
            let t = TOKENS[rng.random_range(0..TOKENS.len())];
            let n = rng.random_range(1..=200);
            let j = at(rng, b);
            b.splice(j..j, t.repeat(n).into_bytes());
        }
    }
}

/// Seeded mutations of the corpus (a few seconds here; set
/// `MISSION_FUZZ_ITERATIONS` for a longer run, `MISSION_FUZZ_SEED` for
/// another sequence).
#[test]
fn mutations_of_the_corpus_never_panic_or_hang() {
    let iterations: usize = std::env::var("MISSION_FUZZ_ITERATIONS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(1500);
    let seed: u64 = std::env::var("MISSION_FUZZ_SEED")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(0x5eed);
    let mut rng = StdRng::seed_from_u64(seed);
    type Reader = fn(&[u8]) -> Result<(), String>;
    type Files = Vec<(PathBuf, Vec<u8>)>;
    let sets: [(&str, Files, Reader); 2] = [
        ("mission", corpus("mission"), read_mission),
        ("scenario", corpus("scenario"), read_scenario),
    ];
    let (mut slowest, mut read, mut refused) = (Duration::ZERO, 0, 0);
    for i in 0..iterations {
        let (kind, files, reader) = &sets[i % 4 / 3];
        let (p, base) = &files[rng.random_range(0..files.len())];
        let mut b = base.clone();
        for _ in 0..rng.random_range(1..=4) {
            mutate(&mut rng, &mut b);
        }
        let what = format!("{kind} #{i} from {} (seed {seed})", p.display());
        let (took, ok) = check(&what, &b, *reader);
        if took > slowest {
            slowest = took;
            // Kept for a look (a rerun reads it with the same reader).
            let _ = std::fs::write(std::env::temp_dir().join(format!("hostile-slowest-{kind}.yaml")), &b);
        }
        if ok {
            read += 1;
        } else {
            refused += 1;
        }
    }
    eprintln!("{iterations} mutations: {read} read, {refused} refused; slowest {slowest:?}");
    // The mutations reach both sides: documents that still read, and
    // refusals.
    assert!(read > 0 && refused > 0, "{read} read, {refused} refused");
}
