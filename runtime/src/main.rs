//! `mission`: see `mission --help`.
fn main() -> std::process::ExitCode {
    // Before any thread: freed memory stays with the process (see
    // `mission_runtime::memory`).
    mission_runtime::engine::memory::keep_freed_memory();
    // `mission skill-host PROTOCOL FILE SHOWN` serves one plugin's skills to a
    // runtime over its pipes (see `mission_runtime::hosting`). Dispatched
    // before anything else so it starts fast and prints nothing on stdout.
    let args: Vec<std::ffi::OsString> = std::env::args_os().collect();
    if args.len() == 5 && args[1] == mission_runtime::plugins::hosting::client::HOST_SUBCOMMAND {
        mission_runtime::plugins::hosting::server::serve(
            &args[2].to_string_lossy(),
            std::path::Path::new(&args[3]),
            std::path::Path::new(&args[4]),
        );
    }
    mission_runtime::cli::main()
}
