//! The checker's diagnostics as an editor shows them: the same code,
//! span, message, help and related places as `asmc check`, for every file
//! the check read.

use super::analysis::{is_on_disk, Analysis};
use super::position::{Encoding, Lines};
use super::uri;
use crate::diagnostics::{self, Severity};
use crate::source::identity;
use lsp_types::{DiagnosticRelatedInformation, DiagnosticSeverity, Location, NumberOrString};
use std::collections::BTreeMap;
use std::path::PathBuf;

/// The diagnostics of an analysis, by canonical file path.
pub fn by_file(
    analysis: &Analysis,
    encoding: Encoding,
) -> BTreeMap<PathBuf, Vec<lsp_types::Diagnostic>> {
    let sources = analysis.sources();
    let mut out: BTreeMap<PathBuf, Vec<lsp_types::Diagnostic>> = BTreeMap::new();
    for d in analysis.loaded.sorted() {
        let file = sources.get(d.primary.span.file);
        if !is_on_disk(file) {
            continue;
        }
        let lines = Lines::new(&file.text, encoding);
        let related = d
            .secondary
            .iter()
            .filter_map(|label| {
                let other = sources.get(label.span.file);
                Some(DiagnosticRelatedInformation {
                    location: Location::new(
                        uri::from_path(&other.path)?,
                        Lines::new(&other.text, encoding).range(label.span.start, label.span.end),
                    ),
                    message: label.message.clone(),
                })
            })
            .collect::<Vec<_>>();
        let mut message = d.message.clone();
        if !d.primary.message.is_empty() {
            message.push_str(&format!(" ({})", d.primary.message));
        }
        if let Some(help) = &d.help {
            message.push_str(&format!("\nhelp: {help}"));
        }
        out.entry(identity(&file.path))
            .or_default()
            .push(lsp_types::Diagnostic {
                range: lines.range(d.primary.span.start, d.primary.span.end),
                severity: Some(match d.severity {
                    Severity::Error => DiagnosticSeverity::ERROR,
                    Severity::Warning => DiagnosticSeverity::WARNING,
                }),
                code: Some(NumberOrString::String(d.code.to_string())),
                source: Some("asmc".into()),
                message,
                related_information: (!related.is_empty()).then_some(related),
                data: d
                    .help
                    .as_deref()
                    .and_then(diagnostics::suggested_name)
                    .map(|name| serde_json::json!({ "replacement": name })),
                ..Default::default()
            });
    }
    out
}
