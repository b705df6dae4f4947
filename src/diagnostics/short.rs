//! `--format short`: one line per diagnostic, `file:line:col: severity[code]:
//! message`, the shape editors' problem matchers and `grep -n` read.

use super::diagnostic::Diagnostic;
use crate::source::Sources;

pub fn short_report(diagnostics: &[Diagnostic], sources: &Sources) -> String {
    let mut out = String::new();
    for d in diagnostics {
        let file = sources.get(d.primary.span.file);
        let (line, col) = file.line_col(d.primary.span.start);
        // One line each: a message never spans lines in this format.
        let message = d.message.replace(['\r', '\n'], " ");
        out.push_str(&format!(
            "{}:{line}:{col}: {}[{}]: {message}\n",
            file.name,
            d.severity.as_str(),
            d.code
        ));
    }
    out
}
