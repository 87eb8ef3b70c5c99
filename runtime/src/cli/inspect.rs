//! The commands that read files and print: `validate`, `graph`, `skills`,
//! `schema`, `replay`.

use std::io::Write as _;
use std::path::PathBuf;

use serde_json::Value;

use super::context::Context;
use super::error::{CliError, CliResult};
use super::error::{EXIT_INVALID, EXIT_OK};
use crate::engine::events::{Kind, format_event, read_journal};
use crate::model::mission::{Body, Machine, load_file};
use crate::plugins::plugin::Registry;

/// `mission validate`'s arguments.
#[derive(Debug, clap::Args)]
pub struct ValidateCmd {
    /// Mission files.
    #[arg(required = true)]
    pub files: Vec<PathBuf>,
}

/// `mission graph`'s arguments.
#[derive(Debug, clap::Args)]
pub struct GraphCmd {
    /// Mission file.
    pub file: PathBuf,
}

/// `mission skills`'s arguments.
#[derive(Debug, clap::Args)]
pub struct SkillsCmd {
    /// Print the manifests as JSON instead.
    #[arg(long)]
    pub json: bool,
}

/// `mission schema`'s arguments.
#[derive(Debug, clap::Args)]
pub struct SchemaCmd {
    /// Print the robot interface's messages' schemas instead, one
    /// object keyed by message name (docs/robot-interface.md).
    #[arg(long)]
    pub robot_interface: bool,
}

/// `mission replay`'s arguments.
#[derive(Debug, clap::Args)]
pub struct ReplayCmd {
    /// Journal file (JSON Lines).
    pub journal: PathBuf,
    /// Also print skill log lines and blackboard writes.
    #[arg(short, long)]
    pub verbose: bool,
}

impl ValidateCmd {
    /// Checks every file; exit 2 if any is invalid.
    pub fn execute(&self, cx: &Context<'_>) -> CliResult {
        let reg = cx.registry();
        let mut status = EXIT_OK;
        for f in &self.files {
            match load_file(f, Some(&reg)) {
                Ok(l) => {
                    eprint!("{}", l.warnings);
                    println!("{}: ok ({} states)", f.display(), count_states(&l.mission.root));
                }
                Err(report) => {
                    eprint!(
                        "{}",
                        CliError::Mission {
                            report,
                            file: f.clone(),
                            ran_nothing: false
                        }
                    );
                    eprintln!();
                    status = EXIT_INVALID;
                }
            }
        }
        Ok(status)
    }
}

impl GraphCmd {
    /// Prints the machine as Graphviz DOT.
    pub fn execute(&self) -> CliResult {
        let l = load_file(&self.file, None).map_err(|report| CliError::Plain(report.to_string()))?;
        print!("{}", crate::model::graph::dot(&l.mission));
        Ok(EXIT_OK)
    }
}

impl SkillsCmd {
    /// Lists the loaded skills.
    pub fn execute(&self, cx: &Context<'_>) -> CliResult {
        let reg = cx.registry();
        if self.json {
            let all: Vec<&mission_sdk::manifest::SkillManifest> = reg.skills.values().map(|s| &s.manifest).collect();
            println!("{}", serde_json::to_string_pretty(&all).unwrap_or_default());
        } else {
            print_skills(&reg);
        }
        Ok(EXIT_OK)
    }
}

impl SchemaCmd {
    /// Prints the mission format's JSON Schema, or the robot interface's.
    pub fn execute(&self, cx: &Context<'_>) -> CliResult {
        let schema = if self.robot_interface {
            let all: serde_json::Map<String, Value> = robot_interface::schemas()
                .into_iter()
                .map(|(n, s)| (n.to_string(), s))
                .collect();
            Value::Object(all)
        } else {
            crate::model::format_schema::mission_schema(&cx.registry())
        };
        println!("{}", serde_json::to_string_pretty(&schema).unwrap_or_default());
        Ok(EXIT_OK)
    }
}

impl ReplayCmd {
    /// Prints the run's timeline from its journal.
    pub fn execute(&self) -> CliResult {
        let events = read_journal(&self.journal).map_err(|e| CliError::Plain(e.to_string()))?;
        let mut out = std::io::stdout().lock();
        for e in &events {
            if let Some(line) = format_event(e, self.verbose) {
                let _ = writeln!(out, "{line}");
            }
        }
        let gaps = events.windows(2).filter(|w| w[1].seq != w[0].seq + 1).count();
        let finished = events.iter().rev().find(|e| e.event == Kind::MissionFinished);
        let _ = writeln!(
            out,
            "{} events, {} gap(s){}",
            events.len(),
            gaps,
            if finished.is_some() {
                ""
            } else {
                ", no mission_finished (the run was killed?)"
            }
        );
        Ok(EXIT_OK)
    }
}

fn count_states(m: &Machine) -> usize {
    count_in(&m.states)
}

/// States in `states` and below them (a concurrent state's branches, one
/// level; a machine's and a tree node's, all the way down).
fn count_in(states: &[crate::model::mission::State]) -> usize {
    states
        .iter()
        .map(|s| {
            1 + match &s.body {
                Body::Machine(mm) => count_states(mm),
                Body::Concurrent(c) => c.branches.len(),
                Body::Tree(t) => count_in(&t.children),
                Body::Skill(_) | Body::Set(_) | Body::Choice => 0,
            }
        })
        .sum()
}

fn print_skills(reg: &Registry) {
    if reg.skills.is_empty() {
        println!("no skills loaded (build the plugins, or pass --plugins DIR)");
        return;
    }
    for (name, s) in &reg.skills {
        let m = &s.manifest;
        println!("{name}  -  {}", m.description);
        println!(
            "  from:     {}",
            reg.file_of(name).map(|p| p.display().to_string()).unwrap_or_default()
        );
        let mut outs = m.outcomes.clone();
        outs.push("error".into());
        println!("  outcomes: {}", outs.join(", "));
        let c = crate::model::schema::Checker::new(&m.params);
        let req = c.required(&m.params);
        let props = c.properties(&m.params);
        if props.is_empty() {
            println!("  params:   {}", if c.open(&m.params) { "any keys" } else { "none" });
        } else {
            println!("  params:");
            for (p, ps) in &props {
                let default = c
                    .resolve(ps)
                    .get("default")
                    .map(|d| format!(", default {d}"))
                    .unwrap_or_default();
                let required = if req.contains(p) { ", required" } else { "" };
                let doc = c
                    .resolve(ps)
                    .get("description")
                    .and_then(Value::as_str)
                    .map(|d| format!("  -  {d}"))
                    .unwrap_or_default();
                println!("    {p}: {}{required}{default}{doc}", c.describe(ps));
            }
        }
        let rc = crate::model::schema::Checker::new(&m.results);
        let rprops = rc.properties(&m.results);
        if !rprops.is_empty() {
            let r: Vec<String> = rprops
                .iter()
                .map(|(k, v)| format!("{k} ({})", rc.describe(v)))
                .collect();
            println!("  results:  {}", r.join(", "));
        }
        let fc = crate::model::schema::Checker::new(&m.feedback);
        let fprops = fc.properties(&m.feedback);
        if !fprops.is_empty() {
            let f: Vec<String> = fprops
                .iter()
                .map(|(k, v)| format!("{k} ({})", fc.describe(v)))
                .collect();
            println!("  feedback: {}", f.join(", "));
        } else if rc.returns_unlisted(&m.results) {
            println!("  results:  any keys");
        }
    }
}
