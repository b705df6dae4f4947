//! Go to definition, and the locations references are reported at.

use super::analysis::{is_on_disk, Analysis};
use super::position::{Encoding, Lines};
use super::uri;
use crate::source::{FileId, Span};
use lsp_types::Location;

/// Where the name at `offset` is defined.
pub fn definition(
    analysis: &Analysis,
    file: FileId,
    offset: usize,
    encoding: Encoding,
) -> Option<Location> {
    let o = analysis.index.at(file, offset)?;
    location(analysis, analysis.index.symbols[o.symbol].def, encoding)
}

pub fn location(analysis: &Analysis, span: Span, encoding: Encoding) -> Option<Location> {
    let source = analysis.source(span.file);
    if !is_on_disk(source) {
        return None;
    }
    let lines = Lines::new(&source.text, encoding);
    Some(Location::new(
        uri::from_path(&source.path)?,
        lines.range(span.start, span.end),
    ))
}
