//! Conditions evaluated without the CEL interpreter: comparisons of an
//! entry (or a field of one) with a literal or another entry, and their
//! `&&`, `||` and `!`, on scalar values. A guard re-checked on every write
//! is most often one of these (`battery >= 0.2`, `pose.x < 3.0 && !stop`).
//!
//! The result is CEL's whenever there is one: only values whose CEL
//! meaning is plain are read here (`int` and `double` numbers, strings,
//! booleans), compared as CEL compares them (an `int` with a `double` as
//! the double of the int; `==` only between values of one kind). Anything
//! else (a missing entry, a list, a number beyond `int`, `==` across
//! kinds) is `None`, and the interpreter evaluates the expression, with its
//! errors, as it would have without this.

use std::cmp::Ordering;
use std::collections::BTreeMap;

use cel::common::ast::{Expr as E, IdedExpr, LiteralValue, operators};
use serde_json::Value;

/// A condition in the form evaluated here.
#[derive(Debug)]
pub(super) enum Quick {
    /// `a OP b`.
    Cmp(Op, Operand, Operand),
    /// An operand that is itself the condition (`stop`).
    Truth(Operand),
    Not(Box<Quick>),
    And(Box<Quick>, Box<Quick>),
    Or(Box<Quick>, Box<Quick>),
}

#[derive(Debug, Clone, Copy)]
pub(super) enum Op {
    Lt,
    Le,
    Gt,
    Ge,
    Eq,
    Ne,
}

#[derive(Debug)]
pub(super) enum Operand {
    /// Entry `names[i]` (read at `keys[i]`), then the fields of `path`.
    Var {
        i: usize,
        path: Box<[String]>,
    },
    Lit(Lit),
}

#[derive(Debug)]
pub(super) enum Lit {
    Int(i64),
    Double(f64),
    Str(String),
    Bool(bool),
}

/// A value read, as CEL would see it.
#[derive(Clone, Copy)]
enum Scalar<'a> {
    Int(i64),
    Double(f64),
    Str(&'a str),
    Bool(bool),
}

impl Quick {
    /// The quick form of `e` (its field selections flattened), whose free
    /// variables are `names`; `None` when it has another shape.
    pub(super) fn of(e: &IdedExpr, names: &[String]) -> Option<Self> {
        match &e.expr {
            E::Call(c) if c.target.is_none() => {
                let two = |f: fn(Box<Quick>, Box<Quick>) -> Quick| -> Option<Quick> {
                    let [a, b] = c.args.as_slice() else { return None };
                    Some(f(Box::new(Self::of(a, names)?), Box::new(Self::of(b, names)?)))
                };
                let op = match c.func_name.as_str() {
                    operators::LOGICAL_AND => return two(Quick::And),
                    operators::LOGICAL_OR => return two(Quick::Or),
                    operators::LOGICAL_NOT => {
                        let [a] = c.args.as_slice() else { return None };
                        return Some(Quick::Not(Box::new(Self::of(a, names)?)));
                    }
                    operators::LESS => Op::Lt,
                    operators::LESS_EQUALS => Op::Le,
                    operators::GREATER => Op::Gt,
                    operators::GREATER_EQUALS => Op::Ge,
                    operators::EQUALS => Op::Eq,
                    operators::NOT_EQUALS => Op::Ne,
                    _ => return None,
                };
                let [a, b] = c.args.as_slice() else { return None };
                Some(Quick::Cmp(op, Operand::of(a, names)?, Operand::of(b, names)?))
            }
            E::Ident(_) => Some(Quick::Truth(Operand::of(e, names)?)),
            _ => None,
        }
    }

    /// Its value on `board` (`keys` where its names are read, `now` the
    /// mission clock), or `None` when CEL must say.
    pub(super) fn eval(
        &self,
        board: &BTreeMap<String, Value>,
        names: &[String],
        keys: &[String],
        now: f64,
    ) -> Option<bool> {
        match self {
            Quick::Cmp(op, a, b) => compare(*op, a.read(board, names, keys, now)?, b.read(board, names, keys, now)?),
            Quick::Truth(a) => match a.read(board, names, keys, now)? {
                Scalar::Bool(b) => Some(b),
                _ => None,
            },
            Quick::Not(q) => q.eval(board, names, keys, now).map(|b| !b),
            Quick::And(x, y) => Some(x.eval(board, names, keys, now)? && y.eval(board, names, keys, now)?),
            Quick::Or(x, y) => Some(x.eval(board, names, keys, now)? || y.eval(board, names, keys, now)?),
        }
    }
}

