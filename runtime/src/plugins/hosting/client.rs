//! The runtime's side of hosted skills: private snapshots of plugin files,
//! host processes (spawned, pooled, watched, killed), and one skill run
//! through a host with every host call served by the runtime's own table.

use std::collections::VecDeque;
use std::fs::File;
use std::io::{BufRead, BufReader};
use std::os::fd::AsRawFd;
use std::os::unix::process::{CommandExt, ExitStatusExt};
use std::path::{Path, PathBuf};
use std::process::{Child, ChildStdin, Command, ExitStatus, Stdio};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use crate::plugins::call::Returned;
use mission_sdk::abi::{BUS_ERROR, HostApi, RBytes, RStr};

use super::wire::{self, Op, ToHost, ToRuntime};

/// Environment variable naming the skill host executable (default: the
/// `mission` binary itself, found beside the running executable).
pub const HOST_ENV: &str = "MISSION_SKILL_HOST";

/// The subcommand of `mission` that serves as a skill host.
pub const HOST_SUBCOMMAND: &str = "skill-host";

/// Descriptor a host finds its plugin snapshot on.
const SNAPSHOT_FD: i32 = 3;

/// How long a host may take to load its plugin and say hello.
const HELLO_TIMEOUT: Duration = Duration::from_secs(60);

/// How often a running hosted skill's halt and pause are looked at.
const POLL: Duration = Duration::from_millis(2);

/// A private, in-memory copy of a plugin file (a sealed `memfd`). Hosts
/// (and inline loading) map the copy, never the file, so rebuilding or
/// overwriting the file in place (`cp`) cannot pull pages from under a
/// running skill.
#[derive(Debug)]
pub struct Snapshot {
    file: File,
    /// The file it was copied from (what messages name).
    pub shown: PathBuf,
}

impl Snapshot {
    /// Copies `path` into a new memfd.
    pub fn take(path: &Path) -> std::io::Result<Self> {
        let mut src = File::open(path)?;
        let name = std::ffi::CString::new("mission-plugin").unwrap_or_default();
        // SAFETY: plain syscall with a valid NUL-terminated name.
        let fd = unsafe { libc::memfd_create(name.as_ptr(), libc::MFD_CLOEXEC | libc::MFD_ALLOW_SEALING) };
        if fd < 0 {
            return Err(std::io::Error::last_os_error());
        }
        // SAFETY: fd is a fresh descriptor we own.
        let mut file = unsafe { <File as std::os::fd::FromRawFd>::from_raw_fd(fd) };
        std::io::copy(&mut src, &mut file)?;
        // Seal it: nobody, this process included, can change it now.
        // SAFETY: fcntl on our own descriptor.
        unsafe {
            libc::fcntl(
                fd,
                libc::F_ADD_SEALS,
                libc::F_SEAL_SHRINK | libc::F_SEAL_GROW | libc::F_SEAL_WRITE | libc::F_SEAL_SEAL,
            );
        }
        Ok(Self {
            file,
            shown: path.to_owned(),
        })
    }

    /// The same snapshot on descriptor `fd` (close-on-exec, as every
    /// snapshot is), replacing whatever `fd` was.
    pub fn renumber(self, fd: i32) -> std::io::Result<Self> {
        let old = self.file.as_raw_fd();
        if old == fd {
            return Ok(self);
        }
        // SAFETY: dup3 onto a descriptor number the caller hands over.
        if unsafe { libc::dup3(old, fd, libc::O_CLOEXEC) } < 0 {
            return Err(std::io::Error::last_os_error());
        }
        // SAFETY: `fd` now is our own copy of the memfd.
        let file = unsafe { <File as std::os::fd::FromRawFd>::from_raw_fd(fd) };
        Ok(Self {
            file,
            shown: self.shown,
        })
    }

    /// A path this process can `dlopen` the snapshot by.
    pub fn proc_path(&self) -> PathBuf {
        PathBuf::from(format!("/proc/self/fd/{}", self.file.as_raw_fd()))
    }
}

/// The executable that serves as skill host: [`HOST_ENV`], else a `mission`
/// binary beside the running executable or one directory up (test and
/// bench binaries live in `target/<profile>/deps/`).
pub fn host_exe() -> Option<PathBuf> {
    if let Some(p) = std::env::var_os(HOST_ENV) {
        return Some(PathBuf::from(p));
    }
    let exe = std::env::current_exe().ok()?;
    let name = format!("mission{}", std::env::consts::EXE_SUFFIX);
    if exe.file_name().is_some_and(|n| n == name.as_str()) {
        // This very binary, even if the file was rebuilt since it started:
        // a host always speaks the runtime's protocol.
        return Some(PathBuf::from("/proc/self/exe"));
    }
    let dir = exe.parent()?;
    [dir.join(&name), dir.parent()?.join(&name)]
        .into_iter()
        .find(|p| p.is_file())
}

