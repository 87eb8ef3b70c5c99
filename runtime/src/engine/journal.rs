//! The JSON Lines journal: one event per line, whole lines only, with
//! what survives a kill, a power cut and a full disk said here.

use std::fs::File;
use std::io::{self, BufWriter, Read, Seek, SeekFrom, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::Duration;

use super::events::{Event, Kind, Sink};

/// How long an event may wait in the journal's buffer before the flusher
/// thread writes it.
pub const JOURNAL_FLUSH_EVERY: Duration = Duration::from_millis(50);

/// What the journal asks the kernel to put on the disk before it goes on
/// (`--journal-sync`): what survives a power cut.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, clap::ValueEnum)]
pub enum JournalSync {
    /// Nothing: what the kernel has not written back is lost (on Linux up
    /// to about 30 s of it). A kill loses nothing more than a journal
    /// with a sync policy.
    #[default]
    Never,
    /// Every state's entry and exit, the start and end of the run and the
    /// control commands: a power cut loses at most the feedback and log
    /// lines of the running state.
    State,
    /// Every event.
    Event,
}

/// The JSON Lines journal: one event per line.
///
/// Events are written through to the operating system at the points a
/// resume depends on, and in between at most [`JOURNAL_FLUSH_EVERY`]
/// late:
/// - a state's entry, the start and end of the run, pause, resume and
///   control commands are written before the event returns, together with
///   everything buffered before them, in one write: a state's exit (with
///   the blackboard entries of its results) and the next state's entry go
///   to the file together, before the next skill is called;
/// - feedback, log lines, blackboard writes and exits are buffered, and a
///   thread writes them out within [`JOURNAL_FLUSH_EVERY`].
///
/// A process killed with SIGKILL keeps every event up to the last
/// state entry, and everything older than [`JOURNAL_FLUSH_EVERY`]; the
/// file may end in half a line (`mission resume` removes it). What reaches
/// the disk itself is the [`JournalSync`] policy's.
///
/// A write that fails (a full disk, a file size limit, a lost mount) ends
/// the journal: the line it cut short is removed from the file at once
/// (the file holds whole lines only), nothing more is written, the events
/// not written are counted, and the hook set with
/// [`JournalHealth::on_failure`] is called (the run halts or goes on, as
/// the caller's policy says).
#[derive(Debug)]
pub struct Journal {
    shared: Arc<JournalShared>,
    /// Whether the flusher thread runs (if it could not be started, every
    /// event is written at once).
    flusher: bool,
    sync: JournalSync,
    /// One event's line, reused.
    line: Vec<u8>,
}

/// A test hook: the journal's writes fail past this many bytes (with
/// `No space left on device`, as on a full disk).
pub const FAULT_AFTER_ENV: &str = "MISSION_JOURNAL_FAULT_AFTER";

/// The journal's file, failing past a byte budget when
/// [`FAULT_AFTER_ENV`] sets one.
#[derive(Debug)]
struct Out {
    file: File,
    left: u64,
}

impl Write for Out {
    fn write(&mut self, buf: &[u8]) -> io::Result<usize> {
        if self.left == 0 {
            return Err(io::Error::from_raw_os_error(libc::ENOSPC));
        }
        let n = buf.len().min(usize::try_from(self.left).unwrap_or(usize::MAX));
        let w = self.file.write(&buf[..n])?;
        self.left -= w as u64;
        Ok(w)
    }

    fn flush(&mut self) -> io::Result<()> {
        self.file.flush()
    }
}

/// Called once, on another thread, with what the failed write said.
type FailureHook = Box<dyn Fn(&str) + Send + Sync>;

struct JournalShared {
    out: Mutex<JournalOut>,
    stop: Condvar,
    hook: Mutex<Option<FailureHook>>,
}

impl std::fmt::Debug for JournalShared {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("JournalShared")
            .field("out", &self.out)
            .finish_non_exhaustive()
    }
}

#[derive(Debug)]
struct JournalOut {
    path: PathBuf,
    /// `None` once a write failed.
    w: Option<BufWriter<Out>>,
    /// Buffered bytes not yet written.
    dirty: bool,
    stopping: bool,
    /// Bytes of the file known whole (the lines up to the last flush that
    /// succeeded), and the lines among them this journal wrote.
    good: u64,
    good_lines: u64,
    /// Bytes and lines handed to the buffer since.
    pending: u64,
    pending_lines: u64,
    /// Events handed to the journal.
    handed: u64,
    /// What the failed write said, and how many lines this journal wrote
    /// that the file keeps.
    error: Option<String>,
    kept: u64,
}

