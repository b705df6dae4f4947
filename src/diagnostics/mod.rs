//! One diagnostic model for every stage. Library code collects these and
//! never prints; the CLI picks a renderer (`human`, `json`, `github`).

pub mod codes;
mod diagnostic;
mod render_github;
mod render_human;
mod render_json;
mod suggest;

pub use codes::Code;
pub use diagnostic::{Diagnostic, Diagnostics, Label, Severity};
pub use render_github::render_github;
pub use render_human::render_human;
pub use render_json::render_json;
pub use suggest::suggest;
