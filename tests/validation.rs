//! Every fixture in `tests/missions/`: `valid-*.yaml` must load, and each
//! `invalid-*.yaml` must fail with exactly the errors its `# expect: L:C
//! text` lines list, at exactly those places. The shipped missions in
//! `missions/` must be valid too.

use std::path::{Path, PathBuf};

use mission_e2e::{mission_out, registry, root};
use mission_runtime::model::diag::Severity;
use mission_runtime::model::mission::load_file;

fn fixtures(prefix: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> = std::fs::read_dir(root().join("tests/missions"))
        .expect("fixture dir")
        .filter_map(Result::ok)
        .map(|e| e.path())
        .filter(|p| p.file_name().is_some_and(|n| n.to_string_lossy().starts_with(prefix)))
        .collect();
    v.sort();
    assert!(!v.is_empty(), "no {prefix}* fixtures");
    v
}

fn expectations(path: &Path) -> Vec<(u32, u32, String)> {
    let text = std::fs::read_to_string(path).expect("fixture");
    text.lines()
        .filter_map(|l| l.strip_prefix("# expect: "))
        .map(|l| {
            let (loc, msg) = l.split_once(' ').unwrap_or((l, ""));
            let (line, col) = loc.split_once(':').expect("L:C");
            (
                line.parse().expect("line"),
                col.parse().expect("col"),
                msg.trim().to_owned(),
            )
        })
        .collect()
}

#[test]
fn invalid_fixtures_fail_with_the_expected_errors_at_the_expected_places() {
    let reg = registry();
    for f in fixtures("invalid-") {
        let expected = expectations(&f);
        assert!(!expected.is_empty(), "{} has no `# expect:` lines", f.display());
        let report = match load_file(&f, Some(&reg)) {
            Ok(_) => panic!("{} loaded, but it is invalid", f.display()),
            Err(r) => r,
        };
        let errors: Vec<_> = report
            .diagnostics
            .iter()
            .filter(|d| d.severity == Severity::Error)
            .collect();
        let rendered = report.to_string();
        for (line, col, msg) in &expected {
            assert!(
                errors
                    .iter()
                    .any(|d| d.pos.line == *line && d.pos.col == *col && d.message.contains(msg.as_str())),
                "{}: expected an error at {line}:{col} containing {msg:?}; got:\n{rendered}",
                f.display()
            );
            let head = format!("{}:{line}:{col}: error: ", f.display());
            assert!(rendered.contains(&head), "rendering lacks {head:?}:\n{rendered}");
        }
        assert_eq!(
            errors.len(),
            expected.len(),
            "{}: unexpected extra errors:\n{rendered}",
            f.display()
        );
        assert!(!rendered.contains(".rs:"), "a Rust source location leaked:\n{rendered}");
        assert!(rendered.contains("  at ") || errors.iter().all(|d| d.path.is_empty()));
    }
}

#[test]
fn valid_fixtures_and_shipped_missions_load() {
    let reg = mission_e2e::full_registry();
    let mut files = fixtures("valid-");
    files.extend(fixtures("remote-"));
    for dir in ["missions", "missions/examples", "missions/lib"] {
        files.extend(
            std::fs::read_dir(root().join(dir))
                .expect("missions dir")
                .filter_map(Result::ok)
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|e| e == "yaml")),
        );
    }
    // What editors check against: `mission schema`, read by an independent
    // JSON Schema validator, must accept every file the loader accepts.
    let schema = mission_runtime::model::format_schema::mission_schema(&reg);
    let validator = jsonschema::draft7::new(&schema).expect("the schema compiles");
    for f in &files {
        if let Err(r) = load_file(f, Some(&reg)) {
            panic!("{} should be valid:\n{r}", f.display());
        }
        let doc = yaml_as_json(f);
        let errors: Vec<String> = validator
            .iter_errors(&doc)
            .map(|e| format!("{} at {}", e, e.instance_path()))
            .collect();
        assert!(
            errors.is_empty(),
            "`mission schema` rejects {}: {errors:#?}",
            f.display()
        );
    }
    // ... and it does reject: an unknown key and an unknown skill.
    for bad in ["invalid-unknown-key.yaml", "invalid-unknown-skill.yaml"] {
        let doc = yaml_as_json(&root().join("tests/missions").join(bad));
        assert!(!validator.is_valid(&doc), "the schema accepts {bad}");
    }
}

fn yaml_as_json(f: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(f).expect("read");
    serde_saphyr::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", f.display()))
}

#[test]
fn validate_command_exits_2_with_located_errors_and_0_when_valid() {
    let bad = mission_out(&["validate", "tests/missions/invalid-unknown-skill.yaml"]);
    assert_eq!(bad.status.code(), Some(2));
    let err = String::from_utf8_lossy(&bad.stderr);
    assert!(
        err.contains("tests/missions/invalid-unknown-skill.yaml:8:12: error: unknown skill `Slep`"),
        "{err}"
    );
    assert!(err.contains("at states.a.skill"), "{err}");
    assert!(err.contains("8 |     skill: Slep"), "{err}");
    assert!(err.contains("did you mean `Sleep`?"), "{err}");

    let good = mission_out(&["validate", "missions/demo.yaml", "tests/missions/valid-nested.yaml"]);
    assert_eq!(good.status.code(), Some(0), "{}", String::from_utf8_lossy(&good.stderr));

    let mixed = mission_out(&["validate", "missions/demo.yaml", "tests/missions/invalid-syntax.yaml"]);
    assert_eq!(mixed.status.code(), Some(2));

    let missing = mission_out(&["validate", "tests/missions/no-such-file.yaml"]);
    assert_eq!(missing.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&missing.stderr).contains("no-such-file.yaml:1:1: error: cannot read"));
}

#[test]
fn an_outcome_no_transition_reaches_is_a_warning_not_an_error() {
    let reg = registry();
    let yaml = "version: 1\nname: w\noutcomes: [ok, never]\nsuccess: [ok]\ninitial: a\nstates:\n  a: {skill: Noop, transitions: {done: ok}}\n";
    let loaded =
        mission_runtime::model::mission::load_str(Path::new("w.yaml"), yaml, Some(&reg)).expect("warnings do not fail");
    let w = &loaded.warnings.diagnostics;
    assert_eq!(w.len(), 1, "{}", loaded.warnings);
    assert_eq!((w[0].pos.line, w[0].pos.col), (3, 16));
    assert_eq!(w[0].severity, Severity::Warning);
    assert!(
        loaded
            .warnings
            .to_string()
            .starts_with("w.yaml:3:16: warning: no transition ends this machine with `never`")
    );
}

#[test]
fn a_file_nested_a_hundred_thousand_deep_is_refused_at_once() {
    let dir = tempfile::tempdir().unwrap();
    let f = dir.path().join("deep.yaml");
    let text = format!(
        "version: 1\nname: x\noutcomes: [ok]\nsuccess: [ok]\ninitial: a\nstates: {}",
        "[".repeat(100_000)
    );
    std::fs::write(&f, text).unwrap();
    let t0 = std::time::Instant::now();
    let out = mission_out(&["validate", &f.to_string_lossy()]);
    let took = t0.elapsed().as_secs_f64();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("deep.yaml:6:520: error: the document nests more than 512 collections deep"),
        "{err}"
    );
    // The snippet is cut around the place, not the whole 100 KB line.
    assert!(err.lines().all(|l| l.len() < 300), "{err}");
    assert!(took < 10.0, "validate took {took} s");
}
