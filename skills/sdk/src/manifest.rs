//! What a plugin tells the host about itself and what a skill run returns.
//! The manifest crosses the boundary as JSON; a run's result as a small
//! binary frame ([`RunResult::encode`], [`Reply`]), so a skill that
//! returns at once costs no JSON on either side.

use serde::{Deserialize, Serialize};
use serde_json::Value;

/// Every skill may end with this outcome: it returned an error, panicked,
/// got parameters it could not read, or returned an outcome it does not
/// declare. A state that does not handle it passes it up to its machine.
pub const ERROR_OUTCOME: &str = "error";

/// A plugin and the skills it provides.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct PluginManifest {
    /// Cargo package name of the plugin.
    pub plugin: String,
    /// Cargo package version of the plugin.
    pub version: String,
    /// The skills, in the order the host addresses them (by index).
    pub skills: Vec<SkillManifest>,
}

/// What the runtime needs to validate a state that runs a skill.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SkillManifest {
    /// Name used in mission files (`skill: Name`).
    pub name: String,
    /// One-line description shown by `mission skills`.
    pub description: String,
    /// Outcomes the skill can end with (besides [`ERROR_OUTCOME`]).
    pub outcomes: Vec<String>,
    /// JSON Schema of the parameters object.
    pub params: Value,
    /// JSON Schema of the results object.
    pub results: Value,
    /// JSON Schema of the skill's feedback values (`null`: undeclared).
    #[serde(default, skip_serializing_if = "Value::is_null")]
    pub feedback: Value,
}

/// What one skill run ended with.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RunResult {
    /// The outcome name.
    pub outcome: String,
    /// Results to write to the blackboard (an object), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub results: Option<Value>,
    /// A human-readable explanation, journaled with the outcome.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    /// True when the skill stopped because it was asked to halt.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub halted: bool,
    /// True when the outcome is the result of a panic inside the skill.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub panicked: bool,
}

/// Frame flags (byte 0 of an encoded result).
const HALTED: u8 = 1;
const PANICKED: u8 = 2;
const MESSAGE: u8 = 4;
const RESULTS: u8 = 8;

/// A run's result as it crosses the boundary (ABI 3), borrowing its
/// strings: what a plugin encodes ([`Reply::encode_into`]) and the host
/// reads back without copying ([`Reply::parse`]).
///
/// The frame: byte 0 holds flags (1 halted, 2 panicked, 4 a message
/// follows, 8 results follow), then the outcome (`u32` little-endian
/// length, UTF-8 bytes), the message when flagged (the same), and when
/// flagged the results, a JSON object, to the end.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reply<'a> {
    /// The outcome name.
    pub outcome: &'a str,
    /// The message, if any.
    pub message: Option<&'a str>,
    /// The results as JSON, if any (read only when someone needs them).
    pub results: Option<&'a [u8]>,
    /// The skill stopped because it was asked to halt.
    pub halted: bool,
    /// The outcome is the result of a panic.
    pub panicked: bool,
}

impl<'a> Reply<'a> {
    /// An outcome with no message or results.
    pub fn outcome(outcome: &'a str) -> Self {
        Self {
            outcome,
            message: None,
            results: None,
            halted: false,
            panicked: false,
        }
    }

    /// An [`ERROR_OUTCOME`] with a message.
    pub fn error(message: &'a str) -> Self {
        Self {
            message: Some(message),
            ..Self::outcome(ERROR_OUTCOME)
        }
    }

    /// The frame.
    pub fn encode(&self) -> Vec<u8> {
        let mut out = Vec::new();
        self.encode_into(&mut out);
        out
    }

    /// The frame, into `out` (cleared first, its memory reused).
    pub fn encode_into(&self, out: &mut Vec<u8>) {
        let text = |out: &mut Vec<u8>, s: &str| {
            let s = &s.as_bytes()[..s.len().min(u32::MAX as usize)];
            out.extend_from_slice(&(s.len() as u32).to_le_bytes());
            out.extend_from_slice(s);
        };
        out.clear();
        let len = |s: Option<&[u8]>| s.map_or(0, <[u8]>::len);
        out.reserve(9 + self.outcome.len() + len(self.message.map(str::as_bytes)) + len(self.results));
        let flag = |on: bool, f: u8| if on { f } else { 0 };
        out.push(
            flag(self.halted, HALTED)
                | flag(self.panicked, PANICKED)
                | flag(self.message.is_some(), MESSAGE)
                | flag(self.results.is_some(), RESULTS),
        );
        text(out, self.outcome);
        if let Some(m) = self.message {
            text(out, m);
        }
        if let Some(r) = self.results {
            out.extend_from_slice(r);
        }
    }

