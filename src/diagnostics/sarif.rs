//! `--format sarif`: a SARIF 2.1.0 log, what code-scanning services
//! (GitHub's among them) take as an upload.

use super::codes;
use super::diagnostic::{Diagnostic, Label};
use crate::source::Sources;
use serde_json::{json, Value};
use std::collections::BTreeSet;

const SCHEMA: &str = "https://json.schemastore.org/sarif-2.1.0.json";

pub fn sarif_report(diagnostics: &[Diagnostic], sources: &Sources) -> String {
    let rules: BTreeSet<String> = diagnostics.iter().map(|d| d.code.to_string()).collect();
    let rules: Vec<Value> = rules
        .iter()
        .map(|code| {
            let summary = codes::lookup(code).map_or("", |(_, text)| codes::summary(text));
            json!({ "id": code, "shortDescription": { "text": summary } })
        })
        .collect();
    let results: Vec<Value> = diagnostics
        .iter()
        .map(|d| {
            let mut message = d.message.clone();
            if let Some(help) = &d.help {
                message.push_str("\nhelp: ");
                message.push_str(help);
            }
            json!({
                "ruleId": d.code.to_string(),
                "level": d.severity.as_str(),
                "message": { "text": message },
                "locations": [location(&d.primary, sources)],
                "relatedLocations": d.secondary.iter().map(|l| location(l, sources)).collect::<Vec<_>>(),
            })
        })
        .collect();
    let log = json!({
        "$schema": SCHEMA,
        "version": "2.1.0",
        "runs": [{
            "tool": { "driver": {
                "name": "asmc",
                "version": env!("CARGO_PKG_VERSION"),
                "rules": rules,
            }},
            // Columns count characters, as in every other asmc output.
            "columnKind": "unicodeCodePoints",
            "results": results,
        }],
    });
    let mut text = serde_json::to_string_pretty(&log).unwrap_or_default();
    text.push('\n');
    text
}

fn location(label: &Label, sources: &Sources) -> Value {
    let file = sources.get(label.span.file);
    let (line, col) = file.line_col(label.span.start);
    let (end_line, end_col) = file.line_col(label.span.end);
    let mut loc = json!({
        "physicalLocation": {
            "artifactLocation": { "uri": uri(&file.name) },
            "region": {
                "startLine": line, "startColumn": col,
                "endLine": end_line, "endColumn": end_col,
            },
        },
    });
    if !label.message.is_empty() {
        loc["message"] = json!({ "text": label.message });
    }
    loc
}

/// A relative URI reference for a path: `/` separators, and the characters
/// a URI may not hold percent-encoded.
fn uri(path: &str) -> String {
    let mut out = String::new();
    for b in path.replace('\\', "/").bytes() {
        if b.is_ascii_alphanumeric() || b"-._~/".contains(&b) {
            out.push(char::from(b));
        } else {
            out.push_str(&format!("%{b:02X}"));
        }
    }
    out
}
