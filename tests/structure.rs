//! The code's shape, checked from its source: the runtime's layers run
//! one way (model, plugins, engine, net, cli), no module imports another
//! that imports it back (in the runtime, the simulator and the SDK), no
//! function in `runtime/`, `sim/` or `plugins/` is over 100 lines and no
//! file there (outside tests) over 800.
//!
//! Imports are read from `crate::a::b` and `super::a` paths in the source
//! (doc links included); a module using its own folder's `mod.rs`
//! (`super::*`) is containment, not an import back up.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};

const LAYERS: &[&str] = &["model", "plugins", "engine", "net", "cli"];
const MAX_FN_LINES: usize = 100;
const MAX_FILE_LINES: usize = 800;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

fn rust_files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else { return };
    let mut entries: Vec<PathBuf> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    entries.sort();
    for p in entries {
        let name = p.file_name().and_then(|n| n.to_str()).unwrap_or("");
        if p.is_dir() {
            if !matches!(name, "target" | "tests" | "benches" | "fixtures") {
                rust_files(&p, out);
            }
        } else if name.ends_with(".rs") {
            out.push(p);
        }
    }
}

/// The module path of a source file under `src` (`engine/executor/mod.rs`
/// is `engine::executor`; `lib.rs` and `main.rs` are the root, "").
fn module_of(src: &Path, file: &Path) -> String {
    let rel = file.strip_prefix(src).unwrap().with_extension("");
    let mut parts: Vec<String> = rel.iter().map(|p| p.to_string_lossy().into_owned()).collect();
    if matches!(parts.last().map(String::as_str), Some("mod" | "lib" | "main")) {
        parts.pop();
    }
    parts.join("::")
}

/// The source without `//` comments that are not doc comments, and
/// without string literals' contents (a path in a message is no import).
fn code_of(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        let t = line.trim_start();
        if t.starts_with("//") && !t.starts_with("///") && !t.starts_with("//!") {
            out.push('\n');
            continue;
        }
        let mut in_str = false;
        let mut prev = ' ';
        for c in line.chars() {
            if c == '"' && prev != '\\' && prev != '\'' {
                in_str = !in_str;
                out.push('"');
            } else if !in_str {
                out.push(c);
            }
            prev = c;
        }
        out.push('\n');
    }
    out
}

/// Every `prefix::a::b::c` path in `code`, as its segments after the prefix.
fn paths_after(code: &str, prefix: &str) -> Vec<Vec<String>> {
    let mut found = Vec::new();
    let mut rest = code;
    while let Some(i) = rest.find(prefix) {
        let before = rest[..i].chars().next_back();
        rest = &rest[i + prefix.len()..];
        if before.is_some_and(|c| c.is_alphanumeric() || c == '_') {
            continue;
        }
        let segs: Vec<String> = rest
            .split("::")
            .map(|s| {
                s.chars()
                    .take_while(|c| c.is_alphanumeric() || *c == '_')
                    .collect::<String>()
            })
            .take_while(|s| !s.is_empty())
            .collect();
        // `crate::{a, b}`: each of the group.
        if segs.is_empty() && rest.starts_with('{') {
            let group = &rest[1..rest.find('}').unwrap_or(rest.len())];
            for g in group.split(',') {
                let g = g.trim();
                if !g.is_empty() {
                    found.push(g.split("::").map(|s| s.trim().to_owned()).collect());
                }
            }
            continue;
        }
        found.push(segs);
    }
    found
}

/// The crate's module files, by module path.
struct Crate {
    src: PathBuf,
    modules: BTreeMap<String, PathBuf>,
}

impl Crate {
    fn read(src: &Path) -> Self {
        let mut files = Vec::new();
        rust_files(src, &mut files);
        let modules = files.into_iter().map(|f| (module_of(src, &f), f)).collect();
        Self {
            src: src.to_path_buf(),
            modules,
        }
    }

    /// The longest module path that `segs` (from the crate root) starts with.
    fn resolve(&self, segs: &[String]) -> Option<String> {
        (1..=segs.len())
            .rev()
            .map(|n| segs[..n].join("::"))
            .find(|m| self.modules.contains_key(m))
    }

