//! Behaviour-tree nodes as written (docs/mission-format.md, "Behaviour-tree
//! nodes"): a composite's children, a decorator's child, and their options.
//!
//! A child is a state written as one (`{skill: Noop}`), or a named one
//! (`go: {skill: Sleep}`); the two are told apart by the first key: a state
//! starts with a state key. A composite is its list of children, or a
//! mapping with `children:` and its options; a decorator is its child, or a
//! mapping that starts with one of its options (`child:`, `times:`, ...).

use std::fmt;

use serde::Deserialize;
use serde::de::value::{MapAccessDeserializer, StringDeserializer};
use serde::de::{self, DeserializeSeed, Deserializer, MapAccess, SeqAccess, Visitor};

use super::{RawState, Spanned, fields_of};

/// One child of a tree node.
#[derive(Debug)]
pub struct RawChild {
    /// Its name, when written `NAME: {state}`; `None` for a state written
    /// directly (the builder names it after what it runs and its place).
    pub name: Option<Spanned<String>>,
    /// The state. Written directly, its place is that of the list item
    /// (or of the decorator) holding it.
    pub state: Spanned<Box<RawState>>,
}

/// A composite node's long form: `{children: [...], success: [...],
/// success_count: K, failure_count: F}`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawNode {
    /// The children, run in order (`parallel`: together).
    pub children: Vec<Spanned<RawChild>>,
    /// The children's outcomes that count as success (default: all but
    /// `skipped` and the failure outcomes).
    #[serde(default)]
    pub success: Option<Spanned<Vec<Spanned<String>>>>,
    /// `parallel`: how many children must succeed (-1: all).
    #[serde(default)]
    pub success_count: Option<Spanned<i64>>,
    /// `parallel`: how many children failing fail the node (-1: all).
    #[serde(default)]
    pub failure_count: Option<Spanned<i64>>,
}

/// A composite node (`sequence`, `fallback`, `reactive_sequence`,
/// `reactive_fallback`, `parallel`): a list of children, or [`RawNode`].
#[derive(Debug)]
pub struct RawComposite(pub RawNode);

/// A decorator's long form: `{child: {...}, times: N, ...}`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawDecorator {
    /// The decorated child.
    pub child: Box<Spanned<RawChild>>,
    /// The child's outcomes that count as success.
    #[serde(default)]
    pub success: Option<Spanned<Vec<Spanned<String>>>>,
    /// `repeat`: how many successes end it (-1: forever).
    #[serde(default)]
    pub times: Option<Spanned<i64>>,
    /// `retry_until_successful`: how many tries at most (-1: forever).
    #[serde(default)]
    pub attempts: Option<Spanned<i64>>,
    /// `delay`: seconds before the child starts.
    #[serde(default)]
    pub seconds: Option<Spanned<f64>>,
    /// `run_once`: after the first run, end `skipped` (true, the
    /// default) or with the first run's result (false).
    #[serde(default)]
    pub then_skip: Option<Spanned<bool>>,
}

/// A decorator: its child written directly (`inverter: {skill: Fail}`), or
/// [`RawDecorator`].
#[derive(Debug)]
pub struct RawWrap {
    /// What was written.
    pub node: RawDecorator,
    /// True when the child was written directly: it is then placed at the
    /// decorator.
    pub short: bool,
}

/// A mapping whose first key was read already: that key again, then the
/// rest.
struct Replay<A> {
    first: Option<String>,
    rest: A,
}

impl<'de, A: MapAccess<'de>> MapAccess<'de> for Replay<A> {
    type Error = A::Error;
    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, A::Error> {
        match self.first.take() {
            Some(k) => seed.deserialize(StringDeserializer::<A::Error>::new(k)).map(Some),
            None => self.rest.next_key_seed(seed),
        }
    }
    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, A::Error> {
        self.rest.next_value_seed(seed)
    }
}

