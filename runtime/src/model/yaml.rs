//! The mission file's YAML, read into a tree that keeps every node's place,
//! and a serde deserializer over that tree.
//!
//! The events come from libyaml, the reference YAML parser, as translated
//! to Rust by `unsafe-libyaml` (already in the build: zenoh reads its
//! configuration with it). A mission of 1,000 states parses in about a
//! fifth of the time serde-saphyr took (see docs/benchmarks.md, "Loading"). The tree
//! gives anchors and aliases, merge keys (`<<`), the YAML 1.2 core schema
//! for plain scalars (strict booleans: `true` and `false` only, in any of
//! the three cases of the core schema), and refuses duplicate keys.
//! [`Spanned`] values read through [`from_node`] learn their node's place.

mod limits;

pub use limits::{MAX_BYTES, MAX_DEPTH, MAX_NODES};
use limits::{too_deep, too_many};
use std::collections::{HashMap, HashSet};
use std::fmt;
use std::marker::PhantomData;

use serde::de::{self, DeserializeSeed, Deserializer, IntoDeserializer, MapAccess, SeqAccess, Visitor};

use crate::model::diag::Pos;

/// One node of the document and where it starts.
#[derive(Debug, Clone)]
pub struct Node {
    /// Where the node starts (for an alias: where the alias is).
    pub pos: Pos,
    /// What it is.
    pub kind: Kind,
}

/// A node's content.
#[derive(Debug, Clone)]
pub enum Kind {
    /// A scalar; `plain` when written without quotes or a tag, so the core
    /// schema decides whether it is a null, a boolean or a number.
    Scalar {
        /// The text.
        text: String,
        /// Unquoted and untagged.
        plain: bool,
    },
    /// A sequence.
    Seq(Vec<Node>),
    /// A mapping, in file order (merge keys resolved).
    Map(Vec<(Node, Node)>),
}

/// A YAML or deserialization error, with the place it points at.
#[derive(Debug, Clone)]
pub struct Error {
    /// Where; `None` until a node claims it.
    pub pos: Option<Pos>,
    /// What.
    pub message: String,
}

impl Error {
    fn new(pos: Pos, message: impl Into<String>) -> Self {
        Self {
            pos: Some(pos),
            message: message.into(),
        }
    }

    /// The error, placed at `pos` unless a deeper node placed it already.
    fn at(mut self, pos: Pos) -> Self {
        self.pos.get_or_insert(pos);
        self
    }
}

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for Error {}

impl de::Error for Error {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        Self {
            pos: None,
            message: msg.to_string(),
        }
    }
}

fn pos_of(m: unsafe_libyaml::yaml_mark_t, len: u64) -> Pos {
    Pos {
        line: u32::try_from(m.line + 1).unwrap_or(u32::MAX),
        col: u32::try_from(m.column + 1).unwrap_or(u32::MAX),
        len: u32::try_from(len.max(1)).unwrap_or(u32::MAX),
    }
}

/// libyaml's parser, deleted when dropped.
struct Parser(Box<unsafe_libyaml::yaml_parser_t>);

impl Parser {
    /// A parser over `text`, which must outlive it.
    fn new(text: &str) -> Result<Self, Error> {
        let mut raw = Box::new(std::mem::MaybeUninit::<unsafe_libyaml::yaml_parser_t>::uninit());
        // SAFETY: libyaml initialises the whole struct when it succeeds;
        // on failure nothing was allocated and the memory is dropped as
        // uninitialised bytes.
        unsafe {
            if unsafe_libyaml::yaml_parser_initialize(raw.as_mut_ptr()).fail {
                return Err(Error::new(
                    Pos::START,
                    "the YAML parser could not start (out of memory)",
                ));
            }
            let raw: Box<unsafe_libyaml::yaml_parser_t> = Box::from_raw(Box::into_raw(raw).cast());
            let mut p = Self(raw);
            unsafe_libyaml::yaml_parser_set_input_string(&mut *p.0, text.as_ptr(), text.len() as u64);
            Ok(p)
        }
    }

