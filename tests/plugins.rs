//! The plugin boundary: handshake mismatches are refused with both
//! versions and the file named, non-plugins are refused with their path,
//! and the runtime goes on with the plugins that loaded.

use std::path::{Path, PathBuf};

use mission_e2e::{cdylib, example_plugin, mission_cmd, target_dir};

fn fake_in(dir: &Path) -> PathBuf {
    let to = dir.join(format!(
        "{}fake{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    ));
    std::fs::copy(cdylib("fake_plugin"), &to).expect("copy fake plugin");
    to
}

fn skills_with(dir: &Path, env: &[(&str, &str)]) -> (i32, String, String) {
    let mut c = mission_cmd();
    c.arg("--no-workspace-plugins")
        .arg("--plugins")
        .arg(dir)
        .arg("--plugins")
        .arg(example_plugin())
        .arg("skills");
    for (k, v) in env {
        c.env(k, v);
    }
    let out = c.output().expect("run mission");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn abi_version_mismatch_is_refused_naming_the_file_and_both_versions() {
    let dir = tempfile::tempdir().expect("tempdir");
    let fake = fake_in(dir.path());
    let abi = mission_sdk::abi::ABI_VERSION;
    // 1 is a plugin built before the zenoh host calls (ABI 2) existed.
    for old in ["99", "1"] {
        let (code, out, err) = skills_with(dir.path(), &[("FAKE_PLUGIN_ABI", old)]);
        assert_eq!(code, 0, "the runtime keeps going");
        assert!(err.contains(&fake.display().to_string()), "{err}");
        assert!(
            err.contains(&format!(
                "plugin ABI version mismatch: the plugin has {old}, this runtime has {abi}"
            )),
            "{err}"
        );
        assert!(out.contains("Sleep"), "the example plugin still loads: {out}");
    }
}

#[test]
fn an_incompatible_sdk_is_refused_and_another_rustc_or_sdk_patch_loads() {
    let dir = tempfile::tempdir().expect("tempdir");
    fake_in(dir.path());
    let (_, _, err) = skills_with(dir.path(), &[("FAKE_PLUGIN_SDK", "9.9.9")]);
    assert!(
        err.contains("mission-sdk version mismatch: the plugin has 9.9.9, this runtime has"),
        "{err}"
    );
    let (_, _, err) = skills_with(dir.path(), &[("FAKE_PLUGIN_SDK", "0.2.0")]);
    assert!(err.contains("mission-sdk version mismatch"), "{err}");
    // Only C tables and JSON cross the boundary: the compiler and the SDK
    // patch level do not matter.
    let sdk = mission_sdk::abi::SDK_VERSION;
    let (major, minor) = {
        let mut p = sdk.split('.');
        (p.next().unwrap(), p.next().unwrap())
    };
    let newer_patch = format!("{major}.{minor}.99");
    for env in [
        &[("FAKE_PLUGIN_RUSTC", "rustc 1.0.0 (ancient)")][..],
        &[("FAKE_PLUGIN_SDK", newer_patch.as_str())][..],
    ] {
        let (code, _, err) = skills_with(dir.path(), env);
        assert_eq!(code, 0);
        assert!(!err.contains("refused"), "{env:?}: {err}");
    }
}

#[test]
fn a_matching_handshake_loads() {
    let dir = tempfile::tempdir().expect("tempdir");
    fake_in(dir.path());
    let (code, _, err) = skills_with(dir.path(), &[]);
    assert_eq!(code, 0);
    assert!(!err.contains("refused"), "{err}");
}

#[test]
fn files_that_are_not_plugins_are_refused_with_their_path() {
    let dir = tempfile::tempdir().expect("tempdir");
    let junk = dir.path().join(format!("libjunk{}", std::env::consts::DLL_SUFFIX));
    std::fs::write(&junk, b"this is not a shared library").expect("write");
    // A real shared library without the entry symbol: a proc-macro from
    // this very build.
    let proc_macro = std::fs::read_dir(target_dir().join("deps"))
        .expect("deps")
        .filter_map(Result::ok)
        .map(|e| e.path())
        .find(|p| {
            let n = p
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default();
            n.starts_with("libserde_derive-") && n.ends_with(std::env::consts::DLL_SUFFIX)
        })
        .expect("a proc-macro library in target/*/deps");
    let nosym = dir.path().join(format!("libnosym{}", std::env::consts::DLL_SUFFIX));
    std::fs::copy(proc_macro, &nosym).expect("copy");
    let (code, out, err) = skills_with(dir.path(), &[]);
    assert_eq!(code, 0);
    assert!(
        err.contains(&format!("{}: not a loadable shared library", junk.display())),
        "{err}"
    );
    assert!(
        err.contains(&format!(
            "{}: not a mission plugin: it does not export `mission_plugin_entry`",
            nosym.display()
        )),
        "{err}"
    );
    assert!(out.contains("Echo"), "{out}");
}

#[test]
fn skills_lists_parameters_outcomes_and_the_file() {
    let (code, out, _) = skills_with(tempfile::tempdir().expect("tmp").path(), &[]);
    assert_eq!(code, 0);
    assert!(out.contains("Sleep  -  Waits"), "{out}");
    assert!(out.contains("seconds: a number, required"), "{out}");
    assert!(out.contains("report_every: a number, default 0.5"), "{out}");
    assert!(out.contains("outcomes: low, high, error"), "{out}");
    assert!(out.contains("results:  value (a number)"), "{out}");
    assert!(out.contains("libmission_plugin_example"), "{out}");
    // Skills declare their feedback like their parameters and results.
    assert!(out.contains("feedback: elapsed (a number), of (a number)"), "{out}");
}

/// Every skill that reports feedback declares its shape in the manifest
/// (what a monitor plots).
#[test]
fn skills_that_report_feedback_declare_it() {
    let reg = mission_e2e::full_registry();
    for name in [
        "Sleep",
        "DriveTo",
        "Drive",
        "NavToPt",
        "Clear",
        "RollObject",
        "ManipulateRope",
    ] {
        let m = &reg.skills[name].manifest;
        let props = m.feedback["properties"].as_object();
        assert!(
            props.is_some_and(|p| !p.is_empty()),
            "{name} declares no feedback: {}",
            m.feedback
        );
    }
    let drive = &reg.skills["DriveTo"].manifest.feedback["properties"];
    for k in ["distance", "t", "x", "y"] {
        assert_eq!(drive[k]["type"], "number", "{k}: {drive}");
    }
}

/// `plugins/standalone` is what the README tells a plugin author to copy:
/// built outside the workspace (its own lockfile, its own target, only
/// `mission-sdk` as a dependency), it loads and its skills run.
#[test]
fn the_standalone_plugin_kit_builds_outside_the_workspace_and_runs() {
    let root = mission_e2e::root();
    let dir = tempfile::tempdir().expect("tempdir");
    let kit = dir.path().join("my-skills");
    std::fs::create_dir_all(kit.join("src")).unwrap();
    let manifest = std::fs::read_to_string(root.join("plugins/standalone/Cargo.toml")).unwrap();
    let sdk = root.join("skills/sdk");
    let manifest = manifest.replace("../../skills/sdk", &sdk.display().to_string());
    std::fs::write(kit.join("Cargo.toml"), manifest).unwrap();
    std::fs::copy(root.join("plugins/standalone/src/lib.rs"), kit.join("src/lib.rs")).unwrap();
    // The workspace's lockfile pins the same dependency versions the
    // workspace has already fetched, so the build works offline.
    std::fs::copy(root.join("Cargo.lock"), kit.join("Cargo.lock")).unwrap();
    let target = target_dir().parent().expect("target").join("plugin-kit");
    let cargo = std::env::var_os("CARGO").unwrap_or_else(|| "cargo".into());
    let out = std::process::Command::new(cargo)
        .args(["build", "--offline", "--quiet"])
        .current_dir(&kit)
        .env("CARGO_TARGET_DIR", &target)
        .env_remove("RUSTFLAGS")
        .output()
        .expect("cargo");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let lib = target.join("debug").join(format!(
        "{}my_skills{}",
        std::env::consts::DLL_PREFIX,
        std::env::consts::DLL_SUFFIX
    ));
    let mission = dir.path().join("count.yaml");
    std::fs::write(
        &mission,
        "version: 1\nname: count\noutcomes: [ok]\nsuccess: [ok]\ninitial: hello\nstates:\n  hello: {skill: Hello, transitions: {done: count}}\n  count:\n    skill: Count\n    params: {to: 3}\n    results: {counted: n}\n    transitions: {done: ok}\n",
    )
    .unwrap();
    let journal = dir.path().join("j.jsonl");
    let out = mission_cmd()
        .arg("--no-workspace-plugins")
        .arg("--plugins")
        .arg(&lib)
        .arg("run")
        .arg(&mission)
        .arg("-q")
        .arg("--journal")
        .arg(&journal)
        .args(["--listen", &format!("tcp/127.0.0.1:{}", mission_e2e::free_port())])
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(0), "{}", String::from_utf8_lossy(&out.stderr));
    let text = std::fs::read_to_string(&journal).unwrap();
    assert_eq!(text.matches("\"event\":\"skill_feedback\"").count(), 3, "{text}");
    assert!(text.contains("\"key\":\"n\",\"value\":3"), "{text}");
    assert!(
        text.contains("counted to 3") && text.contains("\"message\":\"hello\""),
        "{text}"
    );
}
