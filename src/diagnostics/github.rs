//! `--format github`: workflow commands that GitHub Actions turns into
//! annotations on the pull request.

use super::diagnostic::Diagnostic;
use crate::source::Sources;

pub fn github_annotations(diagnostics: &[Diagnostic], sources: &Sources) -> String {
    let mut out = String::new();
    for d in diagnostics {
        let file = sources.get(d.primary.span.file);
        let (line, col) = file.line_col(d.primary.span.start);
        let (end_line, end_col) = file.line_col(d.primary.span.end);
        let mut message = format!("{} [{}]", d.message, d.code);
        if let Some(help) = &d.help {
            message.push_str("\nhelp: ");
            message.push_str(help);
        }
        out.push_str(&format!(
            "::{} file={},line={line},col={col},endLine={end_line},endColumn={end_col},title={}::{}\n",
            d.severity.as_str(),
            escape_property(&file.name),
            escape_property(&d.code.to_string()),
            escape_data(&message),
        ));
    }
    out
}

// GitHub's escaping rules for workflow command data and properties.
fn escape_data(text: &str) -> String {
    text.replace('%', "%25")
        .replace('\r', "%0D")
        .replace('\n', "%0A")
}

fn escape_property(text: &str) -> String {
    escape_data(text).replace(':', "%3A").replace(',', "%2C")
}
