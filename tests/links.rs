//! Every relative link in the documentation resolves: README.md,
//! CHANGELOG.md and every `*.md` under docs/ (committed reports included).
//!
//! A link or image `[text](target)` / `![alt](target)` whose target is not
//! a URL (`http:`, `https:`, `mailto:`, any `scheme://`) must name a file or
//! directory that exists relative to the linking file. A target with an
//! `#anchor` into a Markdown file (or a bare `#anchor` into the same file)
//! must match one of that file's headings by its GitHub-style slug. Code
//! blocks and code spans are not read. Every broken link is reported in one
//! failure, as `FILE:LINE`.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

/// The Markdown files checked, relative to the workspace root, sorted.
fn documents(root: &Path) -> Vec<PathBuf> {
    let mut files = vec![PathBuf::from("README.md"), PathBuf::from("CHANGELOG.md")];
    let mut stack = vec![PathBuf::from("docs")];
    let mut found = Vec::new();
    while let Some(dir) = stack.pop() {
        let entries = std::fs::read_dir(root.join(&dir)).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
        for entry in entries {
            let entry = entry.expect("directory entry");
            let rel = dir.join(entry.file_name());
            let kind = entry.file_type().expect("file type");
            if kind.is_dir() {
                stack.push(rel);
            } else if rel.extension().is_some_and(|x| x == "md") {
                found.push(rel);
            }
        }
    }
    found.sort();
    files.extend(found);
    files
}

/// The lines of a Markdown file outside fenced code blocks, with their
/// 1-based numbers.
fn prose_lines(text: &str) -> Vec<(usize, &str)> {
    let mut out = Vec::new();
    let mut fence: Option<(char, usize)> = None;
    for (i, line) in text.lines().enumerate() {
        let t = line.trim_start();
        let marker = t.chars().next().filter(|c| *c == '`' || *c == '~');
        let run = marker.map_or(0, |m| t.chars().take_while(|c| *c == m).count());
        match fence {
            Some((m, n)) => {
                if marker == Some(m) && run >= n && t[run * m.len_utf8()..].trim().is_empty() {
                    fence = None;
                }
            }
            None if run >= 3 => fence = Some((marker.expect("marker"), run)),
            None => out.push((i + 1, line)),
        }
    }
    out
}

/// The line with its code spans blanked out (a span is a run of backticks
/// up to the next run of the same length).
fn without_code_spans(line: &str) -> String {
    let chars: Vec<char> = line.chars().collect();
    let mut out = String::with_capacity(line.len());
    let mut i = 0;
    while i < chars.len() {
        if chars[i] != '`' {
            out.push(chars[i]);
            i += 1;
            continue;
        }
        let n = chars[i..].iter().take_while(|c| **c == '`').count();
        let mut j = i + n;
        let mut close = None;
        while j < chars.len() {
            if chars[j] == '`' {
                let m = chars[j..].iter().take_while(|c| **c == '`').count();
                if m == n {
                    close = Some(j + m);
                    break;
                }
                j += m;
            } else {
                j += 1;
            }
        }
        match close {
            Some(end) => {
                out.extend(std::iter::repeat_n(' ', end - i));
                i = end;
            }
            None => {
                out.extend(std::iter::repeat_n('`', n));
                i += n;
            }
        }
    }
    out
}

/// The targets of the inline links and images on a line (code removed).
fn link_targets(line: &str) -> Vec<String> {
    let line = without_code_spans(line);
    let mut targets = Vec::new();
    let mut rest = line.as_str();
    let mut seen_open = false;
    while let Some(at) = rest.find("](") {
        seen_open |= rest[..at].contains('[');
        let after = &rest[at + 2..];
        let mut depth = 0usize;
        let mut end = None;
        for (k, c) in after.char_indices() {
            match c {
                '(' => depth += 1,
                ')' if depth == 0 => {
                    end = Some(k);
                    break;
                }
                ')' => depth -= 1,
                _ => {}
            }
        }
        let Some(end) = end else { break };
        if seen_open {
            let raw = after[..end].trim();
            let raw = match raw.strip_prefix('<') {
                Some(r) => r.split('>').next().unwrap_or(""),
                None => raw.split_whitespace().next().unwrap_or(""),
            };
            targets.push(raw.to_string());
        }
        rest = &after[end + 1..];
    }
    targets
}

/// GitHub's anchor for a heading: lowercase, spaces to `-`, punctuation
/// other than `-` and `_` dropped.
fn slug(heading: &str) -> String {
    heading
        .trim()
        .to_lowercase()
        .chars()
        .filter_map(|c| match c {
            ' ' => Some('-'),
            '-' | '_' => Some(c),
            c if c.is_alphanumeric() => Some(c),
            _ => None,
        })
        .collect()
}

/// The anchors of a Markdown file's headings (`#` to `######` outside code
/// blocks), with GitHub's `-1`, `-2` suffixes for repeated ones.
fn anchors(text: &str) -> BTreeSet<String> {
    let mut count: BTreeMap<String, usize> = BTreeMap::new();
    let mut out = BTreeSet::new();
    for (_, line) in prose_lines(text) {
        let t = line.trim_start();
        let hashes = t.chars().take_while(|c| *c == '#').count();
        if !(1..=6).contains(&hashes) || line.len() - t.len() > 3 {
            continue;
        }
        let title = &t[hashes..];
        if !(title.is_empty() || title.starts_with(' ') || title.starts_with('\t')) {
            continue;
        }
        let title = title.trim().trim_end_matches('#').trim();
        let s = slug(&title.replace('`', ""));
        let n = count.entry(s.clone()).or_insert(0);
        out.insert(if *n == 0 { s.clone() } else { format!("{s}-{n}") });
        *n += 1;
    }
    out
}

