//! `mission graph`: the machine as Graphviz DOT. Nested machines and
//! concurrent states are clusters; transitions are labelled with outcomes.

use std::fmt::Write as _;

use crate::model::mission::{Body, Machine, Mission, Mode, Node, State, Target, Tree};

fn id(path: &str) -> String {
    format!("\"{}\"", path.replace('"', "\\\""))
}

fn esc(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "\\\"")
}

/// Node a transition into `s` points at (a cluster's entry point).
fn entry(s: &State) -> String {
    match &s.body {
        Body::Tree(t) if matches!(t.kind, Node::Condition(_)) => s.path.to_string(),
        Body::Machine(_) | Body::Concurrent(_) | Body::Tree(_) => format!("{}/__entry", s.path),
        Body::Skill(_) | Body::Set(_) | Body::Choice => s.path.to_string(),
    }
}

/// Node a transition out of `s` starts from.
fn exit(s: &State) -> String {
    match &s.body {
        Body::Tree(t) if matches!(t.kind, Node::Condition(_)) => s.path.to_string(),
        Body::Machine(_) | Body::Concurrent(_) | Body::Tree(_) => format!("{}/__exit", s.path),
        Body::Skill(_) | Body::Set(_) | Body::Choice => s.path.to_string(),
    }
}

/// Renders the mission.
pub fn dot(m: &Mission) -> String {
    let mut out = String::new();
    let _ = writeln!(out, "digraph \"{}\" {{", esc(&m.name));
    let _ = writeln!(out, "  compound=true; rankdir=TB; fontname=\"Helvetica\";");
    let _ = writeln!(out, "  node [fontname=\"Helvetica\", shape=box, style=rounded];");
    let _ = writeln!(out, "  edge [fontname=\"Helvetica\", fontsize=10];");
    let _ = writeln!(out, "  label=\"{}\"; labelloc=t;", esc(&m.name));
    machine(&mut out, &m.root, &m.success, 1);
    out.push_str("}\n");
    out
}

fn machine(out: &mut String, m: &Machine, success: &[String], depth: usize) {
    let pad = "  ".repeat(depth);
    let start = format!("{}/__start", m.path);
    let _ = writeln!(out, "{pad}{} [shape=point, width=0.15, label=\"\"];", id(&start));
    for o in &m.outcomes {
        let color = if success.contains(o) { "darkgreen" } else { "black" };
        let _ = writeln!(
            out,
            "{pad}{} [label=\"{}\", shape=doublecircle, color={color}, fontsize=10];",
            id(&format!("{}/outcome:{o}", m.path)),
            esc(o)
        );
    }
    for s in &m.states {
        state(out, s, depth);
    }
    if let Some(init) = m.states.get(m.initial) {
        let _ = writeln!(out, "{pad}{} -> {};", id(&start), id(&entry(init)));
    }
    let to = |t: &Target| match t {
        Target::State(i) => entry(&m.states[*i]),
        Target::Exit(name) => format!("{}/outcome:{name}", m.path),
    };
    for s in &m.states {
        for (o, t) in &s.transitions {
            let guarded = s.guarded().iter().find(|(g, _)| g == o).map(|(_, alts)| alts);
            let choice = matches!(s.body, Body::Choice);
            for (cond, alt) in guarded.into_iter().flatten() {
                let label = if choice {
                    format!("if {}", cond.source())
                } else {
                    format!("{o} [{}]", cond.source())
                };
                let _ = writeln!(
                    out,
                    "{pad}{} -> {} [label=\"{}\"];",
                    id(&exit(s)),
                    id(&to(alt)),
                    esc(&label)
                );
            }
            let label = match (guarded.is_some(), choice) {
                (true, true) => "else".to_owned(),
                (true, false) => format!("{o} [else]"),
                _ => o.clone(),
            };
            let _ = writeln!(
                out,
                "{pad}{} -> {} [label=\"{}\"];",
                id(&exit(s)),
                id(&to(t)),
                esc(&label)
            );
        }
    }
}

/// What a state does besides its body: its guard, entry conditions, loop,
/// timeout and retry, one per line.
fn extras_of(s: &State) -> Vec<String> {
    let mut extras = Vec::new();
    if let Some(g) = s.guard() {
        extras.push(format!("while {}", g.source()));
    }
    for (cond, outcome) in s.pre() {
        extras.push(format!("{outcome} if {}", cond.source()));
    }
    if let Some(l) = s.looped() {
        let mut parts = Vec::new();
        if let Some(items) = &l.items {
            // The name as written (inside its own blackboard, the key has
            // the machine's prefix).
            let item = l.item.as_deref().map_or("_", |k| k.rsplit(':').next().unwrap_or(k));
            parts.push(format!("for {item} in {}", items.source()));
        }
        if let Some(t) = &l.times {
            parts.push(format!("{} times", t.source()));
        }
        if let Some(u) = &l.until {
            parts.push(format!("until {}", u.source()));
        }
        extras.push(format!("loop {}", parts.join(", ")));
    }
    if let Some(t) = s.timeout {
        extras.push(format!("timeout {} s", t.as_secs_f64()));
    }
    if s.retry.attempts > 0 {
        extras.push(format!("retry {} on {}", s.retry.attempts, s.retry.on.join("|")));
    }
    extras
}