/// The mapping `rest`, whose first key `first` was read, as a `T`.
fn replay<'de, T: Deserialize<'de>, A: MapAccess<'de>>(first: String, rest: A) -> Result<T, A::Error> {
    T::deserialize(MapAccessDeserializer::new(Replay {
        first: Some(first),
        rest,
    }))
}

/// The state under a child's name; the message says what was expected
/// when it is not a mapping (`- skil: Noop` is read as a child named
/// `skil`).
struct NamedState(RawState);

impl<'de> Deserialize<'de> for NamedState {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = NamedState;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str(
                    "the state of a named child (`NAME: {skill: ...}`); a child written as a state starts with a state key such as `skill`",
                )
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<NamedState, A::Error> {
                RawState::deserialize(MapAccessDeserializer::new(map)).map(NamedState)
            }
        }
        d.deserialize_map(V)
    }
}

/// A child from its mapping, whose first key `first` was read.
fn child_from<'de, A: MapAccess<'de>>(first: Spanned<String>, mut map: A) -> Result<RawChild, A::Error> {
    if fields_of::<RawState>().contains(&first.value.as_str()) {
        let pos = first.pos;
        let state = replay(first.value, map)?;
        return Ok(RawChild {
            name: None,
            state: Spanned { value: state, pos },
        });
    }
    let state: Spanned<NamedState> = map.next_value()?;
    if let Some(k) = map.next_key::<Spanned<String>>()? {
        return Err(de::Error::custom(format!(
            "`{}` is not a state key, so this child is named `{}`, but `{}` follows: a named child is `NAME: {{state}}` alone",
            first.value, first.value, k.value
        )));
    }
    Ok(RawChild {
        name: Some(first),
        state: Spanned {
            value: Box::new(state.value.0),
            pos: state.pos,
        },
    })
}

impl<'de> Deserialize<'de> for RawChild {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawChild;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a child: a state (`{skill: Noop}`) or a named one (`NAME: {skill: Noop}`)")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<RawChild, A::Error> {
                match map.next_key::<Spanned<String>>()? {
                    Some(first) => child_from(first, map),
                    None => Err(de::Error::custom("an empty child runs nothing")),
                }
            }
        }
        d.deserialize_map(V)
    }
}

impl<'de> Deserialize<'de> for RawComposite {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawComposite;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a list of children, or {children: [...], success: [...]}")
            }
            fn visit_seq<A: SeqAccess<'de>>(self, mut seq: A) -> Result<RawComposite, A::Error> {
                let mut children = Vec::new();
                while let Some(c) = seq.next_element()? {
                    children.push(c);
                }
                Ok(RawComposite(RawNode {
                    children,
                    success: None,
                    success_count: None,
                    failure_count: None,
                }))
            }
            fn visit_map<A: MapAccess<'de>>(self, map: A) -> Result<RawComposite, A::Error> {
                RawNode::deserialize(MapAccessDeserializer::new(map)).map(RawComposite)
            }
        }
        d.deserialize_any(V)
    }
}

impl<'de> Deserialize<'de> for RawWrap {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> Visitor<'de> for V {
            type Value = RawWrap;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("the child (a state, or `NAME: {state}`), or {child: {...}, ...}")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut map: A) -> Result<RawWrap, A::Error> {
                let Some(first) = map.next_key::<Spanned<String>>()? else {
                    return Err(de::Error::custom("a decorator needs a child"));
                };
                if fields_of::<RawDecorator>().contains(&first.value.as_str()) {
                    let node = replay(first.value, map)?;
                    return Ok(RawWrap { node, short: false });
                }
                let pos = first.pos;
                let child = child_from(first, map)?;
                let node = RawDecorator {
                    child: Box::new(Spanned { value: child, pos }),
                    success: None,
                    times: None,
                    attempts: None,
                    seconds: None,
                    then_skip: None,
                };
                Ok(RawWrap { node, short: true })
            }
        }
        d.deserialize_map(V)
    }
}
