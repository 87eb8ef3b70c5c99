//! Out-of-process skill hosts.
//!
//! A host is the `mission` binary started as `mission skill-host PROTOCOL
//! FILE SHOWN` (the running binary itself, through `/proc/self/exe`, so a
//! rebuilt `mission` never serves an older runtime): it loads one plugin (from the runtime's sealed in-memory
//! snapshot of the file) and runs that plugin's skills when the runtime
//! asks, one run at a time. Every entry of the host table (feedback, logs,
//! host services, the zenoh calls) is forwarded over the host's pipes and
//! answered by the runtime with the very table an inline skill gets, so a
//! skill cannot tell where it runs. A host that dies (signal, any exit
//! code, out of memory) fails its state with the cause; a skill that
//! ignores its halt for the grace period is killed with its host. The
//! next run of that plugin gets a fresh host.

pub mod client;
pub mod server;
pub mod wire;