fn state(out: &mut String, s: &State, depth: usize) {
    let pad = "  ".repeat(depth);
    let extras = extras_of(s);
    let extras = if extras.is_empty() {
        String::new()
    } else {
        format!("\\n({})", esc(&extras.join(", ")))
    };
    match &s.body {
        Body::Skill(c) => {
            let _ = writeln!(
                out,
                "{pad}{} [label=\"{}\\n[{}]{extras}\"];",
                id(&s.path),
                esc(&s.name),
                esc(&c.skill)
            );
        }
        Body::Machine(m) => {
            let _ = writeln!(out, "{pad}subgraph {} {{", id(&format!("cluster_{}", s.path)));
            let own = match m.scope.as_ref().map(|sc| &sc.include) {
                Some(Some(file)) => format!(" (include {file})"),
                Some(None) => " (own blackboard)".to_owned(),
                None => String::new(),
            };
            let _ = writeln!(
                out,
                "{pad}  label=\"{}{}{extras}\"; style=rounded; color=gray40;",
                esc(&s.name),
                esc(&own)
            );
            let _ = writeln!(out, "{pad}  {} [shape=point, style=invis];", id(&entry(s)));
            let _ = writeln!(out, "{pad}  {} [shape=point, width=0.08, label=\"\"];", id(&exit(s)));
            machine(out, m, &[], depth + 1);
            let _ = writeln!(
                out,
                "{pad}  {} -> {} [style=invis];",
                id(&entry(s)),
                id(&format!("{}/__start", m.path))
            );
            for o in &m.outcomes {
                let _ = writeln!(
                    out,
                    "{pad}  {} -> {} [style=dashed, arrowhead=none];",
                    id(&format!("{}/outcome:{o}", m.path)),
                    id(&exit(s))
                );
            }
            let _ = writeln!(out, "{pad}}}");
        }
        Body::Set(assign) => {
            let lines: Vec<String> = assign.iter().map(|(k, e)| format!("{k} = {}", e.source())).collect();
            let _ = writeln!(
                out,
                "{pad}{} [label=\"{}\\n{}{extras}\", shape=box, style=\"rounded,filled\", fillcolor=gray95];",
                id(&s.path),
                esc(&s.name),
                lines.iter().map(|l| esc(l)).collect::<Vec<_>>().join("\\n")
            );
        }
        Body::Choice => {
            let _ = writeln!(
                out,
                "{pad}{} [label=\"{}{extras}\", shape=diamond, style=solid];",
                id(&s.path),
                esc(&s.name)
            );
        }
        Body::Concurrent(c) => {
            let mode = match c.mode {
                Mode::First => "first",
                Mode::All => "all",
            };
            let _ = writeln!(out, "{pad}subgraph {} {{", id(&format!("cluster_{}", s.path)));
            let _ = writeln!(
                out,
                "{pad}  label=\"{} (concurrent, {mode}){extras}\"; style=\"rounded,dashed\"; color=blue;",
                esc(&s.name)
            );
            let _ = writeln!(out, "{pad}  {} [shape=point, width=0.08, label=\"\"];", id(&entry(s)));
            let _ = writeln!(out, "{pad}  {} [shape=point, width=0.08, label=\"\"];", id(&exit(s)));
            for b in &c.branches {
                state(out, b, depth + 1);
                let _ = writeln!(out, "{pad}  {} -> {} [style=dotted];", id(&entry(s)), id(&entry(b)));
                let _ = writeln!(out, "{pad}  {} -> {} [style=dotted];", id(&exit(b)), id(&exit(s)));
            }
            let _ = writeln!(out, "{pad}}}");
        }
        Body::Tree(t) => tree(out, s, t, &extras, depth),
    }
}

/// A tree node: a condition is a hexagon; another node a cluster labelled
/// with its kind and parameters, its children inside, numbered in the
/// order they run (`parallel`: together, unnumbered).
fn tree(out: &mut String, s: &State, t: &Tree, extras: &str, depth: usize) {
    let pad = "  ".repeat(depth);
    if let Node::Condition(e) = &t.kind {
        let _ = writeln!(
            out,
            "{pad}{} [label=\"{}\\n{}{extras}\", shape=hexagon, style=solid];",
            id(&s.path),
            esc(&s.name),
            esc(e.source())
        );
        return;
    }
    let _ = writeln!(out, "{pad}subgraph {} {{", id(&format!("cluster_{}", s.path)));
    let _ = writeln!(
        out,
        "{pad}  label=\"{} ({}){extras}\"; style=\"rounded,bold\"; color=darkorange;",
        esc(&s.name),
        esc(&t.label())
    );
    let _ = writeln!(out, "{pad}  {} [shape=point, width=0.08, label=\"\"];", id(&entry(s)));
    let _ = writeln!(out, "{pad}  {} [shape=point, width=0.08, label=\"\"];", id(&exit(s)));
    let ordered = !matches!(t.kind, Node::Parallel { .. });
    for (i, c) in t.children.iter().enumerate() {
        state(out, c, depth + 1);
        let label = if ordered && t.children.len() > 1 {
            format!(", label=\"{}\"", i + 1)
        } else {
            String::new()
        };
        let _ = writeln!(
            out,
            "{pad}  {} -> {} [style=dotted{label}];",
            id(&entry(s)),
            id(&entry(c))
        );
        let _ = writeln!(out, "{pad}  {} -> {} [style=dotted];", id(&exit(c)), id(&exit(s)));
    }
    let _ = writeln!(out, "{pad}}}");
}