    /// The next event, copied out of libyaml's.
    fn next(&mut self) -> Result<Event, Error> {
        let mut ev = std::mem::MaybeUninit::<unsafe_libyaml::yaml_event_t>::uninit();
        // SAFETY: the parser is initialised and its input outlives it; on
        // success libyaml fills the event, which is read through its type's
        // union member and then deleted once.
        unsafe {
            if unsafe_libyaml::yaml_parser_parse(&mut *self.0, ev.as_mut_ptr()).fail {
                return Err(self.error());
            }
            let mut ev = ev.assume_init();
            let out = Event::from_raw(&ev);
            unsafe_libyaml::yaml_event_delete(&mut ev);
            Ok(out)
        }
    }

    /// The parser's error, as libyaml words it.
    fn error(&self) -> Error {
        let p = &*self.0;
        // SAFETY: libyaml's problem and context are null or static C strings.
        let text = |s: *const std::ffi::c_char| unsafe {
            if s.is_null() {
                None
            } else {
                Some(std::ffi::CStr::from_ptr(s).to_string_lossy().into_owned())
            }
        };
        let problem = text(p.problem).unwrap_or_else(|| "invalid YAML".to_owned());
        let message = match text(p.context) {
            Some(c) => format!(
                "{problem} ({c} that starts at line {}, column {})",
                p.context_mark.line + 1,
                p.context_mark.column + 1
            ),
            None => problem,
        };
        Error::new(pos_of(p.problem_mark, 1), message)
    }
}

impl Drop for Parser {
    fn drop(&mut self) {
        // SAFETY: initialised in `new`, deleted once.
        unsafe { unsafe_libyaml::yaml_parser_delete(&mut *self.0) }
    }
}

/// What the tree builder needs of an event.
enum Event {
    End,
    Scalar {
        pos: Pos,
        anchor: Option<String>,
        text: String,
        plain: bool,
    },
    Alias {
        pos: Pos,
        name: String,
    },
    SeqStart {
        pos: Pos,
        anchor: Option<String>,
    },
    MapStart {
        pos: Pos,
        anchor: Option<String>,
    },
    CollectionEnd,
    Other,
}

impl Event {
    /// # Safety
    /// `ev` is an event libyaml filled.
    unsafe fn from_raw(ev: &unsafe_libyaml::yaml_event_t) -> Self {
        use unsafe_libyaml::*;
        // SAFETY (for the helpers): libyaml's strings are null or
        // null-terminated; a scalar's value has `length` bytes.
        let cstr = |s: *const u8| unsafe {
            (!s.is_null()).then(|| std::ffi::CStr::from_ptr(s.cast()).to_string_lossy().into_owned())
        };
        let start = ev.start_mark;
        let len = ev.end_mark.index.saturating_sub(start.index);
        unsafe {
            match ev.type_ {
                YAML_STREAM_END_EVENT => Self::End,
                YAML_SCALAR_EVENT => {
                    let s = ev.data.scalar;
                    let bytes = std::slice::from_raw_parts(s.value, usize::try_from(s.length).unwrap_or(0));
                    let tag = cstr(s.tag);
                    let plain = s.style == YAML_PLAIN_SCALAR_STYLE && tag.is_none();
                    Self::Scalar {
                        pos: pos_of(start, len),
                        anchor: cstr(s.anchor),
                        text: String::from_utf8_lossy(bytes).into_owned(),
                        plain,
                    }
                }
                YAML_ALIAS_EVENT => Self::Alias {
                    pos: pos_of(start, len),
                    name: cstr(ev.data.alias.anchor).unwrap_or_default(),
                },
                YAML_SEQUENCE_START_EVENT => Self::SeqStart {
                    pos: pos_of(start, 1),
                    anchor: cstr(ev.data.sequence_start.anchor),
                },
                YAML_MAPPING_START_EVENT => Self::MapStart {
                    pos: pos_of(start, 1),
                    anchor: cstr(ev.data.mapping_start.anchor),
                },
                YAML_SEQUENCE_END_EVENT | YAML_MAPPING_END_EVENT => Self::CollectionEnd,
                _ => Self::Other,
            }
        }
    }
}