/// Why a host process ended, in words: `SIGSEGV (segmentation fault)`,
/// `exit 3`, ...
pub fn describe(status: ExitStatus) -> String {
    if let Some(sig) = status.signal() {
        let name = match sig {
            libc::SIGSEGV => "SIGSEGV (segmentation fault)",
            libc::SIGABRT => "SIGABRT (abort)",
            libc::SIGBUS => "SIGBUS (bus error: a mapped file was truncated or is corrupt)",
            libc::SIGKILL => "SIGKILL (killed: by the watchdog, `kill -9` or the out-of-memory killer)",
            libc::SIGFPE => "SIGFPE (arithmetic fault)",
            libc::SIGILL => "SIGILL (illegal instruction)",
            libc::SIGTERM => "SIGTERM",
            libc::SIGINT => "SIGINT",
            _ => "",
        };
        if name.is_empty() {
            format!("signal {sig}")
        } else {
            name.to_owned()
        }
    } else {
        match status.code() {
            Some(c) => format!("exit {c}"),
            None => "an unknown status".to_owned(),
        }
    }
}

/// The status, with the line of the host's last output that says most
/// (an allocation failure, a panic, a fatal runtime error), else its last
/// line.
fn last_words(status: &str, tail: &[String]) -> String {
    const TELLING: [&str; 4] = ["memory allocation of", "panicked at", "fatal runtime error", "error"];
    let telling = TELLING
        .iter()
        .find_map(|k| tail.iter().rev().find(|l| l.contains(k)))
        .or_else(|| tail.iter().rev().find(|l| !l.trim().is_empty()));
    let oom = tail.iter().any(|l| l.contains("memory allocation of"));
    let status = if oom {
        format!("{status}, out of memory")
    } else {
        status.to_owned()
    };
    match telling {
        Some(l) => format!("{status}; it said: {}", l.trim()),
        None => status,
    }
}

/// One host process serving one plugin.
#[derive(Debug)]
pub struct HostProc {
    child: Child,
    to: Option<ChildStdin>,
    from: flume::Receiver<ToRuntime>,
    stderr: Arc<Mutex<VecDeque<String>>>,
    err_thread: Option<std::thread::JoinHandle<()>>,
}

impl HostProc {
    /// Starts a host for the plugin in `snapshot`.
    pub fn spawn(exe: &Path, snapshot: &Snapshot) -> std::io::Result<Self> {
        let src = snapshot.file.as_raw_fd();
        let mut cmd = Command::new(exe);
        cmd.arg(HOST_SUBCOMMAND)
            .arg(wire::PROTOCOL.to_string())
            .arg(format!("/proc/self/fd/{SNAPSHOT_FD}"))
            .arg(&snapshot.shown)
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            // Its own process group: the terminal's Ctrl-C goes to the
            // runtime, which halts the skill; the host is not killed by it.
            .process_group(0);
        // SAFETY: dup2 and fcntl are async-signal-safe; they run in the
        // child between fork and exec and give the snapshot a fixed
        // descriptor that survives exec. dup2 clears close-on-exec on the
        // copy, but when the snapshot already is that descriptor it does
        // nothing at all: the flag must then be cleared by hand, or exec
        // closes it and the host's dlopen of /proc/self/fd/3 opens whatever
        // takes the number next (seen: a pipe, and a host hung in dlopen).
        unsafe {
            cmd.pre_exec(move || {
                let r = if src == SNAPSHOT_FD {
                    libc::fcntl(src, libc::F_SETFD, 0)
                } else {
                    libc::dup2(src, SNAPSHOT_FD)
                };
                if r < 0 {
                    return Err(std::io::Error::last_os_error());
                }
                Ok(())
            });
        }
        let mut child = cmd.spawn()?;
        let to = child
            .stdin
            .take()
            .ok_or_else(|| std::io::Error::other("no stdin pipe"))?;
        let out = child
            .stdout
            .take()
            .ok_or_else(|| std::io::Error::other("no stdout pipe"))?;
        let err = child
            .stderr
            .take()
            .ok_or_else(|| std::io::Error::other("no stderr pipe"))?;
        let (tx, from) = flume::unbounded();
        std::thread::Builder::new()
            .name("skill-host out".into())
            .spawn(move || {
                let mut r = BufReader::new(out);
                while let Ok(Some(m)) = wire::read_to_runtime(&mut r) {
                    if tx.send(m).is_err() {
                        break;
                    }
                }
            })?;
        let stderr = Arc::new(Mutex::new(VecDeque::new()));
        let tail = Arc::clone(&stderr);
        let err_thread = std::thread::Builder::new()
            .name("skill-host err".into())
            .spawn(move || {
                for line in BufReader::new(err).lines().map_while(Result::ok) {
                    // What the plugin prints goes where it would go inline.
                    eprintln!("{line}");
                    let mut t = tail.lock().unwrap_or_else(|e| e.into_inner());
                    if t.len() == 64 {
                        t.pop_front();
                    }
                    t.push_back(line);
                }
            })?;
        Ok(Self {
            child,
            to: Some(to),
            from,
            stderr,
            err_thread: Some(err_thread),
        })
    }

