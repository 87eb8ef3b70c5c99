//! The C ABI between the runtime (host) and a plugin.
//!
//! Everything that crosses the boundary is `#[repr(C)]`: plain integers,
//! borrowed byte strings ([`RStr`]) and owned byte buffers ([`RBytes`]) that
//! carry the function that frees them, so memory is always released by the
//! side that allocated it. Parameters, results and manifests cross as JSON; a run's outcome, flags
//! and message as a small binary frame around its results.
//!
//! A plugin exports exactly one symbol, [`ENTRY_SYMBOL`], a function that
//! returns a pointer to a static [`PluginHeader`]. The first three fields of
//! the header (ABI version, SDK version, rustc version) are frozen for every
//! future ABI version, so a host can always read them and refuse a plugin it
//! does not understand before touching anything else.
//!
//! Both tables ([`PluginVTable`] and [`HostApi`]) start with their own size in
//! bytes. New entries are only ever appended; a reader checks the size before
//! using an entry, so adding a host call (zenoh publish, subscribe, ...) does
//! not break plugins built against an older SDK of the same ABI version.

use std::ffi::c_void;

/// Version of the binary interface described in this module. Bumped whenever
/// a change is not a pure append to one of the tables, or when plugins come
/// to rely on entries an older host lacks.
///
/// - 1: lifecycle, feedback, log, generic `call`.
/// - 2: the zenoh bus calls (`bus_*`). A plugin built for 1 is refused with
///   both versions named, and must be rebuilt against this SDK.
/// - 3: a run returns a binary result frame
///   ([`crate::manifest::Reply`]) instead of JSON.
pub const ABI_VERSION: u32 = 3;

/// Version of this SDK crate, compared exactly by the host.
pub const SDK_VERSION: &str = env!("CARGO_PKG_VERSION");

/// `rustc --version` of the compiler that built this SDK, compared exactly by
/// the host.
pub const RUSTC_VERSION: &str = env!("MISSION_SDK_RUSTC_VERSION");

/// Name of the one symbol a plugin exports (without a trailing NUL).
pub const ENTRY_SYMBOL: &str = "mission_plugin_entry";

/// Signature of [`ENTRY_SYMBOL`].
pub type EntryFn = unsafe extern "C" fn() -> *const PluginHeader;

/// A borrowed UTF-8 (or raw) byte string. Valid only for the duration of the
/// call it is passed to, unless it points to static data.
#[repr(C)]
#[derive(Clone, Copy, Debug)]
pub struct RStr {
    /// First byte; may dangle when `len` is 0.
    pub ptr: *const u8,
    /// Length in bytes.
    pub len: usize,
}

// SAFETY: an RStr is a read-only view; the statics built from it point to
// immutable 'static data.
unsafe impl Sync for RStr {}
// SAFETY: see above.
unsafe impl Send for RStr {}

impl RStr {
    /// A view of a static string (usable in `static` items).
    pub const fn from_static(s: &'static str) -> Self {
        Self {
            ptr: s.as_ptr(),
            len: s.len(),
        }
    }

    /// A view of `bytes`, valid while `bytes` lives.
    pub fn new(bytes: &[u8]) -> Self {
        Self {
            ptr: bytes.as_ptr(),
            len: bytes.len(),
        }
    }

    /// The bytes viewed.
    ///
    /// # Safety
    /// `ptr` must point to `len` readable bytes that outlive `'a`.
    pub unsafe fn as_bytes<'a>(self) -> &'a [u8] {
        if self.len == 0 {
            &[]
        } else {
            // SAFETY: guaranteed by the caller.
            unsafe { std::slice::from_raw_parts(self.ptr, self.len) }
        }
    }

    /// The bytes viewed as text, with invalid UTF-8 replaced.
    ///
    /// # Safety
    /// Same as [`RStr::as_bytes`].
    pub unsafe fn to_string_lossy(self) -> String {
        // SAFETY: guaranteed by the caller.
        String::from_utf8_lossy(unsafe { self.as_bytes() }).into_owned()
    }
}

/// Frees a buffer allocated by the side that created an [`RBytes`].
pub type FreeFn = unsafe extern "C" fn(ptr: *mut u8, len: usize, cap: usize);