    /// Reads a frame built by [`Reply::encode_into`].
    pub fn parse(bytes: &'a [u8]) -> Result<Self, String> {
        let (&flags, mut rest) = bytes.split_first().ok_or("an empty result")?;
        let mut text = |what: &str| -> Result<&'a str, String> {
            let (len, tail) = rest
                .split_first_chunk::<4>()
                .ok_or_else(|| format!("the result ends before its {what}"))?;
            let len = u32::from_le_bytes(*len) as usize;
            if tail.len() < len {
                return Err(format!("the result's {what} is cut short"));
            }
            let (s, tail) = tail.split_at(len);
            rest = tail;
            if s.is_ascii() {
                // SAFETY: ASCII is UTF-8 (outcomes and most messages are
                // ASCII: checked first, as it is the cheaper test).
                return Ok(unsafe { std::str::from_utf8_unchecked(s) });
            }
            std::str::from_utf8(s).map_err(|_| format!("the result's {what} is not UTF-8"))
        };
        let outcome = text("outcome")?;
        let message = if flags & MESSAGE != 0 {
            Some(text("message")?)
        } else {
            None
        };
        Ok(Self {
            outcome,
            message,
            results: (flags & RESULTS != 0).then_some(rest),
            halted: flags & HALTED != 0,
            panicked: flags & PANICKED != 0,
        })
    }

    /// The results parsed (`None` when absent or not JSON).
    pub fn results_value(&self) -> Option<Value> {
        self.results.and_then(|r| serde_json::from_slice(r).ok())
    }

    /// An owned copy.
    pub fn to_result(&self) -> RunResult {
        RunResult {
            outcome: self.outcome.to_owned(),
            results: self.results_value(),
            message: self.message.map(str::to_owned),
            halted: self.halted,
            panicked: self.panicked,
        }
    }
}

impl RunResult {
    /// This result as a frame ([`Reply`]).
    pub fn encode(&self) -> Vec<u8> {
        let results = self.results.as_ref().map(|r| serde_json::to_vec(r).unwrap_or_default());
        Reply {
            outcome: &self.outcome,
            message: self.message.as_deref(),
            results: results.as_deref(),
            halted: self.halted,
            panicked: self.panicked,
        }
        .encode()
    }

    /// Reads a frame ([`Reply::parse`]) into an owned result.
    pub fn decode(bytes: &[u8]) -> Result<Self, String> {
        Reply::parse(bytes).map(|r| r.to_result())
    }

    /// An [`ERROR_OUTCOME`] with a message.
    pub fn error(message: impl Into<String>) -> Self {
        Self {
            outcome: ERROR_OUTCOME.to_owned(),
            results: None,
            message: Some(message.into()),
            halted: false,
            panicked: false,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn result_frames_round_trip_and_damaged_ones_are_refused() {
        let r = RunResult {
            outcome: "done".into(),
            results: Some(serde_json::json!({"value": 3})),
            message: Some("fine".into()),
            halted: true,
            panicked: false,
        };
        let frame = r.encode();
        assert_eq!(RunResult::decode(&frame), Ok(r));
        let bare = Reply::outcome("done").encode();
        assert_eq!(bare, [0, 4, 0, 0, 0, b'd', b'o', b'n', b'e']);
        let back = Reply::parse(&bare).unwrap();
        assert_eq!((back.outcome, back.message, back.results), ("done", None, None));
        // Flags, outcome and message: 17 bytes; the results run to the end.
        for cut in 0..17 {
            assert!(Reply::parse(&frame[..cut]).is_err(), "cut at {cut}");
        }
        let mut bad = bare.clone();
        bad[5] = 0xff;
        assert!(Reply::parse(&bad).unwrap_err().contains("UTF-8"));
    }
}
