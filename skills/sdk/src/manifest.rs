//! What a plugin tells the host about itself and what a skill run returns.
//! Both cross the boundary as JSON.

use serde::{Deserialize, Serialize};
use serde_json::Value;

/// Every skill may end with this outcome: it returned an error, panicked,
/// got parameters it could not read, or returned an outcome it does not
/// declare. A state that does not handle it passes it up to its machine.
pub const ERROR_OUTCOME: &str = "error";

/// A plugin and the skills it provides.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct PluginManifest {
    /// Cargo package name of the plugin.
    pub plugin: String,
    /// Cargo package version of the plugin.
    pub version: String,
    /// The skills, in the order the host addresses them (by index).
    pub skills: Vec<SkillManifest>,
}

/// What the runtime needs to validate a state that runs a skill.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct SkillManifest {
    /// Name used in mission files (`skill: Name`).
    pub name: String,
    /// One-line description shown by `mission skills`.
    pub description: String,
    /// Outcomes the skill can end with (besides [`ERROR_OUTCOME`]).
    pub outcomes: Vec<String>,
    /// JSON Schema of the parameters object.
    pub params: Value,
    /// JSON Schema of the results object.
    pub results: Value,
    /// JSON Schema of the skill's feedback values (`null`: undeclared).
    #[serde(default, skip_serializing_if = "Value::is_null")]
    pub feedback: Value,
}

/// What one skill run ended with.
#[derive(Debug, Clone, Serialize, Deserialize, PartialEq)]
pub struct RunResult {
    /// The outcome name.
    pub outcome: String,
    /// Results to write to the blackboard (an object), if any.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub results: Option<Value>,
    /// A human-readable explanation, journaled with the outcome.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    /// True when the skill stopped because it was asked to halt.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub halted: bool,
    /// True when the outcome is the result of a panic inside the skill.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub panicked: bool,
}

impl RunResult {
    /// An [`ERROR_OUTCOME`] with a message.
    pub fn error(message: impl Into<String>) -> Self {
        Self {
            outcome: ERROR_OUTCOME.to_owned(),
            results: None,
            message: Some(message.into()),
            halted: false,
            panicked: false,
        }
    }
}