/// An owned byte buffer that knows how to free itself. The receiver reads it
/// and then calls [`RBytes::free`] (or [`RBytes::into_vec`], which copies and
/// frees), so the allocation is released by the allocator that made it.
#[repr(C)]
#[derive(Debug)]
pub struct RBytes {
    /// First byte (null for an empty buffer).
    pub ptr: *mut u8,
    /// Number of bytes.
    pub len: usize,
    /// Capacity of the allocation, passed back to `free`.
    pub cap: usize,
    /// Deallocator of the side that allocated; `None` for an empty buffer.
    pub free: Option<FreeFn>,
}

unsafe extern "C" fn free_vec(ptr: *mut u8, len: usize, cap: usize) {
    // SAFETY: only ever called with the parts of a Vec<u8> leaked by
    // RBytes::from_vec in this same binary.
    drop(unsafe { Vec::from_raw_parts(ptr, len, cap) });
}

impl RBytes {
    /// An empty buffer that owns nothing.
    pub const fn empty() -> Self {
        Self {
            ptr: std::ptr::null_mut(),
            len: 0,
            cap: 0,
            free: None,
        }
    }

    /// Hands a vector over; its memory is freed by this binary's allocator.
    pub fn from_vec(v: Vec<u8>) -> Self {
        let mut v = std::mem::ManuallyDrop::new(v);
        Self {
            ptr: v.as_mut_ptr(),
            len: v.len(),
            cap: v.capacity(),
            free: Some(free_vec),
        }
    }

    /// The bytes of the buffer.
    ///
    /// # Safety
    /// The buffer must have been built by [`RBytes::from_vec`] (in any
    /// binary) and not freed yet.
    pub unsafe fn as_slice(&self) -> &[u8] {
        if self.ptr.is_null() || self.len == 0 {
            &[]
        } else {
            // SAFETY: guaranteed by the caller.
            unsafe { std::slice::from_raw_parts(self.ptr, self.len) }
        }
    }

    /// Copies the bytes out and frees the buffer with its own deallocator.
    ///
    /// # Safety
    /// Same as [`RBytes::as_slice`].
    pub unsafe fn into_vec(self) -> Vec<u8> {
        // SAFETY: guaranteed by the caller.
        let v = unsafe { self.as_slice() }.to_vec();
        // SAFETY: guaranteed by the caller.
        unsafe { self.free() };
        v
    }

    /// Frees the buffer with the deallocator of the side that allocated it.
    ///
    /// # Safety
    /// Same as [`RBytes::as_slice`].
    pub unsafe fn free(self) {
        if let Some(f) = self.free {
            // SAFETY: guaranteed by the caller; parts come from from_vec.
            unsafe { f(self.ptr, self.len, self.cap) }
        }
    }
}

/// What a plugin's entry function points to. The first three fields are the
/// handshake and never change position; the vtable is only used after the
/// host has accepted all three.
#[repr(C)]
#[derive(Debug)]
pub struct PluginHeader {
    /// [`ABI_VERSION`] of the SDK the plugin was built with.
    pub abi_version: u32,
    /// [`SDK_VERSION`] of the SDK the plugin was built with.
    pub sdk_version: RStr,
    /// [`RUSTC_VERSION`] of the compiler that built the plugin.
    pub rustc_version: RStr,
    /// The plugin's functions.
    pub vtable: *const PluginVTable,
}

// SAFETY: the header is an immutable static.
unsafe impl Sync for PluginHeader {}

/// Returns the plugin's manifest as JSON (see `PluginManifest`).
pub type ManifestFn = unsafe extern "C" fn() -> RBytes;

/// Runs skill number `skill` (its index in the manifest) to completion and
/// returns its result frame ([`crate::manifest::Reply`]). Blocks; the host cancels through
/// [`HostApi::cancelled`] / [`HostApi::wait`].
pub type RunFn = unsafe extern "C" fn(skill: u32, args: *const RunArgs, host: *const HostApi) -> RBytes;

/// The functions of a plugin.
#[repr(C)]
#[derive(Debug)]
pub struct PluginVTable {
    /// `size_of::<PluginVTable>()` as the plugin knows it.
    pub size: usize,
    /// See [`ManifestFn`].
    pub manifest: ManifestFn,
    /// See [`RunFn`].
    pub run: RunFn,
}

/// The arguments of one skill run.
#[repr(C)]
#[derive(Debug)]
pub struct RunArgs {
    /// `size_of::<RunArgs>()` as the host knows it.
    pub size: usize,
    /// Seed for the skill's random generator, derived by the runtime from the
    /// run's seed, the state path and the attempt number.
    pub seed: u64,
    /// 0 for the first attempt, then 1, 2, ... for retries.
    pub attempt: u32,
    /// Full path of the state running the skill, e.g. `namo/clear/Clear`.
    pub state: RStr,
    /// The skill's parameters as a JSON object, blackboard references
    /// already resolved.
    pub params: RStr,
}

