//! The human renderer: miette's graphical report, one per diagnostic.

use super::diagnostic::{Diagnostic, Severity};
use crate::source::{FileId, SourceFile, Sources};
use miette::{
    GraphicalReportHandler, GraphicalTheme, LabeledSpan, MietteError, MietteSpanContents,
    SourceCode, SourceSpan, SpanContents,
};
use std::collections::BTreeMap;
use std::fmt;

/// Reports shown per file; the rest are counted in a closing line. A
/// report shows a few lines of its file, so thousands of them are read by
/// nobody, and `--format json` lists every one.
pub const MAX_SHOWN_PER_FILE: usize = 200;

/// Labels end before this column to be drawn under their line: miette pads
/// to the column with a format width, which may not pass 65,535 (a label
/// further right once panicked), and tabs widen a line up to four times.
const MAX_DRAWN_COLUMN: usize = 16_000;

/// Whether a span's line can be shown with its label; otherwise the report
/// names the place in words.
fn drawable(file: &SourceFile, start: usize, end: usize) -> bool {
    file.line_col(start).1 <= MAX_DRAWN_COLUMN && file.line_col(end).1 <= MAX_DRAWN_COLUMN
}

/// `name:line:column`, for a place too far right to draw.
fn place(file: &SourceFile, offset: usize) -> String {
    let (line, column) = file.line_col(offset);
    format!("{}:{line}:{column}", file.name)
}

/// Renders diagnostics as miette reports. `color` off gives the fixed,
/// plain theme the snapshot tests use.
pub fn human_report(diagnostics: &[Diagnostic], sources: &Sources, color: bool) -> String {
    let theme = if color {
        GraphicalTheme::unicode()
    } else {
        GraphicalTheme::unicode_nocolor()
    };
    let handler = GraphicalReportHandler::new_themed(theme).with_width(100);
    let mut out = String::new();
    let mut shown: BTreeMap<FileId, usize> = BTreeMap::new();
    let mut hidden: BTreeMap<FileId, usize> = BTreeMap::new();
    for diagnostic in diagnostics {
        let file = diagnostic.primary.span.file;
        let count = shown.entry(file).or_default();
        if *count == MAX_SHOWN_PER_FILE {
            *hidden.entry(file).or_default() += 1;
            continue;
        }
        *count += 1;
        let view = View::new(diagnostic, sources);
        // Writing into a String cannot fail.
        let _ = handler.render_report(&mut out, &view);
    }
    for (file, n) in hidden {
        out.push_str(&format!(
            "… and {n} more diagnostic{} in {} (the first {MAX_SHOWN_PER_FILE} are shown; --format json lists all)\n",
            if n == 1 { "" } else { "s" },
            sources.get(file).name
        ));
    }
    out
}

/// A source file as miette reads it, through the file's line index: the
/// lines around a span are found without scanning the file from its top.
struct Indexed<'a>(&'a SourceFile);

impl SourceCode for Indexed<'_> {
    fn read_span<'a>(
        &'a self,
        span: &SourceSpan,
        context_lines_before: usize,
        context_lines_after: usize,
    ) -> Result<Box<dyn SpanContents<'a> + 'a>, MietteError> {
        let file = self.0;
        let end = span.offset() + span.len();
        if end > file.text.len() {
            return Err(MietteError::OutOfBounds);
        }
        // A window of whole lines with room around the context, read by
        // miette's own reader, then placed back in the file.
        let first = file
            .line_index(span.offset())
            .saturating_sub(context_lines_before + 1);
        let last = file.line_index(end) + context_lines_after + 2;
        let lo = file.line_start(first);
        let hi = file.line_start(last + 1);
        let window = &file.text.as_bytes()[lo..hi];
        let inner = window.read_span(
            &SourceSpan::from((span.offset() - lo, span.len())),
            context_lines_before,
            context_lines_after,
        )?;
        Ok(Box::new(MietteSpanContents::new_named(
            file.name.clone(),
            &file.text.as_bytes()
                [lo + inner.span().offset()..lo + inner.span().offset() + inner.span().len()],
            SourceSpan::from((lo + inner.span().offset(), inner.span().len())),
            first + inner.line(),
            inner.column(),
            first + inner.line_count(),
        )))
    }
}

