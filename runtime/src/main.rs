//! `mission`: see `mission --help`.
fn main() -> std::process::ExitCode {
    mission_runtime::cli::main()
}