/// An open mapping: the key waiting for its value, and the entries.
type OpenMap = (Option<Node>, Vec<(Node, Node)>);

/// An open collection while the tree is built.
struct Open {
    pos: Pos,
    anchor: Option<String>,
    /// A mapping's state; `None` for a sequence.
    map: Option<OpenMap>,
    /// A sequence's items.
    items: Vec<Node>,
}

/// Nodes in a tree.
fn size(n: &Node) -> usize {
    1 + match &n.kind {
        Kind::Scalar { .. } => 0,
        Kind::Seq(items) => items.iter().map(size).sum(),
        Kind::Map(entries) => entries.iter().map(|(k, v)| size(k) + size(v)).sum(),
    }
}

/// Puts a finished node where it belongs: in the collection open around
/// it, or as the root (the first document only).
fn attach(stack: &mut [Open], root: &mut Option<Node>, done: Node) {
    match stack.last_mut() {
        None => {
            if root.is_none() {
                *root = Some(done);
            }
        }
        Some(Open {
            map: Some((key, entries)),
            ..
        }) => match key.take() {
            None => *key = Some(done),
            Some(k) => entries.push((k, done)),
        },
        Some(o) => o.items.push(done),
    }
}

/// Parses the first document of `text` into a tree (an empty document is
/// a null).
pub fn parse(text: &str) -> Result<Node, Error> {
    limits::too_big(text)?;
    let mut parser = Parser::new(text)?;
    // Anchored nodes and their sizes.
    let mut anchors: HashMap<String, (Node, usize)> = HashMap::new();
    let mut nodes = 0usize;
    let mut stack: Vec<Open> = Vec::new();
    let mut root: Option<Node> = None;
    loop {
        let done = match parser.next()? {
            Event::End => break,
            Event::Other => continue,
            Event::Scalar {
                pos,
                anchor,
                text,
                plain,
            } => {
                let n = Node {
                    pos,
                    kind: Kind::Scalar { text, plain },
                };
                nodes += 1;
                too_many(nodes, pos)?;
                if let Some(a) = anchor {
                    anchors.insert(a, (n.clone(), 1));
                }
                n
            }
            Event::Alias { pos, name } => {
                let Some((n, count)) = anchors.get(&name) else {
                    return Err(Error::new(pos, format!("unknown anchor `{name}`")));
                };
                nodes += count;
                limits::too_many_expanded(nodes, pos)?;
                Node { pos, ..n.clone() }
            }
            Event::SeqStart { pos, anchor } => {
                too_deep(stack.len(), pos)?;
                stack.push(Open {
                    pos,
                    anchor,
                    map: None,
                    items: Vec::new(),
                });
                continue;
            }
            Event::MapStart { pos, anchor } => {
                too_deep(stack.len(), pos)?;
                stack.push(Open {
                    pos,
                    anchor,
                    map: Some((None, Vec::new())),
                    items: Vec::new(),
                });
                continue;
            }
            Event::CollectionEnd => {
                let Some(o) = stack.pop() else {
                    return Err(Error::new(Pos::START, "unbalanced YAML collections"));
                };
                let kind = match o.map {
                    Some((_, entries)) => Kind::Map(merged(entries)?),
                    None => Kind::Seq(o.items),
                };
                let n = Node { pos: o.pos, kind };
                nodes += 1;
                too_many(nodes, o.pos)?;
                if let Some(a) = o.anchor {
                    let count = size(&n);
                    anchors.insert(a, (n.clone(), count));
                }
                n
            }
        };
        attach(&mut stack, &mut root, done);
    }
    Ok(root.unwrap_or(Node {
        pos: Pos::START,
        kind: Kind::Scalar {
            text: String::new(),
            plain: true,
        },
    }))
}