/// One diagnostic as miette sees it. Labels in another file than the
/// primary one become related reports, each with its own source.
struct View<'a> {
    code: String,
    severity: miette::Severity,
    message: String,
    help: Option<String>,
    source: Indexed<'a>,
    labels: Vec<LabeledSpan>,
    related: Vec<View<'a>>,
    /// False when a label lies too far right to draw: the report is then
    /// its message, with the place in words, and no source lines.
    drawn: bool,
}

impl<'a> View<'a> {
    fn new(d: &Diagnostic, sources: &'a Sources) -> View<'a> {
        let file = sources.get(d.primary.span.file);
        let primary = LabeledSpan::new_primary_with_span(
            non_empty(&d.primary.message),
            to_source_span(d.primary.span.start, d.primary.span.end),
        );
        let mut labels = vec![primary];
        let mut related = Vec::new();
        for label in &d.secondary {
            let span = to_source_span(label.span.start, label.span.end);
            if label.span.file == d.primary.span.file {
                labels.push(LabeledSpan::new_with_span(non_empty(&label.message), span));
            } else {
                let other = sources.get(label.span.file);
                let drawn = drawable(other, label.span.start, label.span.end);
                let mut message = label.message.clone();
                if !drawn {
                    message.push_str(&format!(" (at {})", place(other, label.span.start)));
                }
                related.push(View {
                    code: String::new(),
                    severity: miette::Severity::Advice,
                    message,
                    help: None,
                    source: Indexed(other),
                    labels: vec![LabeledSpan::new_primary_with_span(None, span)],
                    related: Vec::new(),
                    drawn,
                });
            }
        }
        let drawn = std::iter::once(&d.primary)
            .chain(&d.secondary)
            .filter(|l| l.span.file == d.primary.span.file)
            .all(|l| drawable(file, l.span.start, l.span.end));
        let mut message = d.message.clone();
        if !drawn {
            message.push_str(&format!(
                " (at {}; the line is too long to show)",
                place(file, d.primary.span.start)
            ));
        }
        View {
            code: d.code.to_string(),
            severity: match d.severity {
                Severity::Error => miette::Severity::Error,
                Severity::Warning => miette::Severity::Warning,
            },
            message,
            help: d.help.clone(),
            source: Indexed(file),
            labels,
            related,
            drawn,
        }
    }
}

fn non_empty(text: &str) -> Option<String> {
    (!text.is_empty()).then(|| text.to_string())
}

fn to_source_span(start: usize, end: usize) -> SourceSpan {
    SourceSpan::from((start, end.saturating_sub(start)))
}

impl fmt::Debug for View<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl fmt::Display for View<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.message)
    }
}

impl std::error::Error for View<'_> {}

impl miette::Diagnostic for View<'_> {
    fn code<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        (!self.code.is_empty()).then(|| Box::new(&self.code) as Box<dyn fmt::Display>)
    }

    fn severity(&self) -> Option<miette::Severity> {
        Some(self.severity)
    }

    fn help<'a>(&'a self) -> Option<Box<dyn fmt::Display + 'a>> {
        self.help
            .as_ref()
            .map(|h| Box::new(h) as Box<dyn fmt::Display>)
    }

    fn source_code(&self) -> Option<&dyn miette::SourceCode> {
        self.drawn
            .then_some(&self.source as &dyn miette::SourceCode)
    }

    fn labels(&self) -> Option<Box<dyn Iterator<Item = LabeledSpan> + '_>> {
        self.drawn
            .then(|| Box::new(self.labels.iter().cloned()) as Box<dyn Iterator<Item = LabeledSpan>>)
    }

    fn related<'a>(&'a self) -> Option<Box<dyn Iterator<Item = &'a dyn miette::Diagnostic> + 'a>> {
        if self.related.is_empty() {
            return None;
        }
        Some(Box::new(
            self.related.iter().map(|r| r as &dyn miette::Diagnostic),
        ))
    }
}
