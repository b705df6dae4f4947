//! Recovers what the formatter lays out from a pest parse: the tokens, and
//! the comments that the grammar's silent `COMMENT` rule drops.
//!
//! pest keeps no trace of whitespace, comments or the literal punctuation of
//! a rule (`{`, `(`, `,` ...). Those can only sit in the gaps between the
//! atomic tokens of the tree, so every gap is scanned once: comments are
//! cut out by byte position and whatever else is not whitespace is a
//! punctuation token.

use crate::syntax::parser::Rule;
use pest::iterators::Pair;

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

/// The tokens and comments of one file, each sorted by position.
#[derive(Debug, Default)]
pub struct Lexed {
    pub toks: Vec<Tok>,
    pub comments: Vec<Comment>,
}

impl Lexed {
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

/// Non-atomic rules that can match without any inner pair (an empty list
/// `[ ]`, an empty camera block): a leaf of the tree, but its text is
/// punctuation, whitespace and maybe comments, which the gap scan handles.
fn is_structural_leaf(rule_kind: Rule) -> bool {
    matches!(
        rule_kind,
        Rule::value_list | Rule::list | Rule::camera_block
    )
}

/// Tokens and comments of `src`, given the `file` pair pest parsed from it.
pub fn lex(src: &str, root: Pair<'_, Rule>) -> Lexed {
    let mut atoms: Vec<Tok> = Vec::new();
    let mut covered_to = 0usize;
    // `flatten` walks the tree iteratively, in source order.
    for pair in root.into_inner().flatten() {
        let span = pair.as_span();
        let (start, end) = (span.start(), span.end());
        if start < covered_to || start == end {
            continue; // inside a string, or a zero-width marker such as EOI
        }
        let rule_kind = pair.as_rule();
        let leaf = pair.clone().into_inner().next().is_none();
        // A string is compound-atomic: its body is a pair, but its quotes
        // and escapes belong to one token.
        if rule_kind == Rule::string || (leaf && !is_structural_leaf(rule_kind)) {
            atoms.push(Tok {
                start,
                end,
                kind: TokKind::Atom(rule_kind),
            });
            covered_to = end;
        }
    }

    let mut lexed = Lexed::default();
    let mut gap_start = 0;
    for atom in atoms {
        scan_gap(src, gap_start, atom.start, &mut lexed);
        lexed.toks.push(atom);
        gap_start = atom.end;
    }
    scan_gap(src, gap_start, src.len(), &mut lexed);
    lexed
}

fn is_whitespace(c: char) -> bool {
    // The grammar's WHITESPACE rule.
    matches!(c, ' ' | '\t' | '\r' | '\n' | '\u{FEFF}')
}

/// Splits `src[start..end]`, text that pest matched between two atoms, into
/// comments and punctuation. It was matched as WHITESPACE, COMMENT and
/// literals, so a `/` can only open a comment.
fn scan_gap(src: &str, start: usize, end: usize, out: &mut Lexed) {
    let gap = &src[start..end];
    let mut i = 0;
    while i < gap.len() {
        let rest = &gap[i..];
        if rest.starts_with("//") {
            let len = rest.find('\n').unwrap_or(rest.len());
            out.comments.push(Comment {
                start: start + i,
                end: start + i + len,
                block: false,
            });
            i += len;
        } else if let Some(body) = rest.strip_prefix("/*") {
            let len = body.find("*/").map_or(rest.len(), |k| k + 4);
            out.comments.push(Comment {
                start: start + i,
                end: start + i + len,
                block: true,
            });
            i += len;
        } else {
            let c = rest.chars().next().unwrap_or(' ');
            if !is_whitespace(c) {
                out.toks.push(Tok {
                    start: start + i,
                    end: start + i + c.len_utf8(),
                    kind: TokKind::Punct(c),
                });
            }
            i += c.len_utf8().max(1);
        }
    }
}
