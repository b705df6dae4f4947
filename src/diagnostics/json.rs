//! `--format json`: one object with a `diagnostics` array.

use super::diagnostic::Diagnostic;
use crate::source::Sources;
use serde::Serialize;

#[derive(Serialize)]
struct Document<'a> {
    diagnostics: Vec<JsonDiagnostic<'a>>,
}

#[derive(Serialize)]
struct JsonDiagnostic<'a> {
    code: String,
    severity: &'static str,
    message: &'a str,
    file: &'a str,
    line: usize,
    column: usize,
    end_line: usize,
    end_column: usize,
    help: Option<&'a str>,
}

pub fn json_report(diagnostics: &[Diagnostic], sources: &Sources) -> String {
    let items: Vec<JsonDiagnostic> = diagnostics
        .iter()
        .map(|d| {
            let file = sources.get(d.primary.span.file);
            let (line, column) = file.line_col(d.primary.span.start);
            let (end_line, end_column) = file.line_col(d.primary.span.end);
            JsonDiagnostic {
                code: d.code.to_string(),
                severity: d.severity.as_str(),
                message: &d.message,
                file: &file.name,
                line,
                column,
                end_line,
                end_column,
                help: d.help.as_deref(),
            }
        })
        .collect();
    let mut out =
        serde_json::to_string_pretty(&Document { diagnostics: items }).unwrap_or_default();
    out.push('\n');
    out
}