fn is_url(target: &str) -> bool {
    let lower = target.to_ascii_lowercase();
    lower.starts_with("http:") || lower.starts_with("https:") || lower.starts_with("mailto:") || lower.contains("://")
}

/// `%20` and the like, as a browser reads a link.
fn percent_decoded(s: &str) -> String {
    let bytes = s.as_bytes();
    let mut out = Vec::with_capacity(bytes.len());
    let mut i = 0;
    while i < bytes.len() {
        let hex = bytes.get(i + 1..i + 3).and_then(|h| std::str::from_utf8(h).ok());
        if bytes[i] == b'%'
            && let Some(b) = hex.and_then(|h| u8::from_str_radix(h, 16).ok())
        {
            out.push(b);
            i += 3;
            continue;
        }
        out.push(bytes[i]);
        i += 1;
    }
    String::from_utf8_lossy(&out).into_owned()
}

/// Every broken link in the documents, as `FILE:LINE: ...`.
fn broken_links(root: &Path) -> (usize, Vec<String>) {
    let mut cache: BTreeMap<PathBuf, BTreeSet<String>> = BTreeMap::new();
    let mut anchors_of = |path: &Path| -> Option<BTreeSet<String>> {
        if let Some(a) = cache.get(path) {
            return Some(a.clone());
        }
        let text = std::fs::read_to_string(path).ok()?;
        let a = anchors(&text);
        cache.insert(path.to_path_buf(), a.clone());
        Some(a)
    };
    let mut checked = 0;
    let mut broken = Vec::new();
    for doc in documents(root) {
        let path = root.join(&doc);
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", doc.display()));
        let dir = path.parent().expect("a file's directory").to_path_buf();
        for (number, line) in prose_lines(&text) {
            for target in link_targets(line) {
                if target.is_empty() || is_url(&target) {
                    continue;
                }
                checked += 1;
                let (file, anchor) = match target.split_once('#') {
                    Some((f, a)) => (f, Some(a)),
                    None => (target.as_str(), None),
                };
                let linked = if file.is_empty() {
                    path.clone()
                } else {
                    dir.join(percent_decoded(file))
                };
                let place = format!("{}:{number}", doc.display());
                if !linked.exists() {
                    broken.push(format!(
                        "{place}: `{target}`: no such file or directory ({})",
                        shown(root, &linked)
                    ));
                    continue;
                }
                let Some(anchor) = anchor.filter(|a| !a.is_empty()) else {
                    continue;
                };
                if linked.extension().is_none_or(|x| x != "md") {
                    continue;
                }
                let known = anchors_of(&linked).unwrap_or_default();
                let wanted = percent_decoded(anchor).to_lowercase();
                if !known.contains(&wanted) {
                    broken.push(format!(
                        "{place}: `{target}`: {} has no heading with the anchor #{wanted}",
                        shown(root, &linked)
                    ));
                }
            }
        }
    }
    (checked, broken)
}

fn shown(root: &Path, p: &Path) -> String {
    p.strip_prefix(root).unwrap_or(p).display().to_string()
}

#[test]
fn every_relative_link_and_anchor_in_the_documentation_resolves() {
    let root = mission_e2e::root();
    let (checked, broken) = broken_links(&root);
    assert!(checked > 0, "no relative links found: is the documentation there?");
    assert!(
        broken.is_empty(),
        "{} of {checked} relative links are broken:\n{}",
        broken.len(),
        broken.join("\n")
    );
}

#[test]
fn slugs_and_link_extraction_follow_github() {
    assert_eq!(slug("The mission format (version 1)"), "the-mission-format-version-1");
    assert_eq!(
        slug("Skill isolation: host processes"),
        "skill-isolation-host-processes"
    );
    assert_eq!(
        slug("The `mission` command".replace('`', "").as_str()),
        "the-mission-command"
    );
    assert_eq!(
        slug("Part 2: the planner, the skills and the mission"),
        "part-2-the-planner-the-skills-and-the-mission"
    );
    assert_eq!(slug("snake_case and-dashes"), "snake_case-and-dashes");
    let a = anchors("# Title\n\n```sh\n# not a heading\n```\n## Title\n### A `code` heading\n");
    assert!(
        a.contains("title") && a.contains("title-1") && a.contains("a-code-heading"),
        "{a:?}"
    );
    assert!(!a.contains("not-a-heading"), "{a:?}");
    assert_eq!(
        link_targets("see [a](x.md#y), ![b](figures/b.svg \"t\"), `[c](not-a-link)` and [d](<with space.md>)"),
        vec!["x.md#y", "figures/b.svg", "with space.md"]
    );
    assert_eq!(link_targets("[![img](i.png)](page.md)"), vec!["i.png", "page.md"]);
    assert_eq!(percent_decoded("a%20b.md"), "a b.md");
}