    /// Waits for the host's hello: the plugin's manifest (JSON), or the
    /// reason it was refused or crashed.
    pub fn hello(&mut self) -> Result<Vec<u8>, String> {
        match self.from.recv_timeout(HELLO_TIMEOUT) {
            Ok(ToRuntime::Hello(m)) => Ok(m),
            Ok(ToRuntime::Refused(r)) => Err(r),
            Ok(other) => Err(format!("its host sent {other:?} before its hello")),
            Err(flume::RecvTimeoutError::Timeout) => {
                self.kill();
                Err(format!(
                    "loading it took more than {} s; its host was killed",
                    HELLO_TIMEOUT.as_secs()
                ))
            }
            Err(flume::RecvTimeoutError::Disconnected) => Err(format!("the loader crashed on it: {}", self.death())),
        }
    }

    fn kill(&mut self) {
        let _ = self.child.kill();
    }

    /// Waits for the (dead or dying) process and says how it ended, with
    /// the last lines it wrote.
    fn death(&mut self) -> String {
        let status = match self.child.wait() {
            Ok(s) => describe(s),
            Err(e) => format!("unknown ({e})"),
        };
        // The stderr reader ends at the dead host's end of file.
        if let Some(t) = self.err_thread.take() {
            let _ = t.join();
        }
        let tail: Vec<String> = self
            .stderr
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .drain(..)
            .collect();
        last_words(&status, &tail)
    }

    fn send(&mut self, m: &ToHost) -> bool {
        self.to.as_mut().is_some_and(|to| wire::send(to, &m.encode()).is_ok())
    }
}

impl Drop for HostProc {
    fn drop(&mut self) {
        // Closing stdin ends an idle host; one that does not go is killed.
        drop(self.to.take());
        let end = Instant::now() + Duration::from_millis(500);
        while matches!(self.child.try_wait(), Ok(None)) {
            if Instant::now() >= end {
                let _ = self.child.kill();
                let _ = self.child.wait();
                return;
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    }
}

/// How a hosted run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Ended {
    Returned,
    Killed,
    Died,
}

/// A plugin whose skills run in host processes.
#[derive(Debug)]
pub struct Hosted {
    exe: PathBuf,
    snapshot: Snapshot,
    idle: Mutex<Vec<HostProc>>,
}

impl Hosted {
    /// Starts the first host for `snapshot` and reads the manifest: the
    /// safe probe of a plugin file. The host is kept for the first run.
    pub fn probe(exe: &Path, snapshot: Snapshot) -> Result<(Self, Vec<u8>), String> {
        let mut p = HostProc::spawn(exe, &snapshot)
            .map_err(|e| format!("cannot start the skill host {}: {e}", exe.display()))?;
        let manifest = p.hello()?;
        Ok((
            Self {
                exe: exe.to_owned(),
                snapshot,
                idle: Mutex::new(vec![p]),
            },
            manifest,
        ))
    }

    /// The snapshot the hosts load.
    pub fn snapshot(&self) -> &Snapshot {
        &self.snapshot
    }

    fn checkout(&self) -> Result<HostProc, String> {
        if let Some(p) = self.idle.lock().unwrap_or_else(|e| e.into_inner()).pop() {
            return Ok(p);
        }
        let mut p =
            HostProc::spawn(&self.exe, &self.snapshot).map_err(|e| format!("cannot start a skill host: {e}"))?;
        p.hello().map(|_| p)
    }

