//! What the formatter lays out, taken from the parse of the grammar the
//! compiler uses (`grammar/asm.pest`): the tokens of a file and its
//! comments.
//!
//! The tokens are the leaves of the `file` parse tree, so a new keyword or
//! rule is a token without a change here. pest keeps no pair for what it
//! matched between two leaves: the whitespace and comments that its
//! WHITESPACE and COMMENT rules skipped, and the literal punctuation of a
//! rule (`{`, `(`, `,` ...). Each such gap is parsed with the grammar's
//! `fmt_gap` rule, which is built from those same rules; a gap it does not
//! take whole means the grammar changed in a way this module does not
//! follow, and formatting fails instead of guessing.

use super::error::FormatError;
use crate::syntax::parser::{AsmParser, Rule};
use pest::iterators::Pair;
use pest::Parser;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TokKind {
    /// A leaf of the parse tree (identifier, keyword, number, string ...).
    Atom(Rule),
    /// A literal of the grammar that pest matched without a pair.
    Punct(char),
}

#[derive(Debug, Clone, Copy)]
pub struct Tok {
    pub start: usize,
    pub end: usize,
    pub kind: TokKind,
}

#[derive(Debug, Clone, Copy)]
pub struct Comment {
    pub start: usize,
    pub end: usize,
    /// `/* ... */` rather than `// ...`.
    pub block: bool,
}

impl Comment {
    /// The comment as the formatter prints it: a line comment loses its
    /// trailing whitespace (and the `\r` of a CRLF file), a block comment
    /// keeps its text with line ends made `\n`.
    pub fn text(&self, src: &str) -> String {
        let raw = &src[self.start..self.end];
        if self.block {
            raw.replace("\r\n", "\n")
        } else {
            raw.trim_end().to_string()
        }
    }
}

/// Rules whose pair is one token although it has inner pairs: the
/// compound-atomic ones, whose inner pairs are pieces of one word (a
/// string's quotes and escapes belong to it).
pub(super) const WHOLE: &[Rule] = &[Rule::string];

/// Rules that can match without an inner pair and are still no token: an
/// empty list `[ ]` or camera block is punctuation, whitespace and maybe
/// comments, which the gaps hold.
pub(super) const STRUCTURAL: &[Rule] = &[Rule::value_list, Rule::list, Rule::camera_block];

/// The tokens and comments of one file, each sorted by position.
#[derive(Debug, Default)]
pub struct Tokens {
    pub toks: Vec<Tok>,
    pub comments: Vec<Comment>,
}

impl Tokens {
    /// The tokens and comments of `src`, given the `file` pair pest parsed
    /// from it.
    pub fn of(src: &str, root: Pair<'_, Rule>) -> Result<Tokens, FormatError> {
        let mut leaves = Vec::new();
        leaves_of(root, &mut leaves);
        let mut tokens = Tokens::default();
        let mut gap_start = 0;
        for leaf in leaves {
            tokens.gap(src, gap_start, leaf.start)?;
            tokens.toks.push(leaf);
            gap_start = leaf.end;
        }
        tokens.gap(src, gap_start, src.len())?;
        Ok(tokens)
    }

    /// Adds the comments and punctuation of `src[start..end]`, the text
    /// between two leaves.
    fn gap(&mut self, src: &str, start: usize, end: usize) -> Result<(), FormatError> {
        if start == end {
            return Ok(());
        }
        let pieces = AsmParser::parse(Rule::fmt_gap, &src[start..end]).map_err(|e| {
            FormatError::Internal(format!(
                "the grammar matched text at byte {start} that is no token, \
                 whitespace, comment or punctuation the formatter knows: {e}"
            ))
        })?;
        for piece in pieces.flatten() {
            let span = piece.as_span();
            let (from, to) = (start + span.start(), start + span.end());
            match piece.as_rule() {
                Rule::fmt_comment => self.comments.push(Comment {
                    start: from,
                    end: to,
                    block: piece.as_str().starts_with("/*"),
                }),
                Rule::fmt_punct => self.toks.push(Tok {
                    start: from,
                    end: to,
                    // Each of fmt_punct's literals is one character
                    // (grammar_tests).
                    kind: TokKind::Punct(piece.as_str().chars().next().unwrap_or_default()),
                }),
                _ => {} // the gap itself, and its EOI
            }
        }
        Ok(())
    }

    /// The tokens that start in `start..end`.
    pub fn toks_in(&self, start: usize, end: usize) -> &[Tok] {
        let lo = self.toks.partition_point(|t| t.start < start);
        let hi = self.toks.partition_point(|t| t.start < end);
        &self.toks[lo..hi.max(lo)]
    }

    /// The comments that start in `start..end`.
    pub fn comments_in(&self, start: usize, end: usize) -> &[Comment] {
        let lo = self.comments.partition_point(|c| c.start < start);
        let hi = self.comments.partition_point(|c| c.start < end);
        &self.comments[lo..hi.max(lo)]
    }

    /// Each token's text, punctuation included: two files with the same
    /// sequence say the same thing.
    pub fn token_texts<'s>(&self, src: &'s str) -> Vec<&'s str> {
        self.toks.iter().map(|t| &src[t.start..t.end]).collect()
    }
}

/// The leaves under `pair`, in source order. Recursion is bounded: the
/// formatter refuses bracket nesting deeper than `MAX_NESTING` first.
fn leaves_of(pair: Pair<'_, Rule>, out: &mut Vec<Tok>) {
    let rule_kind = pair.as_rule();
    let span = pair.as_span();
    let mut inner = pair.into_inner().peekable();
    let leaf = inner.peek().is_none() && !STRUCTURAL.contains(&rule_kind);
    if !(leaf || WHOLE.contains(&rule_kind)) {
        inner.for_each(|child| leaves_of(child, out));
    } else if span.start() < span.end() {
        // (A zero-width leaf, EOI, marks a place and holds no token.)
        out.push(Tok {
            start: span.start(),
            end: span.end(),
            kind: TokKind::Atom(rule_kind),
        });
    }
}