impl Operand {
    fn of(e: &IdedExpr, names: &[String]) -> Option<Self> {
        match &e.expr {
            E::Ident(name) => {
                let mut parts = name.split('.');
                let root = parts.next()?;
                let i = names.iter().position(|n| n == root)?;
                Some(Operand::Var {
                    i,
                    path: parts.map(str::to_owned).collect(),
                })
            }
            E::Literal(l) => Some(Operand::Lit(match l {
                LiteralValue::Int(v) => Lit::Int(*v.inner()),
                LiteralValue::Double(v) => Lit::Double(*v.inner()),
                LiteralValue::String(v) => Lit::Str(v.inner().to_string()),
                LiteralValue::Boolean(v) => Lit::Bool(*v.inner()),
                _ => return None,
            })),
            _ => None,
        }
    }

    fn read<'a>(
        &'a self,
        board: &'a BTreeMap<String, Value>,
        names: &[String],
        keys: &[String],
        now: f64,
    ) -> Option<Scalar<'a>> {
        match self {
            Operand::Lit(Lit::Int(v)) => Some(Scalar::Int(*v)),
            Operand::Lit(Lit::Double(v)) => Some(Scalar::Double(*v)),
            Operand::Lit(Lit::Str(v)) => Some(Scalar::Str(v)),
            Operand::Lit(Lit::Bool(v)) => Some(Scalar::Bool(*v)),
            Operand::Var { i, path } => {
                let Some(mut v) = board.get(&keys[*i]) else {
                    // The clock, as the resolver reads it.
                    return (path.is_empty() && names[*i] == super::NOW).then_some(Scalar::Double(now));
                };
                for seg in path.iter() {
                    v = v.as_object()?.get(seg)?;
                }
                match v {
                    Value::Bool(b) => Some(Scalar::Bool(*b)),
                    Value::String(s) => Some(Scalar::Str(s)),
                    // As `to_cel`: whole numbers written without a point are
                    // `int`; one beyond `int` (a `uint`) is left to CEL.
                    Value::Number(n) => match n.as_i64() {
                        Some(i) => Some(Scalar::Int(i)),
                        None if n.is_f64() => n.as_f64().map(Scalar::Double),
                        None => None,
                    },
                    _ => None,
                }
            }
        }
    }
}

/// `a OP b` as CEL says it, or `None` where CEL has no such overload (or
/// might treat the pair otherwise).
fn compare(op: Op, a: Scalar<'_>, b: Scalar<'_>) -> Option<bool> {
    use Scalar as S;
    let ord: Ordering = match (a, b) {
        (S::Int(x), S::Int(y)) => x.cmp(&y),
        (S::Double(x), S::Double(y)) => x.partial_cmp(&y)?,
        (S::Str(x), S::Str(y)) => x.cmp(y),
        (S::Bool(x), S::Bool(y)) => x.cmp(&y),
        // Ordering across int and double, as CEL's comparer does it;
        // equality across kinds is left to CEL.
        (S::Int(x), S::Double(y)) if !matches!(op, Op::Eq | Op::Ne) => (x as f64).partial_cmp(&y)?,
        (S::Double(x), S::Int(y)) if !matches!(op, Op::Eq | Op::Ne) => x.partial_cmp(&(y as f64))?,
        _ => return None,
    };
    Some(match op {
        Op::Lt => ord == Ordering::Less,
        Op::Le => ord != Ordering::Greater,
        Op::Gt => ord == Ordering::Greater,
        Op::Ge => ord != Ordering::Less,
        Op::Eq => ord == Ordering::Equal,
        Op::Ne => ord != Ordering::Equal,
    })
}
