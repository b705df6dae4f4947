//! One diagnostic model for every stage. Library code collects these and
//! never prints; the CLI picks a renderer (`human`, `json`, `github`,
//! `short`, `sarif`).

pub mod codes;
mod diagnostic;
mod github;
mod human;
mod json;
mod sarif;
mod short;
mod suggest;

pub use codes::Code;
pub use diagnostic::{Diagnostic, Diagnostics, Label, Severity};
pub use github::github_annotations;
pub use human::human_report;
pub use json::json_report;
pub use sarif::sarif_report;
pub use short::short_report;
pub use suggest::{nearest, suggest, suggested_name};
