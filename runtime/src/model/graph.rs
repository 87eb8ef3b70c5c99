//! `mission graph`: the machine as Graphviz DOT. Nested machines and
//! concurrent states are clusters; transitions are labelled with outcomes.

use std::fmt::Write as _;

use crate::model::mission::{Body, Machine, Mission, Mode, State, Target};

fn id(path: &str) -> String {
    format!("\"{}\"", path.replace('"', "\\\""))
}

fn esc(s: &str) -> String {
    s.replace('\\', "\\\\").replace('"', "\\\"")
}

/// Node a transition into `s` points at (a cluster's entry point).
fn entry(s: &State) -> String {
    match &s.body {
        Body::Machine(_) | Body::Concurrent(_) => format!("{}/__entry", s.path),
        Body::Skill(_) => s.path.to_string(),
    }
}

/// Node a transition out of `s` starts from.
fn exit(s: &State) -> String {
    match &s.body {
        Body::Machine(_) | Body::Concurrent(_) => format!("{}/__exit", s.path),
        Body::Skill(_) => s.path.to_string(),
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
    for s in &m.states {
        for (o, t) in &s.transitions {
            let to = match t {
                Target::State(i) => entry(&m.states[*i]),
                Target::Exit(name) => format!("{}/outcome:{name}", m.path),
            };
            let _ = writeln!(out, "{pad}{} -> {} [label=\"{}\"];", id(&exit(s)), id(&to), esc(o));
        }
    }
}

fn state(out: &mut String, s: &State, depth: usize) {
    let pad = "  ".repeat(depth);
    let mut extras = Vec::new();
    if let Some(t) = s.timeout {
        extras.push(format!("timeout {} s", t.as_secs_f64()));
    }
    if s.retry.attempts > 0 {
        extras.push(format!("retry {}", s.retry.attempts));
    }
    let extras = if extras.is_empty() {
        String::new()
    } else {
        format!("\\n({})", extras.join(", "))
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
            let _ = writeln!(
                out,
                "{pad}  label=\"{}{extras}\"; style=rounded; color=gray40;",
                esc(&s.name)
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
    }
}