fn key_text(n: &Node) -> Option<&str> {
    match &n.kind {
        Kind::Scalar { text, .. } => Some(text),
        _ => None,
    }
}

/// `entries` with its merge keys (`<<: *base` or `<<: [*a, *b]`) resolved:
/// the merged mappings' entries stand where the `<<` stood, unless the
/// mapping sets the key itself or an earlier merged mapping did. A key
/// written twice is an error.
fn merged(entries: Vec<(Node, Node)>) -> Result<Vec<(Node, Node)>, Error> {
    let is_merge = |k: &Node| matches!(&k.kind, Kind::Scalar { text, plain: true } if text == "<<");
    // Small mappings (a state's keys, its parameters) are checked pairwise;
    // a hash set only pays for itself on long ones (the states).
    let keys = entries
        .iter()
        .filter(|(k, _)| !is_merge(k))
        .filter_map(|(k, _)| Some((key_text(k)?, k.pos)));
    let duplicate = if entries.len() <= 16 {
        keys.clone()
            .enumerate()
            .find(|(i, (t, _))| keys.clone().take(*i).any(|(u, _)| u == *t))
            .map(|(_, k)| k)
    } else {
        let mut seen: HashSet<&str> = HashSet::with_capacity(entries.len());
        keys.into_iter().find(|(t, _)| !seen.insert(t))
    };
    if let Some((t, pos)) = duplicate {
        return Err(Error::new(pos, format!("duplicate key `{t}`")));
    }
    if !entries.iter().any(|(k, _)| is_merge(k)) {
        return Ok(entries);
    }
    let explicit: Vec<String> = entries
        .iter()
        .filter(|(k, _)| !is_merge(k))
        .filter_map(|(k, _)| key_text(k).map(str::to_owned))
        .collect();
    let mut taken: Vec<String> = Vec::new();
    let mut out = Vec::with_capacity(entries.len());
    for (k, v) in entries {
        if !is_merge(&k) {
            out.push((k, v));
            continue;
        }
        let sources = match v.kind {
            Kind::Map(m) => vec![m],
            Kind::Seq(items) => items
                .into_iter()
                .map(|n| match n.kind {
                    Kind::Map(m) => Ok(m),
                    _ => Err(Error::new(
                        n.pos,
                        "a merge key (`<<`) takes a mapping or a list of mappings",
                    )),
                })
                .collect::<Result<_, _>>()?,
            _ => {
                return Err(Error::new(
                    v.pos,
                    "a merge key (`<<`) takes a mapping or a list of mappings",
                ));
            }
        };
        for m in sources {
            for (mk, mv) in m {
                let t = key_text(&mk).map(str::to_owned);
                if let Some(t) = t {
                    if explicit.contains(&t) || taken.contains(&t) {
                        continue;
                    }
                    taken.push(t);
                }
                out.push((mk, mv));
            }
        }
    }
    Ok(out)
}

/// The serde name [`Spanned`] asks for; [`from_node`]'s deserializer
/// answers it with the node's place and value.
const SPANNED: &str = "$mission::Spanned";
const SPANNED_FIELDS: &[&str] = &["line", "col", "len", "value"];

/// A value and the place of the node it was read from.
#[derive(Debug, Clone)]
pub struct Spanned<T> {
    /// The value.
    pub value: T,
    /// Where its node starts.
    pub pos: Pos,
}