    /// Each module's imports of other modules of this crate, not counting
    /// its own ancestors (its folder's `mod.rs` files, the crate root).
    fn imports(&self) -> BTreeMap<String, BTreeSet<String>> {
        let mut edges: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
        for (m, file) in &self.modules {
            let code = code_of(&std::fs::read_to_string(file).unwrap());
            let mut to = BTreeSet::new();
            for p in paths_after(&code, "crate::") {
                if let Some(t) = self.resolve(&p) {
                    to.insert(t);
                }
            }
            let parent: Vec<String> = if m.is_empty() {
                Vec::new()
            } else {
                let mut v: Vec<String> = m.split("::").map(str::to_owned).collect();
                // A folder module's `super` is its parent; so is a file's.
                v.pop();
                v
            };
            for p in paths_after(&code, "super::") {
                let full: Vec<String> = parent.iter().cloned().chain(p).collect();
                if let Some(t) = self.resolve(&full) {
                    to.insert(t);
                }
            }
            let ancestors: Vec<String> = {
                let segs: Vec<&str> = if m.is_empty() {
                    Vec::new()
                } else {
                    m.split("::").collect()
                };
                (0..segs.len()).map(|n| segs[..n].join("::")).collect()
            };
            to.retain(|t| t != m && !ancestors.contains(t));
            edges.insert(m.clone(), to);
        }
        edges
    }

    fn name(&self, m: &str) -> String {
        self.modules[m]
            .strip_prefix(root())
            .unwrap_or(&self.modules[m])
            .display()
            .to_string()
    }
}

/// A cycle of imports, if there is one.
fn find_cycle(edges: &BTreeMap<String, BTreeSet<String>>) -> Option<Vec<String>> {
    fn visit(
        n: &str,
        edges: &BTreeMap<String, BTreeSet<String>>,
        state: &mut BTreeMap<String, u8>,
        stack: &mut Vec<String>,
    ) -> Option<Vec<String>> {
        state.insert(n.to_owned(), 1);
        stack.push(n.to_owned());
        for t in edges.get(n).into_iter().flatten() {
            match state.get(t.as_str()).copied().unwrap_or(0) {
                1 => {
                    let i = stack.iter().position(|s| s == t).unwrap();
                    let mut c = stack[i..].to_vec();
                    c.push(t.clone());
                    return Some(c);
                }
                0 => {
                    if let Some(c) = visit(t, edges, state, stack) {
                        return Some(c);
                    }
                }
                _ => {}
            }
        }
        stack.pop();
        state.insert(n.to_owned(), 2);
        None
    }
    let mut state = BTreeMap::new();
    for n in edges.keys() {
        if state.get(n.as_str()).copied().unwrap_or(0) == 0 {
            let mut stack = Vec::new();
            if let Some(c) = visit(n, edges, &mut state, &mut stack) {
                return Some(c);
            }
        }
    }
    None
}

#[test]
fn the_runtime_layers_run_one_way() {
    let krate = Crate::read(&root().join("runtime/src"));
    let layer_of = |m: &str| LAYERS.iter().position(|l| m.split("::").next() == Some(*l));
    let mut wrong = Vec::new();
    for (m, to) in krate.imports() {
        let Some(own) = layer_of(&m) else { continue };
        for t in to {
            if let Some(l) = layer_of(&t)
                && l > own
            {
                wrong.push(format!(
                    "{} ({}) uses {} ({})",
                    krate.name(&m),
                    LAYERS[own],
                    t,
                    LAYERS[l]
                ));
            }
        }
    }
    assert!(wrong.is_empty(), "imports up a layer:\n{}", wrong.join("\n"));
    // Every module is in a layer.
    let loose: Vec<&String> = krate
        .modules
        .keys()
        .filter(|m| !m.is_empty() && layer_of(m).is_none())
        .collect();
    assert!(loose.is_empty(), "modules in no layer: {loose:?}");
}

