//! `asmc fmt`: the canonical layout of `.asm` and `.rules` files.
//!
//! Formatting changes only whitespace and where comments sit; the tokens
//! of the file stay exactly as written, and formatting a formatted file
//! changes nothing.
//!
//! # The canonical style
//!
//! * Two spaces of indentation per block level, one item per line.
//! * A block (`assembly`, `part`, `step`, `errors`, `render`, `check`,
//!   `rule`) is
//!   written `HEADER {`, its items one level deeper, then `}` alone on a
//!   line. An empty block without comments is `HEADER {}`.
//! * A `step` that holds exactly one `mount` line, was written on one line
//!   and has no comment inside stays on one line:
//!   `step s "Title" after a { mount p.m on q.n }`. Every other step is
//!   written as a block. (So the author chooses, and the choice survives
//!   reformatting.)
//! * Everything else is one line, however long, except a `for` clause
//!   broken before `where`, `and` or `or` (below).
//!   `partition g { a, b }` and `camera { fx 1000 ... }` stay inline.
//! * Blank lines: the file's `use` lines come first and are followed by one
//!   blank line. Two items of one block are separated by one blank line
//!   when either of them is a multi-line block (parts, rules, block
//!   steps ...), except two steps, which may be grouped. Elsewhere a blank line is kept where the author left one
//!   or more, and none is added. A block never starts or ends with a
//!   blank line.
//! * Spacing within a line: one space between tokens, except none before
//!   `,` `.` `:` `)` `]`, none after `(` `[` `.`, none between a name and
//!   its `(` or `[` (`box(300, 12, 100)`, `distance(a, b)`, `side[0].p1`),
//!   and none between a number and its unit, except `px` (`400 px`). So
//!   `param radius = 20%`, `a == b`, `after a, b`.
//! * Alignment (docs/language.md#formatting): in a run of consecutive
//!   one-line items of one block (no blank line, comment line or
//!   multi-line item between), trailing comments start in one column, one
//!   space after the longest commented code; `connector`, `partition`,
//!   `message`/`repair`, `mount` and one-line `step` lines pad their cells
//!   to common widths (mount coordinates right-aligned), see `align`.
//! * A `part` with one item, or a `step` with one mating, written on one
//!   line without comments stays on one line. A `for` clause broken before
//!   `where`, `and` or `or` keeps those breaks, two levels deeper.
//! * Numbers, units and strings are printed exactly as written (`1.5e3mm`,
//!   `-125`, `"a \"quoted\" {{word}}"`); only the space between a number
//!   and its unit goes (`15 mm` becomes `15mm`), except before `px`,
//!   which gets one (`400px` becomes `400 px`).
//! * Line ends are `\n`; the text ends with one, unless it is empty (a
//!   file of only whitespace formats to nothing). A byte-order mark goes.
//!
//! # Comments
//!
//! No comment is ever dropped. A line comment is printed without its
//! trailing whitespace; a block comment verbatim (CRLF made LF).
//!
//! * A `//` comment at the end of an item's last line stays there, after one
//!   space: `type panel // interchangeable`. After a block's `{` it stays
//!   on the header line; after its `}` on the `}` line.
//! * A `//` comment on the next line that starts in the same column as such
//!   a trailing comment continues it, and stays aligned under it.
//! * Comments on lines of their own, and block comments `/* */` wherever
//!   they are, go on their own lines before the item that follows them, or
//!   at the end of the block (before `}`) when no item follows.
//! * Comments between the tokens of one item (or of a block's header) go on
//!   their own lines just before that item.
//!
//! # Safety
//!
//! Before returning, the output is parsed again and its tokens and comments
//! are compared with the input's; on a mismatch (a formatter bug) the result
//! is an error and the caller keeps the file as it was.

mod align;
mod error;
#[cfg(test)]
mod grammar_tests;
mod line_breaks;
mod spacing;
mod tokens;

use crate::syntax::parser::{AsmParser, Rule};
use pest::iterators::Pair;
use pest::Parser;
use tokens::Tokens;

pub use error::FormatError;

pub use crate::syntax::MAX_NESTING;

/// The canonical form of a `.asm` or `.rules` file.
pub fn format_source(text: &str) -> Result<String, FormatError> {
    let root = parse(text)?;
    let tokens = Tokens::of(text, root.clone())?;
    let formatted = line_breaks::Layout::new(text, &tokens).file(root);
    verify(text, &tokens, &formatted)?;
    Ok(formatted)
}

fn parse(text: &str) -> Result<Pair<'_, Rule>, FormatError> {
    check_nesting(text)?;
    let mut pairs =
        AsmParser::parse(Rule::file, text).map_err(|e| FormatError::Syntax(Box::new(e)))?;
    pairs
        .next()
        .ok_or_else(|| FormatError::Internal("the parser returned no `file`".into()))
}

/// Refuses bracket nesting deeper than the checker does.
fn check_nesting(text: &str) -> Result<(), FormatError> {
    match crate::syntax::too_deep(text) {
        Some(offset) => Err(FormatError::TooDeep { offset }),
        None => Ok(()),
    }
}

/// Checks that `formatted` has the tokens and comments of `text`.
fn verify(text: &str, tokens: &Tokens, formatted: &str) -> Result<(), FormatError> {
    let root = parse(formatted)
        .map_err(|e| FormatError::Internal(format!("the formatted text does not parse: {e}")))?;
    let again = Tokens::of(formatted, root)?;
    let (before, after) = (tokens.token_texts(text), again.token_texts(formatted));
    if before != after {
        let at = before
            .iter()
            .zip(&after)
            .position(|(a, b)| a != b)
            .unwrap_or(before.len().min(after.len()));
        return Err(FormatError::Internal(format!(
            "token {at} changed from {:?} to {:?}",
            before.get(at),
            after.get(at)
        )));
    }
    let comments = |src: &str, l: &Tokens| {
        let mut all: Vec<String> = l.comments.iter().map(|c| c.text(src)).collect();
        all.sort();
        all
    };
    if comments(text, tokens) != comments(formatted, &again) {
        return Err(FormatError::Internal(
            "a comment was lost or changed".into(),
        ));
    }
    Ok(())
}