impl<'de, T: de::Deserialize<'de>> de::Deserialize<'de> for Spanned<T> {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V<T>(PhantomData<T>);
        impl<'de, T: de::Deserialize<'de>> Visitor<'de> for V<T> {
            type Value = Spanned<T>;
            fn expecting(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
                f.write_str("a YAML node")
            }
            fn visit_map<A: MapAccess<'de>>(self, mut m: A) -> Result<Spanned<T>, A::Error> {
                let mut pos = Pos::START;
                let mut value = None;
                while let Some(k) = m.next_key::<&str>()? {
                    match k {
                        "line" => pos.line = m.next_value()?,
                        "col" => pos.col = m.next_value()?,
                        "len" => pos.len = m.next_value()?,
                        _ => value = Some(m.next_value()?),
                    }
                }
                let value = value.ok_or_else(|| de::Error::missing_field("value"))?;
                Ok(Spanned { value, pos })
            }
        }
        d.deserialize_struct(SPANNED, SPANNED_FIELDS, V(PhantomData))
    }
}

/// Reads a `T` from `node`.
pub fn from_node<'a, T: de::Deserialize<'a>>(node: &'a Node) -> Result<T, Error> {
    T::deserialize(NodeDe(node))
}

/// The deserializer over one node.
#[derive(Clone, Copy)]
struct NodeDe<'a>(&'a Node);

fn is_null(text: &str) -> bool {
    matches!(text, "" | "~" | "null" | "Null" | "NULL")
}

/// An integer of the core schema: decimal, `0x` hexadecimal, `0o` octal.
fn int_of(t: &str) -> Option<i128> {
    let (neg, digits) = match t.as_bytes().first() {
        Some(b'-') => (true, &t[1..]),
        Some(b'+') => (false, &t[1..]),
        _ => (false, t),
    };
    let v = if let Some(h) = digits.strip_prefix("0x") {
        if neg || t.starts_with('+') {
            return None;
        }
        i128::from_str_radix(h, 16).ok()?
    } else if let Some(o) = digits.strip_prefix("0o") {
        if neg || t.starts_with('+') {
            return None;
        }
        i128::from_str_radix(o, 8).ok()?
    } else {
        if digits.is_empty() || !digits.bytes().all(|b| b.is_ascii_digit()) {
            return None;
        }
        digits.parse::<i128>().ok()?
    };
    Some(if neg { -v } else { v })
}

/// A float of the core schema (`1.5`, `-2e3`, `.5`, `.inf`, `.nan`).
fn float_of(t: &str) -> Option<f64> {
    let body = t.trim_start_matches(['-', '+']);
    let sign = if t.starts_with('-') { -1.0 } else { 1.0 };
    if t.len() - body.len() > 1 {
        return None;
    }
    match body {
        ".inf" | ".Inf" | ".INF" => return Some(sign * f64::INFINITY),
        ".nan" | ".NaN" | ".NAN" if body.len() == t.len() => return Some(f64::NAN),
        _ => {}
    }
    let ok = body.bytes().any(|b| b.is_ascii_digit())
        && body
            .bytes()
            .all(|b| b.is_ascii_digit() || matches!(b, b'.' | b'e' | b'E' | b'-' | b'+'));
    if ok { t.parse::<f64>().ok() } else { None }
}

impl<'de> NodeDe<'de> {
    fn invalid(&self, exp: &dyn de::Expected) -> Error {
        let what = match &self.0.kind {
            Kind::Scalar { text, plain: true } if is_null(text) => de::Unexpected::Unit,
            Kind::Scalar { text, .. } => de::Unexpected::Str(text),
            Kind::Seq(_) => de::Unexpected::Seq,
            Kind::Map(_) => de::Unexpected::Map,
        };
        <Error as de::Error>::invalid_type(what, exp).at(self.0.pos)
    }

    fn null(&self) -> bool {
        matches!(&self.0.kind, Kind::Scalar { text, plain: true } if is_null(text))
    }
}

struct Seq<'a>(std::slice::Iter<'a, Node>);