/// Calls the host offers a running skill. `ctx` is opaque to the plugin and
/// is passed back to every function.
#[repr(C)]
#[derive(Debug)]
pub struct HostApi {
    /// `size_of::<HostApi>()` as the host knows it. A plugin must check it
    /// before using an entry appended after the ones listed here.
    pub size: usize,
    /// The host's context for this run.
    pub ctx: *mut c_void,
    /// True once the skill has been asked to halt (state exit, timeout,
    /// abort, Ctrl-C).
    pub cancelled: unsafe extern "C" fn(ctx: *mut c_void) -> bool,
    /// Blocks for up to `seconds` or until the skill is asked to halt;
    /// returns true when it was asked to halt.
    pub wait: unsafe extern "C" fn(ctx: *mut c_void, seconds: f64) -> bool,
    /// Seconds left before the state's deadline; `f64::INFINITY` when the
    /// state has none.
    pub time_left: unsafe extern "C" fn(ctx: *mut c_void) -> f64,
    /// True while the mission is paused.
    pub paused: unsafe extern "C" fn(ctx: *mut c_void) -> bool,
    /// Reports progress: a JSON value, journaled as `skill_feedback`.
    pub feedback: unsafe extern "C" fn(ctx: *mut c_void, json: RStr),
    /// Logs a message (level: 0 error, 1 warn, 2 info, 3 debug, 4 trace).
    pub log: unsafe extern "C" fn(ctx: *mut c_void, level: u32, message: RStr),
    /// Generic, named host service: `service` selects it, `request` is its
    /// JSON request. Returns a JSON reply (`{"error": ...}` for an unknown
    /// service). Lets hosts offer new services without an ABI change.
    pub call: unsafe extern "C" fn(ctx: *mut c_void, service: RStr, request: RStr) -> RBytes,

    // ---- ABI 2: the zenoh bus of the host's one session. ----
    // Every call returns a [`BusStatus`] code (or a handle > 0); on
    // `BUS_ERROR` the host fills `out` with a UTF-8 message.
    /// Publishes `payload` on the concrete key `key` (reliable, Block).
    pub bus_put: unsafe extern "C" fn(ctx: *mut c_void, key: RStr, payload: RStr, out: *mut RBytes) -> i32,
    /// Subscribes to `key` (samples) or, with `liveliness`, watches the
    /// liveliness tokens matching it (present ones first). Samples are
    /// queued, at most `capacity`; when full, new ones are dropped. Returns
    /// a handle > 0, or a negative status.
    pub bus_subscribe:
        unsafe extern "C" fn(ctx: *mut c_void, key: RStr, capacity: u32, liveliness: bool, out: *mut RBytes) -> i64,
    /// Waits up to `timeout` seconds for the next sample of subscription
    /// `handle`; on `BUS_OK`, `out` holds it as one [`wire`] frame (flag 1
    /// put, 0 delete).
    pub bus_recv: unsafe extern "C" fn(ctx: *mut c_void, handle: i64, timeout: f64, out: *mut RBytes) -> i32,
    /// Queries `key` (with `payload` unless it is empty), collecting the
    /// replies that arrive within `timeout` seconds into `out` as [`wire`]
    /// frames (flag 1 reply, 0 error reply).
    pub bus_query:
        unsafe extern "C" fn(ctx: *mut c_void, key: RStr, payload: RStr, timeout: f64, out: *mut RBytes) -> i32,
    /// Declares a liveliness token on `key`; returns a handle > 0.
    pub bus_token: unsafe extern "C" fn(ctx: *mut c_void, key: RStr, out: *mut RBytes) -> i64,
    /// Lists the liveliness tokens alive that match `key` (waiting up to
    /// `timeout` seconds) into `out` as [`wire`] frames with empty payloads.
    pub bus_alive: unsafe extern "C" fn(ctx: *mut c_void, key: RStr, timeout: f64, out: *mut RBytes) -> i32,
    /// Undeclares a subscription or token. Everything a skill declared is
    /// also undeclared by the host when the skill's run ends.
    pub bus_undeclare: unsafe extern "C" fn(ctx: *mut c_void, handle: i64),
}

