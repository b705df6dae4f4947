//! Edits the server offers: each "did you mean" help as a quick fix, and
//! the formatter of `asmc fmt` over the whole document.

use super::position::Lines;
use crate::fmt::format_source;
use lsp_types::{CodeAction, CodeActionKind, Diagnostic, Range, TextEdit, Uri, WorkspaceEdit};
use std::collections::HashMap;

/// The quick fixes of the diagnostics of this document that meet `range`.
pub fn quick_fixes(
    uri: &Uri,
    text: &str,
    lines: &Lines,
    diagnostics: &[Diagnostic],
    range: Range,
) -> Vec<CodeAction> {
    diagnostics
        .iter()
        .filter(|d| d.range.start <= range.end && range.start <= d.range.end)
        .filter_map(|d| {
            let name = d.data.as_ref()?.get("replacement")?.as_str()?;
            let (start, end) = (lines.offset(d.range.start), lines.offset(d.range.end));
            let written = text.get(start..end)?;
            // A help about a whole clause is not a rename; only a word
            // under the span is replaced.
            if written.is_empty()
                || !written
                    .chars()
                    .all(|c| c.is_ascii_alphanumeric() || c == '_')
            {
                return None;
            }
            let edit = TextEdit::new(d.range, name.to_string());
            Some(CodeAction {
                title: format!("Change `{written}` to `{name}`"),
                kind: Some(CodeActionKind::QUICKFIX),
                diagnostics: Some(vec![d.clone()]),
                edit: Some(WorkspaceEdit {
                    changes: Some(HashMap::from([(uri.clone(), vec![edit])])),
                    ..Default::default()
                }),
                is_preferred: Some(true),
                ..Default::default()
            })
        })
        .collect()
}

/// The document in the canonical layout, as one edit; none when it is
/// already, or when it does not parse (the diagnostics say why).
pub fn format(text: &str, lines: &Lines) -> Vec<TextEdit> {
    match format_source(text) {
        Ok(formatted) if formatted != text => {
            vec![TextEdit::new(lines.range(0, text.len()), formatted)]
        }
        _ => Vec::new(),
    }
}