impl JournalOut {
    fn flush(&mut self, sync: bool) -> Option<String> {
        let w = self.w.as_mut()?;
        if !self.dirty && !sync {
            return None;
        }
        let mut r = if self.dirty { w.flush() } else { Ok(()) };
        self.dirty = false;
        if r.is_ok() && sync {
            r = w.get_ref().file.sync_data();
        }
        match r {
            Ok(()) => {
                self.good += std::mem::take(&mut self.pending);
                self.good_lines += std::mem::take(&mut self.pending_lines);
                None
            }
            Err(e) => Some(self.fail(&e)),
        }
    }

    /// Ends the journal after `err`: the buffer is dropped unwritten, a
    /// line the failed write cut short is cut from the file.
    fn fail(&mut self, err: &io::Error) -> String {
        let why = err.to_string();
        if let Some(w) = self.w.take() {
            let (out, _unwritten) = w.into_parts();
            self.kept = self.good_lines + cut_torn_tail(&out.file, &self.path, self.good).unwrap_or(0);
        }
        tracing::error!(
            "journal {} write failed: {why}; nothing more is written to it",
            self.path.display()
        );
        self.error = Some(why.clone());
        why
    }
}

/// Cuts what follows the last whole line of `file` (at or after `good`,
/// where every line is known whole); returns how many whole lines it
/// found after `good`.
fn cut_torn_tail(file: &File, path: &Path, good: u64) -> io::Result<u64> {
    let meta = file.metadata()?;
    // A device (`/dev/full`) holds no lines to cut.
    if !meta.is_file() || meta.len() <= good {
        return Ok(0);
    }
    let mut tail = Vec::new();
    let mut r = File::open(path)?;
    r.seek(SeekFrom::Start(good))?;
    r.take(meta.len() - good).read_to_end(&mut tail)?;
    let keep = tail.iter().rposition(|b| *b == b'\n').map_or(0, |i| i + 1);
    if keep < tail.len() {
        file.set_len(good + keep as u64)?;
    }
    Ok(tail[..keep].iter().filter(|b| **b == b'\n').count() as u64)
}

/// Reserves `bytes` of disk for a file without changing its size
/// (`fallocate` with `FALLOC_FL_KEEP_SIZE`): a full disk is found now, and
/// the blocks are the file's as it grows.
fn reserve(file: &File, bytes: u64) -> io::Result<()> {
    use std::os::fd::AsRawFd;
    let len = libc::off_t::try_from(bytes).map_err(|_| io::Error::other("too large"))?;
    // SAFETY: a valid descriptor; fallocate reads only its arguments.
    let r = unsafe { libc::fallocate(file.as_raw_fd(), libc::FALLOC_FL_KEEP_SIZE, 0, len) };
    if r == 0 {
        Ok(())
    } else {
        Err(io::Error::last_os_error())
    }
}

impl Journal {
    /// Creates (or truncates) the journal file, creating its directory.
    pub fn create(path: &Path) -> io::Result<Self> {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)?;
        }
        Ok(Self::over(File::create(path)?, path, 0))
    }

    /// Opens an existing journal to go on writing it (`mission resume`).
    /// A last line cut short by the dead process is removed first, so the
    /// file stays one JSON object per line.
    pub fn append(path: &Path) -> io::Result<Self> {
        let text = std::fs::read(path)?;
        let keep = text.iter().rposition(|b| *b == b'\n').map_or(0, |i| i + 1);
        let f = std::fs::OpenOptions::new().write(true).open(path)?;
        f.set_len(keep as u64)?;
        drop(f);
        let f = std::fs::OpenOptions::new().append(true).open(path)?;
        Ok(Self::over(f, path, keep as u64))
    }

    /// Reserves `bytes` of disk for the journal beyond what it holds: an
    /// error (no space: `No space left on device`) before anything runs
    /// rather than in the middle of the run.
    pub fn reserve(&self, bytes: u64) -> io::Result<()> {
        let g = self.out();
        match &g.w {
            Some(w) => reserve(&w.get_ref().file, g.good + bytes),
            None => Ok(()),
        }
    }

    /// Sets what is synced to the disk ([`JournalSync`]).
    pub fn with_sync(mut self, sync: JournalSync) -> Self {
        self.sync = sync;
        self
    }

    fn over(file: File, path: &Path, len: u64) -> Self {
        let left = std::env::var(FAULT_AFTER_ENV)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(u64::MAX);
        let shared = Arc::new(JournalShared {
            out: Mutex::new(JournalOut {
                path: path.to_path_buf(),
                w: Some(BufWriter::with_capacity(64 * 1024, Out { file, left })),
                dirty: false,
                stopping: false,
                good: len,
                good_lines: 0,
                pending: 0,
                pending_lines: 0,
                handed: 0,
                error: None,
                kept: 0,
            }),
            stop: Condvar::new(),
            hook: Mutex::new(None),
        });
        let s = Arc::clone(&shared);
        let flusher = std::thread::Builder::new()
            .name("journal-flush".into())
            .spawn(move || {
                let mut g = s.out.lock().unwrap_or_else(|e| e.into_inner());
                while !g.stopping {
                    g = s
                        .stop
                        .wait_timeout(g, JOURNAL_FLUSH_EVERY)
                        .unwrap_or_else(|e| e.into_inner())
                        .0;
                    if let Some(why) = g.flush(false) {
                        drop(g);
                        failed(&s, why);
                        g = s.out.lock().unwrap_or_else(|e| e.into_inner());
                    }
                }
            })
            .is_ok();
        Self {
            shared,
            flusher,
            sync: JournalSync::Never,
            line: Vec::with_capacity(512),
        }
    }

    fn out(&self) -> MutexGuard<'_, JournalOut> {
        self.shared.out.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// A handle that says, after the run, whether every event was written.
    pub fn health(&self) -> JournalHealth {
        JournalHealth(Arc::clone(&self.shared))
    }
}

