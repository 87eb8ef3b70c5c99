//! The reader's limits: a hostile document (huge, nested without end, an
//! alias bomb) is refused at the limit it crosses, with its place.

use super::Error;
use crate::model::diag::Pos;

/// The most nodes a document may hold once its aliases are expanded: a
/// 10,000-state mission of one-line states holds about 100,000 (ten per
/// state); a few lines of nested aliases can stand for billions (the
/// "billion laughs").
pub const MAX_NODES: usize = 250_000;

/// The deepest a document may nest collections: a mission nests states
/// in machines and tree nodes a few dozen levels at most, and a parser's
/// work per token grows with the depth (100,000 nested `[` kept libyaml's
/// scanner busy for minutes).
pub const MAX_DEPTH: usize = 512;

/// The largest document read: a 10,000-state mission is about 1 MB.
pub const MAX_BYTES: usize = 16 << 20;

/// An error when one more node would take the document beyond
/// [`MAX_NODES`].
pub(super) fn too_many(nodes: usize, pos: Pos) -> Result<(), Error> {
    if nodes <= MAX_NODES {
        return Ok(());
    }
    Err(Error::new(
        pos,
        format!("the document holds more than {MAX_NODES} nodes; split it into files (`include:`)"),
    ))
}

/// Where byte `offset` of `text` lies.
fn pos_at_byte(text: &str, offset: usize) -> Pos {
    let head = &text.as_bytes()[..offset.min(text.len())];
    let line = head.iter().filter(|b| **b == b'\n').count() + 1;
    let col = head.iter().rev().take_while(|b| **b != b'\n').count() + 1;
    Pos {
        line: u32::try_from(line).unwrap_or(u32::MAX),
        col: u32::try_from(col).unwrap_or(u32::MAX),
        len: 1,
    }
}

/// An error when one more collection would nest deeper than [`MAX_DEPTH`].
pub(super) fn too_deep(depth: usize, pos: Pos) -> Result<(), Error> {
    if depth < MAX_DEPTH {
        return Ok(());
    }
    Err(Error::new(
        pos,
        format!(
            "the document nests more than {MAX_DEPTH} collections deep; a mission needs a few dozen levels at most"
        ),
    ))
}

/// An error when the document is larger than [`MAX_BYTES`].
pub(super) fn too_big(text: &str) -> Result<(), Error> {
    if text.len() <= MAX_BYTES {
        return Ok(());
    }
    Err(Error::new(
        pos_at_byte(text, MAX_BYTES),
        format!(
            "the document is {} bytes, more than the {} MiB a file may be; split it into files (`include:`)",
            text.len(),
            MAX_BYTES >> 20
        ),
    ))
}

/// An error when aliases expand the document beyond [`MAX_NODES`].
pub(super) fn too_many_expanded(nodes: usize, pos: Pos) -> Result<(), Error> {
    if nodes <= MAX_NODES {
        return Ok(());
    }
    Err(Error::new(
        pos,
        format!("the aliases expand the document beyond {MAX_NODES} nodes; write the values out or nest fewer aliases"),
    ))
}