impl<'de> SeqAccess<'de> for Seq<'de> {
    type Error = Error;
    fn next_element_seed<T: DeserializeSeed<'de>>(&mut self, seed: T) -> Result<Option<T::Value>, Error> {
        self.0.next().map(|n| seed.deserialize(NodeDe(n))).transpose()
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.0.len())
    }
}

struct Map<'a> {
    entries: std::slice::Iter<'a, (Node, Node)>,
    value: Option<&'a Node>,
}

impl<'de> MapAccess<'de> for Map<'de> {
    type Error = Error;
    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, Error> {
        let Some((k, v)) = self.entries.next() else {
            return Ok(None);
        };
        self.value = Some(v);
        seed.deserialize(NodeDe(k)).map(Some).map_err(|e: Error| e.at(k.pos))
    }
    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, Error> {
        let v = self
            .value
            .take()
            .ok_or_else(|| <Error as de::Error>::custom("a value without a key"))?;
        seed.deserialize(NodeDe(v))
    }
    fn size_hint(&self) -> Option<usize> {
        Some(self.entries.len())
    }
}

/// The synthetic map a [`Spanned`] reads: the place, then the value.
struct SpannedAccess<'a> {
    node: &'a Node,
    field: usize,
}

impl<'de> MapAccess<'de> for SpannedAccess<'de> {
    type Error = Error;
    fn next_key_seed<K: DeserializeSeed<'de>>(&mut self, seed: K) -> Result<Option<K::Value>, Error> {
        let Some(name) = SPANNED_FIELDS.get(self.field) else {
            return Ok(None);
        };
        seed.deserialize(de::value::BorrowedStrDeserializer::new(name))
            .map(Some)
    }
    fn next_value_seed<V: DeserializeSeed<'de>>(&mut self, seed: V) -> Result<V::Value, Error> {
        let p = self.node.pos;
        self.field += 1;
        match self.field {
            1 => seed.deserialize(p.line.into_deserializer()),
            2 => seed.deserialize(p.col.into_deserializer()),
            3 => seed.deserialize(p.len.into_deserializer()),
            _ => seed.deserialize(NodeDe(self.node)),
        }
    }
}