/// Calls the failure hook, on a thread of its own (the hook may halt the
/// run, whose events come back through the bus that is calling the
/// journal now).
fn failed(shared: &Arc<JournalShared>, why: String) {
    let s = Arc::clone(shared);
    let spawned = std::thread::Builder::new()
        .name("journal-failed".into())
        .spawn(move || {
            if let Some(hook) = s.hook.lock().unwrap_or_else(|e| e.into_inner()).as_ref() {
                hook(&why);
            }
        });
    if let Err(e) = spawned {
        tracing::error!("cannot report the journal's failure: {e}");
    }
}

/// Whether a [`Journal`] wrote every event (see [`Journal::health`]).
#[derive(Debug, Clone)]
pub struct JournalHealth(Arc<JournalShared>);

impl JournalHealth {
    /// `None` when every event so far was written; else what the failed
    /// write said and how many events were not written (the file keeps
    /// whole lines only: one the failed write cut short is not in it).
    pub fn problem(&self) -> Option<(String, u64)> {
        let g = self.0.out.lock().unwrap_or_else(|e| e.into_inner());
        g.error.clone().map(|e| (e, g.handed.saturating_sub(g.kept)))
    }

    /// Calls `hook` (once, on a thread of its own) when a write fails; at
    /// once if one has failed already.
    pub fn on_failure(&self, hook: impl Fn(&str) + Send + Sync + 'static) {
        *self.0.hook.lock().unwrap_or_else(|e| e.into_inner()) = Some(Box::new(hook));
        let why = self.0.out.lock().unwrap_or_else(|e| e.into_inner()).error.clone();
        if let Some(why) = why {
            failed(&self.0, why);
        }
    }

    /// Drops the hook set with [`JournalHealth::on_failure`] (it may hold
    /// what holds the journal: a run's executor).
    pub fn forget_failure_hook(&self) {
        self.0.hook.lock().unwrap_or_else(|e| e.into_inner()).take();
    }
}

impl Drop for Journal {
    /// Writes what is buffered; the flusher thread ends on its own (not
    /// joined: on a busy machine waiting for it to be scheduled took
    /// milliseconds).
    fn drop(&mut self) {
        let mut g = self.out();
        g.stopping = true;
        let why = g.flush(self.sync != JournalSync::Never);
        drop(g);
        self.shared.stop.notify_all();
        if let Some(why) = why {
            failed(&self.shared, why);
        }
    }
}

impl Sink for Journal {
    fn event(&mut self, e: &Event) {
        self.line.clear();
        if let Err(err) = serde_json::to_writer(&mut self.line, e) {
            tracing::error!("journal: an event could not be encoded: {err}");
            return;
        }
        self.line.push(b'\n');
        let mut g = self.shared.out.lock().unwrap_or_else(|e| e.into_inner());
        g.handed += 1;
        // After a failed write nothing more is written (it would only add
        // torn lines); the events are counted.
        let Some(w) = g.w.as_mut() else { return };
        let why = match w.write_all(&self.line) {
            Ok(()) => {
                g.dirty = true;
                g.pending += self.line.len() as u64;
                g.pending_lines += 1;
                let state = matches!(
                    e.event,
                    Kind::StateEntered
                        | Kind::StateExited
                        | Kind::MissionStarted
                        | Kind::MissionResumed
                        | Kind::MissionFinished
                        | Kind::Command
                );
                let sync = match self.sync {
                    JournalSync::Never => false,
                    JournalSync::State => state,
                    JournalSync::Event => true,
                };
                let durable = !matches!(
                    e.event,
                    Kind::SkillFeedback | Kind::SkillLog | Kind::BlackboardSet | Kind::StateExited
                );
                if durable || sync || !self.flusher {
                    g.flush(sync)
                } else {
                    None
                }
            }
            Err(err) => Some(g.fail(&err)),
        };
        drop(g);
        if let Some(why) = why {
            failed(&self.shared, why);
        }
    }
}
