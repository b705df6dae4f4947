//! pest parse tree → AST, one file per construct: the file and its `use`
//! lines here, literals and references, the assembly's items, the render
//! block, rules, and expressions. The grammar guarantees the shape of each
//! pair, so the accessors only fail on a grammar/convert mismatch, which the
//! test suite exercises on every construct.

mod assembly;
mod converter;
mod exprs;
mod literals;
mod render;
mod rules;

use super::ast::*;
use super::errors::syntax_diagnostic;
use super::parser::{AsmParser, Rule};
use crate::diagnostics::{codes, Diagnostic};
use crate::source::{FileId, Span};
use converter::Convert;
use pest::iterators::Pair;
use pest::Parser;

/// Deeper bracket nesting than this is refused before pest sees it: pest
/// and the converter recurse, and no real file nests this deep.
pub const MAX_NESTING: usize = 64;

/// Parses one file. On a syntax error the result is `Err` with one
/// diagnostic; value errors (bad escapes, numbers out of range) come back
/// beside a usable AST.
pub fn parse_file(file: FileId, text: &str) -> Result<(File, Vec<Diagnostic>), Diagnostic> {
    check_nesting(file, text)?;
    check_words(file, text)?;
    let mut pairs =
        AsmParser::parse(Rule::file, text).map_err(|e| syntax_diagnostic(&e, file, text))?;
    let mut cx = Convert {
        file,
        diagnostics: Vec::new(),
    };
    let root = pairs.next().expect("grammar: file");
    let ast = cx.file(root);
    let mut diagnostics = bidi_warnings(file, text);
    diagnostics.append(&mut cx.diagnostics);
    Ok((ast, diagnostics))
}

fn check_nesting(file: FileId, text: &str) -> Result<(), Diagnostic> {
    match too_deep(text) {
        None => Ok(()),
        Some(i) => Err(Diagnostic::error(
            codes::NESTING_TOO_DEEP,
            Span::new(file, i, i + 1),
            format!("brackets nest deeper than {MAX_NESTING} levels"),
        )
        .label("too deep here")
        .help("split the expression or close the brackets opened before")),
    }
}

/// The offset of the first bracket nested deeper than [`MAX_NESTING`],
/// skipping strings and comments, whose brackets do not nest. pest and the
/// formatter recurse per level, so deeper files are refused before them.
pub fn too_deep(text: &str) -> Option<usize> {
    let mut depth = 0usize;
    let mut found = None;
    walk_code(text, |i, b| {
        match b {
            b'(' | b'[' | b'{' => {
                depth += 1;
                if depth > MAX_NESTING {
                    found = Some(i);
                    return false;
                }
            }
            b')' | b']' | b'}' => depth = depth.saturating_sub(1),
            _ => {}
        }
        true
    });
    found
}

/// Calls `visit` with each byte outside strings and comments and its
/// offset, until it returns false.
pub fn walk_code(text: &str, mut visit: impl FnMut(usize, u8) -> bool) {
    let bytes = text.as_bytes();
    let mut i = 0;
    while i < bytes.len() {
        match bytes[i] {
            b'"' => {
                i += 1;
                while i < bytes.len() && bytes[i] != b'"' && bytes[i] != b'\n' {
                    i += if bytes[i] == b'\\' { 2 } else { 1 };
                }
            }
            b'/' if bytes.get(i + 1) == Some(&b'/') => {
                while i < bytes.len() && bytes[i] != b'\n' {
                    i += 1;
                }
            }
            b'/' if bytes.get(i + 1) == Some(&b'*') => {
                i += 2;
                while i + 1 < bytes.len() && !(bytes[i] == b'*' && bytes[i + 1] == b'/') {
                    i += 1;
                }
                i += 1;
            }
            b => {
                if !visit(i, b) {
                    return;
                }
            }
        }
        i += 1;
    }
}

/// Names (and numbers) longer than this are refused before pest sees
/// them: every later stage copies and compares names, and "did you mean"
/// compares them with each other, so one 10 MB name cost 570 MB.
pub const MAX_WORD_BYTES: usize = 256;

fn check_words(file: FileId, text: &str) -> Result<(), Diagnostic> {
    let mut run_start = None;
    let mut found = None;
    walk_code(text, |i, b| {
        if b.is_ascii_alphanumeric() || b == b'_' {
            let start = *run_start.get_or_insert(i);
            if i + 1 - start > MAX_WORD_BYTES {
                found = Some(start);
                return false;
            }
        } else {
            run_start = None;
        }
        true
    });
    let Some(start) = found else {
        return Ok(());
    };
    let end = text[start..]
        .find(|c: char| !(c.is_ascii_alphanumeric() || c == '_'))
        .map_or(text.len(), |n| start + n);
    // The label covers the allowed length and one more, not a name of
    // megabytes.
    let shown = end.min(start + MAX_WORD_BYTES + 1);
    Err(Diagnostic::error(
        codes::NAME_TOO_LONG,
        Span::new(file, start, shown),
        format!(
            "a name or number of {} characters; at most {MAX_WORD_BYTES} are allowed",
            end - start
        ),
    )
    .label("too long")
    .help("use a shorter name; no part, mount or step needs one this long"))
}

/// Bidirectional control characters (U+202A–U+202E, U+2066–U+2069) make a
/// line display in another order than it is read (the "Trojan Source"
/// attack): a warning for each, wherever it is.
fn bidi_warnings(file: FileId, text: &str) -> Vec<Diagnostic> {
    text.char_indices()
        .filter(|(_, c)| matches!(c, '\u{202A}'..='\u{202E}' | '\u{2066}'..='\u{2069}'))
        .map(|(i, c)| {
            Diagnostic::warning(
                codes::BIDI_CONTROL,
                Span::new(file, i, i + c.len_utf8()),
                format!(
                    "an invisible bidirectional control character (U+{:04X}) is here",
                    u32::from(c)
                ),
            )
            .label("reorders how this line is displayed")
            .help("remove it: it can make the text show in another order than asmc reads it")
        })
        .collect()
}

impl Convert {
    fn file(&mut self, pair: Pair<Rule>) -> File {
        let span = self.span(&pair);
        let mut uses = Vec::new();
        let mut assembly = None;
        let mut rules = Vec::new();
        for p in pair.into_inner() {
            match p.as_rule() {
                Rule::use_line => uses.push(self.use_line(p)),
                Rule::assembly => assembly = Some(self.assembly(p)),
                Rule::rule => rules.push(self.rule(p)),
                _ => {}
            }
        }
        let body = match assembly {
            Some(a) => Body::Assembly(a),
            None => Body::Rules(rules),
        };
        File { uses, body, span }
    }

    pub(super) fn use_line(&mut self, pair: Pair<Rule>) -> Use {
        let span = self.span(&pair);
        let target = pair.into_inner().nth(1).expect("grammar: use target");
        let tspan = self.span(&target);
        let node = match target.as_rule() {
            Rule::kw_std => UseTarget::Std,
            _ => UseTarget::Path(self.string(target).node),
        };
        Use {
            target: Spanned::new(node, tspan),
            span,
        }
    }
}
