//! The mission runtime.
pub mod diag;
pub mod mission;
pub mod raw;
pub mod schema;