#[test]
fn no_module_imports_one_that_imports_it_back() {
    for src in ["runtime/src", "sim/src", "skills/sdk/src"] {
        let krate = Crate::read(&root().join(src));
        assert!(krate.modules.len() > 3, "{}: read no modules", krate.src.display());
        if let Some(c) = find_cycle(&krate.imports()) {
            let names: Vec<String> = c.iter().map(|m| krate.name(m)).collect();
            panic!("an import cycle: {}", names.join(" -> "));
        }
    }
}

#[test]
fn the_cycle_finder_finds_a_cycle() {
    let mut e: BTreeMap<String, BTreeSet<String>> = BTreeMap::new();
    e.entry("a".into()).or_default().insert("b".into());
    e.entry("b".into()).or_default().insert("c".into());
    assert_eq!(find_cycle(&e), None);
    e.entry("c".into()).or_default().insert("a".into());
    assert_eq!(find_cycle(&e).map(|c| c.len()), Some(4));
    let code = code_of("use crate::{model::raw, engine};\n// crate::net\nlet s = \"crate::cli\";");
    assert_eq!(
        paths_after(&code, "crate::"),
        vec![vec!["model".to_string(), "raw".to_string()], vec!["engine".to_string()]]
    );
}

/// The functions of a file longer than `max` lines: (name, first line,
/// lines), by brace matching from each `fn` line.
fn long_functions(text: &str, max: usize) -> Vec<(String, usize, usize)> {
    let code = code_of(text);
    let lines: Vec<&str> = code.lines().collect();
    let mut long = Vec::new();
    for (i, l) in lines.iter().enumerate() {
        let t = l.trim_start();
        let t = t
            .trim_start_matches("pub(crate) ")
            .trim_start_matches("pub(super) ")
            .trim_start_matches("pub ")
            .trim_start_matches("const ")
            .trim_start_matches("async ")
            .trim_start_matches("unsafe ")
            .trim_start_matches("extern \"\" ");
        let Some(rest) = t.strip_prefix("fn ") else { continue };
        let name: String = rest.chars().take_while(|c| c.is_alphanumeric() || *c == '_').collect();
        let (mut depth, mut opened) = (0i32, false);
        for (j, body) in lines.iter().enumerate().skip(i) {
            for c in body.chars() {
                match c {
                    '{' => {
                        depth += 1;
                        opened = true;
                    }
                    '}' => depth -= 1,
                    ';' if !opened && depth == 0 => break,
                    _ => {}
                }
            }
            if !opened && body.trim_end().ends_with(';') {
                break;
            }
            if opened && depth <= 0 {
                let n = j - i + 1;
                if n > max {
                    long.push((name.clone(), i + 1, n));
                }
                break;
            }
        }
    }
    long
}

#[test]
fn functions_and_files_stay_short() {
    let mut files = Vec::new();
    for dir in ["runtime", "sim", "plugins"] {
        rust_files(&root().join(dir), &mut files);
    }
    let mut problems = Vec::new();
    for f in &files {
        let text = std::fs::read_to_string(f).unwrap();
        let shown = f.strip_prefix(root()).unwrap().display().to_string();
        // A file's own unit tests do not count towards its length.
        let body = text.split("\n#[cfg(test)]").next().unwrap_or(&text);
        let n = body.lines().count();
        if n > MAX_FILE_LINES {
            problems.push(format!("{shown}: {n} lines (outside its tests)"));
        }
        for (name, line, len) in long_functions(body, MAX_FN_LINES) {
            problems.push(format!("{shown}:{line}: fn {name} is {len} lines"));
        }
    }
    assert!(files.len() > 40, "read only {} files", files.len());
    assert!(
        problems.is_empty(),
        "over {MAX_FN_LINES} lines a function or {MAX_FILE_LINES} a file:\n{}",
        problems.join("\n")
    );
}

#[test]
fn the_length_check_sees_a_long_function() {
    let long = format!("fn big() {{\n{}}}\nfn small() {{ 1 }}\n", "    x();\n".repeat(120));
    assert_eq!(long_functions(&long, 100), vec![("big".to_string(), 1, 122)]);
}