impl<'de> Deserializer<'de> for NodeDe<'de> {
    type Error = Error;

    fn deserialize_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Error> {
        let n = self.0;
        let r = match &n.kind {
            Kind::Scalar { text, plain: false } => v.visit_borrowed_str(text),
            Kind::Scalar { text, plain: true } => {
                let t = text.as_str();
                if is_null(t) {
                    v.visit_unit()
                } else if matches!(t, "true" | "True" | "TRUE") {
                    v.visit_bool(true)
                } else if matches!(t, "false" | "False" | "FALSE") {
                    v.visit_bool(false)
                } else if let Some(i) = int_of(t) {
                    match i64::try_from(i) {
                        Ok(i) => v.visit_i64(i),
                        Err(_) => v.visit_i128(i),
                    }
                } else if let Some(f) = float_of(t) {
                    v.visit_f64(f)
                } else {
                    v.visit_borrowed_str(t)
                }
            }
            Kind::Seq(items) => v.visit_seq(Seq(items.iter())),
            Kind::Map(entries) => v.visit_map(Map {
                entries: entries.iter(),
                value: None,
            }),
        };
        r.map_err(|e: Error| e.at(n.pos))
    }

    fn deserialize_str<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Error> {
        match &self.0.kind {
            Kind::Scalar { text, .. } if !self.null() => {
                v.visit_borrowed_str(text).map_err(|e: Error| e.at(self.0.pos))
            }
            _ => Err(self.invalid(&v)),
        }
    }

    fn deserialize_string<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Error> {
        self.deserialize_str(v)
    }

    fn deserialize_identifier<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Error> {
        self.deserialize_str(v)
    }

    fn deserialize_option<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Error> {
        if self.null() {
            v.visit_none()
        } else {
            v.visit_some(self)
        }
        .map_err(|e: Error| e.at(self.0.pos))
    }

    fn deserialize_unit<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Error> {
        if self.null() {
            v.visit_unit().map_err(|e: Error| e.at(self.0.pos))
        } else {
            Err(self.invalid(&v))
        }
    }

    fn deserialize_seq<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Error> {
        match &self.0.kind {
            Kind::Seq(items) => v.visit_seq(Seq(items.iter())).map_err(|e: Error| e.at(self.0.pos)),
            _ => Err(self.invalid(&v)),
        }
    }

    fn deserialize_map<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Error> {
        match &self.0.kind {
            Kind::Map(entries) => v.visit_map(Map {
                entries: entries.iter(),
                value: None,
            }),
            _ if self.null() => v.visit_unit(),
            _ => return Err(self.invalid(&v)),
        }
        .map_err(|e: Error| e.at(self.0.pos))
    }

    fn deserialize_struct<V: Visitor<'de>>(
        self,
        name: &'static str,
        _fields: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, Error> {
        if name == SPANNED {
            return v.visit_map(SpannedAccess { node: self.0, field: 0 });
        }
        self.deserialize_map(v)
    }

    fn deserialize_enum<V: Visitor<'de>>(
        self,
        _name: &'static str,
        _variants: &'static [&'static str],
        v: V,
    ) -> Result<V::Value, Error> {
        match &self.0.kind {
            Kind::Scalar { text, .. } if !self.null() => v
                .visit_enum(de::value::BorrowedStrDeserializer::new(text))
                .map_err(|e: Error| e.at(self.0.pos)),
            _ => Err(self.invalid(&v)),
        }
    }

    fn deserialize_ignored_any<V: Visitor<'de>>(self, v: V) -> Result<V::Value, Error> {
        v.visit_unit()
    }

    fn deserialize_newtype_struct<V: Visitor<'de>>(self, _name: &'static str, v: V) -> Result<V::Value, Error> {
        v.visit_newtype_struct(self)
    }

    serde::forward_to_deserialize_any! {
        bool i8 i16 i32 i64 i128 u8 u16 u32 u64 u128 f32 f64 char
        bytes byte_buf unit_struct tuple tuple_struct
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scalar(n: &Node) -> &str {
        key_text(n).expect("a scalar")
    }

    #[test]
    fn places_are_one_based_lines_and_columns() {
        let t = parse("a: 1\nb:\n  c: [x, \"y\"]\n").unwrap();
        let Kind::Map(m) = &t.kind else { panic!() };
        assert_eq!((m[1].0.pos.line, m[1].0.pos.col), (2, 1));
        let Kind::Map(inner) = &m[1].1.kind else { panic!() };
        assert_eq!((inner[0].0.pos.line, inner[0].0.pos.col), (3, 3));
        let Kind::Seq(s) = &inner[0].1.kind else { panic!() };
        assert_eq!((s[1].pos.line, s[1].pos.col, s[1].pos.len), (3, 10, 3));
        assert!(matches!(&s[1].kind, Kind::Scalar { plain: false, .. }));
    }

    #[test]
    fn aliases_and_merge_keys_are_resolved_and_explicit_keys_win() {
        let t = parse("base: &b {x: 1, y: 2}\nuse:\n  <<: *b\n  y: 3\n  z: *b\n").unwrap();
        let Kind::Map(m) = &t.kind else { panic!() };
        let Kind::Map(u) = &m[1].1.kind else { panic!() };
        let keys: Vec<&str> = u.iter().map(|(k, _)| scalar(k)).collect();
        assert_eq!(keys, ["x", "y", "z"]);
        assert_eq!(scalar(&u[1].1), "3");
        assert_eq!(u[2].1.pos.line, 5, "an alias is placed where it is used");
    }

    #[test]
    fn duplicate_keys_bad_syntax_and_unknown_anchors_are_placed_errors() {
        let e = parse("a: 1\nb: 2\na: 3\n").unwrap_err();
        assert_eq!((e.pos.unwrap().line, e.message.as_str()), (3, "duplicate key `a`"));
        let e = parse("a: [1, 2\nb: 3\n").unwrap_err();
        assert!(e.pos.unwrap().line >= 2, "{e:?}");
        let e = parse("a: *nowhere\n").unwrap_err();
        assert_eq!(e.message, "unknown anchor `nowhere`");
    }

    #[test]
    fn a_document_nested_too_deep_is_refused_at_once() {
        let text = format!("states: {}", "[".repeat(100_000));
        let t0 = std::time::Instant::now();
        let e = parse(&text).unwrap_err();
        assert!(e.message.contains("nests more than 512"), "{}", e.message);
        assert_eq!(e.pos.map(|p| (p.line, p.col)), Some((1, 8 + MAX_DEPTH as u32)));
        assert!(t0.elapsed().as_secs_f64() < 2.0, "took {:?}", t0.elapsed());
        // Deep but within the limit is fine.
        let ok = format!("a: {}1{}", "[".repeat(100), "]".repeat(100));
        assert!(parse(&ok).is_ok());
    }

    #[test]
    fn an_alias_bomb_is_refused_not_expanded() {
        let mut y = String::from("a: &a [x, x, x, x, x, x, x, x, x, x]\n");
        for (i, prev) in ["a", "b", "c", "d", "e", "f", "g"].iter().enumerate() {
            let name = ["b", "c", "d", "e", "f", "g", "h"][i];
            let refs = vec![format!("*{prev}"); 10].join(", ");
            y.push_str(&format!("{name}: &{name} [{refs}]\n"));
        }
        let e = parse(&y).unwrap_err();
        assert!(e.message.contains("beyond 250000 nodes"), "{e}");
    }

    #[test]
    fn plain_scalars_follow_the_core_schema() {
        let v: Vec<serde_json::Value> =
            from_node(&parse("[~, true, False, 12, -0x1, 0o17, 1.5, .inf, yes, '1']").unwrap())
                .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(v[0], serde_json::Value::Null);
        assert_eq!((v[1].as_bool(), v[2].as_bool()), (Some(true), Some(false)));
        assert_eq!((v[3].as_i64(), v[5].as_i64()), (Some(12), Some(15)));
        assert_eq!(v[4], serde_json::json!("-0x1"), "a signed hexadecimal is text");
        assert_eq!(v[6].as_f64(), Some(1.5));
        assert_eq!(v[8], serde_json::json!("yes"), "strict booleans");
        assert_eq!(v[9], serde_json::json!("1"), "quoted is text");
        let f: f64 = from_node(&parse(".inf").unwrap()).unwrap();
        assert!(f.is_infinite());
    }

    #[test]
    fn spanned_values_and_errors_know_their_node() {
        #[derive(serde::Deserialize, Debug)]
        #[serde(deny_unknown_fields)]
        struct T {
            a: Spanned<f64>,
            #[allow(dead_code)]
            b: Option<Vec<Spanned<String>>>,
        }
        let t: T = from_node(&parse("a: 2\nb: [x]\n").unwrap()).unwrap();
        assert_eq!((t.a.value, t.a.pos.line, t.a.pos.col), (2.0, 1, 4));
        let e = from_node::<T>(&parse("a: 2\nc: 1\n").unwrap()).unwrap_err();
        assert!(e.message.starts_with("unknown field `c`"), "{e}");
        assert_eq!(e.pos.map(|p| (p.line, p.col)), Some((2, 1)));
        let e = from_node::<T>(&parse("a: soon\n").unwrap()).unwrap_err();
        assert!(e.message.contains("expected f64"), "{e}");
        assert_eq!(e.pos.map(|p| (p.line, p.col)), Some((1, 4)));
        let e = from_node::<T>(&parse("b: [x]\n").unwrap()).unwrap_err();
        assert!(e.message.contains("missing field `a`"), "{e}");
    }
}
