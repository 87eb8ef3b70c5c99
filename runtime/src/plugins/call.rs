//! One skill call's arguments and what it returned: the types shared by
//! the inline path (`plugins::plugin`) and the skill hosts
//! (`plugins::hosting`).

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
/// without copying through [`Returned::reply`].
pub struct Returned(Frame);

impl std::fmt::Debug for Returned {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.reply().fmt(f)
    }
}

impl Returned {
    /// An `error` outcome with `message`, made by the runtime.
    pub fn error(message: impl AsRef<str>) -> Self {
        Self(Frame::Own(Reply::error(message.as_ref()).encode()))
    }

    /// As [`Returned::error`], for a skill stopped by a halt.
    pub fn halted_error(message: impl AsRef<str>) -> Self {
        Self(Frame::Own(
            Reply {
                halted: true,
                ..Reply::error(message.as_ref())
            }
            .encode(),
        ))
    }

    /// A frame from a skill host process, checked.
    pub(crate) fn from_host(bytes: Vec<u8>, plugin: &Path) -> Self {
        Self::checked(Frame::Own(bytes), plugin)
    }

    pub(crate) fn checked(frame: Frame, plugin: &Path) -> Self {
        match Reply::parse(frame.bytes()) {
            Ok(_) => Self(frame),
            Err(e) => Self::error(format!(
                "plugin {} returned an unreadable result: {e}",
                plugin.display()
            )),
        }
    }

    /// The result, borrowed from the frame.
    pub fn reply(&self) -> Reply<'_> {
        Reply::parse(self.0.bytes()).unwrap_or(Reply {
            outcome: mission_sdk::ERROR_OUTCOME,
            message: Some("unreadable result"),
            results: None,
            halted: false,
            panicked: false,
        })
    }

    /// The frame's bytes (what a skill host sends back).
    pub(crate) fn frame_bytes(&self) -> &[u8] {
        self.0.bytes()
    }
}
