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
    let mut pairs =
        AsmParser::parse(Rule::file, text).map_err(|e| syntax_diagnostic(&e, file, text))?;
    let mut cx = Convert {
        file,
        diagnostics: Vec::new(),
    };
    let root = pairs.next().expect("grammar: file");
    let ast = cx.file(root);
    Ok((ast, cx.diagnostics))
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
    let bytes = text.as_bytes();
    let mut depth = 0usize;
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
            b'(' | b'[' | b'{' => {
                depth += 1;
                if depth > MAX_NESTING {
                    return Some(i);
                }
            }
            b')' | b']' | b'}' => depth = depth.saturating_sub(1),
            _ => {}
        }
        i += 1;
    }
    None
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
