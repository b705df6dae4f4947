//! The converter's state: the file it reads and the value errors found so
//! far; each construct's conversion is an `impl` block in its own file.

use crate::diagnostics::Diagnostic;
use crate::source::{FileId, Span};
use crate::syntax::ast::{Ident, Spanned};
use crate::syntax::parser::Rule;
use pest::iterators::Pair;

pub(super) struct Convert {
    pub(super) file: FileId,
    pub(super) diagnostics: Vec<Diagnostic>,
}

impl Convert {
    /// The pair's span without the whitespace pest skipped at its end
    /// (a rule ending in an optional part takes the blanks before it).
    pub(super) fn span(&self, pair: &Pair<Rule>) -> Span {
        let s = pair.as_span();
        let trimmed = s
            .as_str()
            .trim_end_matches([' ', '\t', '\r', '\n', '\u{FEFF}']);
        Span::new(self.file, s.start(), s.start() + trimmed.len())
    }

    pub(super) fn ident(&self, pair: Pair<Rule>) -> Ident {
        Spanned::new(pair.as_str().to_string(), self.span(&pair))
    }
}
