//! The binary starts and identifies itself (and, as an integration test of
//! this package, makes cargo build `mission` for the end-to-end tests).

#[test]
fn mission_version_names_the_binary() {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_mission"))
        .arg("--version")
        .output()
        .expect("run mission");
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).starts_with("mission "));
}
