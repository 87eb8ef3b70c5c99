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
fn sdk_and_rustc_version_mismatches_are_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    fake_in(dir.path());
    let (_, _, err) = skills_with(dir.path(), &[("FAKE_PLUGIN_SDK", "9.9.9")]);
    assert!(
        err.contains("mission-sdk version mismatch: the plugin has 9.9.9, this runtime has"),
        "{err}"
    );
    let (_, _, err) = skills_with(dir.path(), &[("FAKE_PLUGIN_RUSTC", "rustc 1.0.0 (ancient)")]);
    assert!(
        err.contains("rustc version mismatch: the plugin has rustc 1.0.0 (ancient), this runtime has rustc"),
        "{err}"
    );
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
}