/// Status codes of the `bus_*` host calls.
pub type BusStatus = i32;
/// Done (for `bus_recv`: a sample is in `out`).
pub const BUS_OK: BusStatus = 0;
/// Nothing arrived before the timeout.
pub const BUS_TIMEOUT: BusStatus = 1;
/// The skill was asked to halt while waiting.
pub const BUS_HALTED: BusStatus = -1;
/// The call failed; `out` holds the message.
pub const BUS_ERROR: BusStatus = -2;
/// The host runs without a zenoh session.
pub const BUS_UNAVAILABLE: BusStatus = -3;

/// The framing of bus records in an [`RBytes`]: a sequence of frames, each
/// `flag: u8, key_len: u32 LE, key, payload_len: u32 LE, payload`.
pub mod wire {
    /// One record.
    #[derive(Debug, Clone, PartialEq, Eq)]
    pub struct Frame {
        /// Meaning depends on the call (put/delete, reply/error).
        pub flag: bool,
        /// A key expression.
        pub key: String,
        /// Bytes.
        pub payload: Vec<u8>,
    }

    /// Appends one frame to `out`.
    pub fn push(out: &mut Vec<u8>, flag: bool, key: &str, payload: &[u8]) {
        out.push(u8::from(flag));
        out.extend_from_slice(&(key.len() as u32).to_le_bytes());
        out.extend_from_slice(key.as_bytes());
        out.extend_from_slice(&(payload.len() as u32).to_le_bytes());
        out.extend_from_slice(payload);
    }

    /// Reads every frame; `None` when the bytes are not well framed.
    pub fn parse(mut b: &[u8]) -> Option<Vec<Frame>> {
        fn take<'a>(b: &mut &'a [u8], n: usize) -> Option<&'a [u8]> {
            if b.len() < n {
                return None;
            }
            let (h, t) = b.split_at(n);
            *b = t;
            Some(h)
        }
        fn len(b: &mut &[u8]) -> Option<usize> {
            let h = take(b, 4)?;
            Some(u32::from_le_bytes([h[0], h[1], h[2], h[3]]) as usize)
        }
        let mut out = Vec::new();
        while !b.is_empty() {
            let flag = take(&mut b, 1)?[0] != 0;
            let n = len(&mut b)?;
            let key = String::from_utf8(take(&mut b, n)?.to_vec()).ok()?;
            let n = len(&mut b)?;
            let payload = take(&mut b, n)?.to_vec();
            out.push(Frame { flag, key, payload });
        }
        Some(out)
    }
}

/// Returns true when a table of `size` bytes contains the field that ends
/// at byte `end` (`offset_of!(T, field) + size_of::<FieldType>()`).
pub const fn table_has(size: usize, end: usize) -> bool {
    size >= end
}

/// `bus_*` entries for a host without a zenoh session (a unit-test host,
/// a benchmark): every call answers [`BUS_UNAVAILABLE`], and a skill sees
/// `BusError::Unavailable`.
pub mod no_bus {
    use super::{BUS_UNAVAILABLE, RBytes, RStr};
    use std::ffi::c_void;

    /// See [`super::HostApi::bus_put`].
    pub extern "C" fn put(_: *mut c_void, _: RStr, _: RStr, _: *mut RBytes) -> i32 {
        BUS_UNAVAILABLE
    }
    /// See [`super::HostApi::bus_subscribe`].
    pub extern "C" fn subscribe(_: *mut c_void, _: RStr, _: u32, _: bool, _: *mut RBytes) -> i64 {
        i64::from(BUS_UNAVAILABLE)
    }
    /// See [`super::HostApi::bus_recv`].
    pub extern "C" fn recv(_: *mut c_void, _: i64, _: f64, _: *mut RBytes) -> i32 {
        BUS_UNAVAILABLE
    }
    /// See [`super::HostApi::bus_query`].
    pub extern "C" fn query(_: *mut c_void, _: RStr, _: RStr, _: f64, _: *mut RBytes) -> i32 {
        BUS_UNAVAILABLE
    }
    /// See [`super::HostApi::bus_token`].
    pub extern "C" fn token(_: *mut c_void, _: RStr, _: *mut RBytes) -> i64 {
        i64::from(BUS_UNAVAILABLE)
    }
    /// See [`super::HostApi::bus_alive`].
    pub extern "C" fn alive(_: *mut c_void, _: RStr, _: f64, _: *mut RBytes) -> i32 {
        BUS_UNAVAILABLE
    }
    /// See [`super::HostApi::bus_undeclare`].
    pub extern "C" fn undeclare(_: *mut c_void, _: i64) {}
}
