//! Diagnostics that point into the user's file: `FILE:LINE:COL: error: ...`,
//! the YAML path, and a source snippet with a caret.

use std::fmt::{self, Write as _};
use std::path::{Path, PathBuf};

/// A place in a source file (1-based line and column, length in characters).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Pos {
    /// 1-based line.
    pub line: u32,
    /// 1-based column.
    pub col: u32,
    /// Number of characters the caret underlines (at least 1).
    pub len: u32,
}

impl Pos {
    /// Start of the file, for errors with no better place.
    pub const START: Pos = Pos {
        line: 1,
        col: 1,
        len: 1,
    };
}

/// Severity of a diagnostic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Severity {
    /// The mission cannot run.
    Error,
    /// Suspicious, but the mission can run.
    Warning,
}

/// One problem found in a mission file.
#[derive(Debug, Clone, PartialEq)]
pub struct Diagnostic {
    /// Error or warning.
    pub severity: Severity,
    /// Where in the file.
    pub pos: Pos,
    /// Dotted YAML path of the offending node, e.g. `states.wait.params.seconds`.
    pub path: String,
    /// What is wrong.
    pub message: String,
    /// What to do about it.
    pub help: Option<String>,
}

impl Diagnostic {
    /// An error at `pos`.
    pub fn error(pos: Pos, path: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            severity: Severity::Error,
            pos,
            path: path.into(),
            message: message.into(),
            help: None,
        }
    }

    /// A warning at `pos`.
    pub fn warning(pos: Pos, path: impl Into<String>, message: impl Into<String>) -> Self {
        Self {
            severity: Severity::Warning,
            ..Self::error(pos, path, message)
        }
    }

    /// Adds a hint on what to do.
    #[must_use]
    pub fn with_help(mut self, help: impl Into<String>) -> Self {
        self.help = Some(help.into());
        self
    }
}

/// A source file and the diagnostics found in it.
#[derive(Debug, Clone)]
pub struct Report {
    /// The file as named by the user.
    pub file: PathBuf,
    /// Its text (for snippets).
    pub source: String,
    /// The problems, in file order.
    pub diagnostics: Vec<Diagnostic>,
}

impl Report {
    /// True when any diagnostic is an error.
    pub fn has_errors(&self) -> bool {
        self.diagnostics.iter().any(|d| d.severity == Severity::Error)
    }

    /// Number of errors.
    pub fn error_count(&self) -> usize {
        self.diagnostics
            .iter()
            .filter(|d| d.severity == Severity::Error)
            .count()
    }
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for d in &self.diagnostics {
            f.write_str(&render(&self.file, &self.source, d))?;
        }
        Ok(())
    }
}

/// Renders one diagnostic, rustc-style but with the location first so
/// editors and terminals can jump to it:
///
/// ```text
/// mission.yaml:12:12: error: unknown skill `Slep`
///   at states.wait.skill
///    |
/// 12 |     skill: Slep
///    |            ^^^^
///    = help: did you mean `Sleep`?
/// ```
pub fn render(file: &Path, source: &str, d: &Diagnostic) -> String {
    let kind = match d.severity {
        Severity::Error => "error",
        Severity::Warning => "warning",
    };
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{}:{}:{}: {kind}: {}",
        file.display(),
        d.pos.line,
        d.pos.col,
        d.message
    );
    if !d.path.is_empty() {
        let _ = writeln!(out, "  at {}", d.path);
    }
    let line_no = d.pos.line as usize;
    if let Some(text) = source.lines().nth(line_no.saturating_sub(1)) {
        let width = line_no.to_string().len();
        let pad = " ".repeat(width);
        let text = text.replace('\t', " ");
        let col = (d.pos.col as usize).saturating_sub(1).min(text.chars().count());
        // A very long line is shown around the column, cut with `...`.
        let (text, col) = window(&text, col);
        let avail = text.chars().count().saturating_sub(col).max(1);
        let len = (d.pos.len as usize).clamp(1, avail);
        let _ = writeln!(out, "{pad} |");
        let _ = writeln!(out, "{line_no} | {text}");
        let _ = writeln!(out, "{pad} | {}{}", " ".repeat(col), "^".repeat(len));
        if let Some(h) = &d.help {
            let _ = writeln!(out, "{pad} = help: {h}");
        }
    } else if let Some(h) = &d.help {
        let _ = writeln!(out, "  = help: {h}");
    }
    out
}

/// The characters of `text` around `col` (at most [`SNIPPET`] of them),
/// with `...` where it was cut, and the column within what is kept.
fn window(text: &str, col: usize) -> (String, usize) {
    let n = text.chars().count();
    if n <= SNIPPET {
        return (text.to_owned(), col);
    }
    let start = col.saturating_sub(SNIPPET / 2).min(n - SNIPPET);
    let mut out = String::new();
    let mut shift = start;
    if start > 0 {
        out.push_str("...");
        shift = start.saturating_sub(3);
    }
    out.extend(text.chars().skip(start).take(SNIPPET));
    if start + SNIPPET < n {
        out.push_str("...");
    }
    (out, col - shift)
}

/// The most characters of a source line a diagnostic shows.
const SNIPPET: usize = 120;

/// The closest candidate to `word`, if it is close enough to suggest.
pub fn did_you_mean<'a>(word: &str, candidates: impl IntoIterator<Item = &'a str>) -> Option<&'a str> {
    candidates
        .into_iter()
        .map(|c| (strsim::jaro_winkler(word, c), c))
        .filter(|(score, _)| *score > 0.8)
        .max_by(|a, b| a.0.total_cmp(&b.0))
        .map(|(_, c)| c)
}

/// Formats a list for messages: `a`, `b`, `c`.
pub fn list<S: AsRef<str>>(items: impl IntoIterator<Item = S>) -> String {
    let v: Vec<String> = items.into_iter().map(|s| format!("`{}`", s.as_ref())).collect();
    if v.is_empty() {
        "(none)".to_owned()
    } else {
        v.join(", ")
    }
}
