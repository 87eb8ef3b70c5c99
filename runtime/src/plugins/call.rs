//! One skill call's arguments and what it returned: the types shared by
//! the inline path (`plugins::plugin`) and the skill hosts
//! (`plugins::hosting`).

use std::ops::Range;
use std::path::Path;

use mission_sdk::abi::RBytes;
use mission_sdk::manifest::Reply;

/// One skill call's arguments.
#[derive(Debug)]
pub struct Call<'a> {
    /// Full state path.
    pub state: &'a str,
    /// Parameters as JSON.
    pub params: &'a [u8],
    /// Seed for the skill's generator.
    pub seed: u64,
    /// Attempt number.
    pub attempt: u32,
}

/// The bytes of a result frame.
pub(crate) enum Frame {
    /// The plugin's buffer (inline): read in place, freed by its allocator.
    Plugin(RBytes),
    /// Bytes of this process (from a skill host, or an error made here).
    Own(Vec<u8>),
}

impl Frame {
    pub(crate) fn bytes(&self) -> &[u8] {
        match self {
            // SAFETY: the plugin's `dispatch` built it from a Vec<u8>, and
            // it is freed (by the plugin's own `free`) only on drop.
            Self::Plugin(b) => unsafe { b.as_slice() },
            Self::Own(v) => v,
        }
    }
}

impl Drop for Frame {
    fn drop(&mut self) {
        if let Self::Plugin(b) = self {
            let b = std::mem::replace(b, RBytes::empty());
            // SAFETY: as in bytes; freed once.
            unsafe { b.free() };
        }
    }
}

/// What one skill run returned: its result frame, checked to be readable
/// (an unreadable one is replaced by an `error` naming the plugin), read
/// without copying through [`Returned::reply`]. The frame is decoded once,
/// when it is checked: [`Returned::reply`] reads the places found then.
pub struct Returned {
    frame: Frame,
    at: Spans,
}

/// Where a checked frame's texts lie (byte ranges of the frame) and its
/// flags.
struct Spans {
    outcome: Range<usize>,
    message: Option<Range<usize>>,
    results: Option<Range<usize>>,
    halted: bool,
    panicked: bool,
}

impl Spans {
    /// The places of `r`'s parts within `bytes`, which `r` was parsed from.
    fn of(r: &Reply<'_>, bytes: &[u8]) -> Self {
        let base = bytes.as_ptr() as usize;
        let range = |s: &[u8]| {
            let start = s.as_ptr() as usize - base;
            start..start + s.len()
        };
        Self {
            outcome: range(r.outcome.as_bytes()),
            message: r.message.map(|m| range(m.as_bytes())),
            results: r.results.map(range),
            halted: r.halted,
            panicked: r.panicked,
        }
    }
}

impl std::fmt::Debug for Returned {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.reply().fmt(f)
    }
}

impl Returned {
    /// An `error` outcome with `message`, made by the runtime.
    pub fn error(message: impl AsRef<str>) -> Self {
        Self::own(Reply::error(message.as_ref()).encode())
    }

    /// As [`Returned::error`], for a skill stopped by a halt.
    pub fn halted_error(message: impl AsRef<str>) -> Self {
        Self::own(
            Reply {
                halted: true,
                ..Reply::error(message.as_ref())
            }
            .encode(),
        )
    }

    /// A frame the runtime encoded itself (always readable: were it not,
    /// its outcome would read as empty, which no transition takes).
    fn own(bytes: Vec<u8>) -> Self {
        let frame = Frame::Own(bytes);
        let at = match Reply::parse(frame.bytes()) {
            Ok(r) => Spans::of(&r, frame.bytes()),
            Err(_) => Spans {
                outcome: 0..0,
                message: None,
                results: None,
                halted: false,
                panicked: false,
            },
        };
        Self { frame, at }
    }

    /// A frame from a skill host process, checked.
    pub(crate) fn from_host(bytes: Vec<u8>, plugin: &Path) -> Self {
        Self::checked(Frame::Own(bytes), plugin)
    }

    pub(crate) fn checked(frame: Frame, plugin: &Path) -> Self {
        let at = match Reply::parse(frame.bytes()) {
            Ok(r) => Spans::of(&r, frame.bytes()),
            Err(e) => {
                return Self::error(format!(
                    "plugin {} returned an unreadable result: {e}",
                    plugin.display()
                ));
            }
        };
        Self { frame, at }
    }

    /// The result, borrowed from the frame.
    pub fn reply(&self) -> Reply<'_> {
        let bytes = self.frame.bytes();
        // SAFETY: `checked` found these ranges of these same bytes (a
        // frame is never changed) to be UTF-8 when it parsed them.
        let text = |r: &Range<usize>| unsafe { std::str::from_utf8_unchecked(&bytes[r.clone()]) };
        Reply {
            outcome: text(&self.at.outcome),
            message: self.at.message.as_ref().map(text),
            results: self.at.results.as_ref().map(|r| &bytes[r.clone()]),
            halted: self.at.halted,
            panicked: self.at.panicked,
        }
    }

    /// The frame's bytes (what a skill host sends back).
    pub(crate) fn frame_bytes(&self) -> &[u8] {
        self.frame.bytes()
    }
}