    /// Runs skill `index` in a host and serves its host calls from `api`
    /// until it returns, dies, or ignores a halt for `grace` (then it is
    /// killed with its host).
    pub fn run(&self, index: u32, call: &crate::plugins::call::Call<'_>, api: &HostApi, grace: Duration) -> Returned {
        let mut p = match self.checkout() {
            Ok(p) => p,
            Err(e) => return Returned::error(format!("{}: {e}", self.snapshot.shown.display())),
        };
        // SAFETY: api comes from the executor for this run; its functions
        // accept its ctx for the run's duration.
        let cancelled = || unsafe { (api.cancelled)(api.ctx) };
        let paused = || unsafe { (api.paused)(api.ctx) };
        let mut was_paused = paused();
        let started = p.send(&ToHost::Run {
            index,
            seed: call.seed,
            attempt: call.attempt,
            state: call.state.to_owned(),
            params: call.params.to_vec(),
            // SAFETY: as above.
            time_left: unsafe { (api.time_left)(api.ctx) },
            paused: was_paused,
        });
        let mut halt_sent: Option<Instant> = None;
        let mut result = None;
        let ended = if !started {
            Ended::Died
        } else {
            loop {
                match p.from.recv_timeout(POLL) {
                    Ok(ToRuntime::Done(bytes)) => {
                        result = Some(bytes);
                        break Ended::Returned;
                    }
                    Ok(ToRuntime::Feedback(j)) => unsafe { (api.feedback)(api.ctx, RStr::new(&j)) },
                    Ok(ToRuntime::Log { level, message }) => unsafe { (api.log)(api.ctx, level, RStr::new(&message)) },
                    Ok(ToRuntime::Undeclare(h)) => unsafe { (api.bus_undeclare)(api.ctx, h) },
                    Ok(ToRuntime::Call { id, op }) => {
                        let (code, out) = serve(api, op);
                        if !p.send(&ToHost::Reply { id, code, out }) {
                            break Ended::Died;
                        }
                    }
                    Ok(ToRuntime::Hello(_) | ToRuntime::Refused(_)) => {}
                    Err(flume::RecvTimeoutError::Disconnected) => break Ended::Died,
                    Err(flume::RecvTimeoutError::Timeout) => {}
                }
                let now_paused = paused();
                if now_paused != was_paused {
                    was_paused = now_paused;
                    let _ = p.send(&ToHost::Paused(now_paused));
                }
                match halt_sent {
                    None if cancelled() => {
                        halt_sent = Some(Instant::now());
                        let _ = p.send(&ToHost::Cancel);
                    }
                    Some(t) if t.elapsed() >= grace => {
                        p.kill();
                        break Ended::Killed;
                    }
                    _ => {}
                }
            }
        };
        match ended {
            Ended::Returned => {
                let bytes = result.unwrap_or_default();
                self.idle.lock().unwrap_or_else(|e| e.into_inner()).push(p);
                Returned::from_host(bytes, &self.snapshot.shown)
            }
            Ended::Killed => {
                let _ = p.death();
                Returned::halted_error(format!(
                    "killed: the skill did not return within {} s of its halt; its host process was killed",
                    grace.as_secs_f64()
                ))
            }
            Ended::Died => {
                let how = p.death();
                Returned::error(format!("the skill's host process died: {how}"))
            }
        }
    }
}

/// Answers one host call of a hosted skill with the runtime's own table.
fn serve(api: &HostApi, op: Op) -> (i64, Vec<u8>) {
    let mut out = RBytes::empty();
    let o: *mut RBytes = &mut out;
    // SAFETY: every entry of the runtime's table accepts its ctx for the
    // run, borrowed strings valid for the call and a writable `out`.
    let code = unsafe {
        match op {
            Op::Service { service, request } => {
                let r = (api.call)(api.ctx, RStr::new(service.as_bytes()), RStr::new(&request));
                return (0, r.into_vec());
            }
            Op::Put { key, payload } => i64::from((api.bus_put)(
                api.ctx,
                RStr::new(key.as_bytes()),
                RStr::new(&payload),
                o,
            )),
            Op::Subscribe {
                key,
                capacity,
                liveliness,
            } => (api.bus_subscribe)(api.ctx, RStr::new(key.as_bytes()), capacity, liveliness, o),
            Op::Recv { handle, timeout } => i64::from((api.bus_recv)(api.ctx, handle, timeout, o)),
            Op::Query { key, payload, timeout } => i64::from((api.bus_query)(
                api.ctx,
                RStr::new(key.as_bytes()),
                RStr::new(&payload),
                timeout,
                o,
            )),
            Op::Token { key } => (api.bus_token)(api.ctx, RStr::new(key.as_bytes()), o),
            Op::Alive { key, timeout } => i64::from((api.bus_alive)(api.ctx, RStr::new(key.as_bytes()), timeout, o)),
            Op::Wait { seconds } => i64::from((api.wait)(api.ctx, seconds)),
            Op::TimeLeft => return (0, (api.time_left)(api.ctx).to_le_bytes().to_vec()),
        }
    };
    // SAFETY: `out` is empty or was filled by the runtime's from_vec.
    let bytes = unsafe { out.into_vec() };
    if code == i64::from(BUS_ERROR) && bytes.is_empty() {
        return (code, b"host call failed".to_vec());
    }
    (code, bytes)
}
