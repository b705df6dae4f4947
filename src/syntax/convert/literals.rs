//! Literals and references: strings, numbers, quantities, vectors, axes,
//! instance and mount references.

use super::converter::Convert;
use crate::diagnostics::{codes, Diagnostic};
use crate::source::Span;
use crate::syntax::ast::*;
use crate::syntax::parser::Rule;
use pest::iterators::Pair;

impl Convert {
    pub(super) fn string(&mut self, pair: Pair<Rule>) -> Spanned<String> {
        let span = self.span(&pair);
        let body = pair.into_inner().next().expect("grammar: string body");
        let raw = body.as_str();
        let mut out = String::with_capacity(raw.len());
        let mut chars = raw.char_indices();
        while let Some((i, c)) = chars.next() {
            if c != '\\' {
                out.push(c);
                continue;
            }
            match chars.next() {
                Some((_, '"')) => out.push('"'),
                Some((_, '\\')) => out.push('\\'),
                Some((_, 'n')) => out.push('\n'),
                Some((_, other)) => {
                    let start = body.as_span().start() + i;
                    self.diagnostics.push(
                        Diagnostic::error(
                            codes::INVALID_ESCAPE,
                            Span::new(self.file, start, start + 1 + other.len_utf8()),
                            format!("unknown escape `\\{other}` in a string"),
                        )
                        .label("not an escape")
                        .help("the escapes are `\\\"`, `\\\\` and `\\n`; write `\\\\` for a backslash"),
                    );
                    out.push(other);
                }
                None => out.push('\\'),
            }
        }
        Spanned::new(out, span)
    }

    pub(super) fn number(&mut self, pair: &Pair<Rule>) -> f64 {
        let value: f64 = pair.as_str().parse().unwrap_or(f64::INFINITY);
        if !value.is_finite() {
            self.diagnostics.push(
                Diagnostic::error(
                    codes::NUMBER_OUT_OF_RANGE,
                    self.span(pair),
                    format!("`{}` is too large to be a number", pair.as_str()),
                )
                .label("out of range")
                .help("numbers must be finite; no real size or angle is this large"),
            );
            return 0.0;
        }
        value
    }

    pub(super) fn int(&mut self, pair: Pair<Rule>) -> Spanned<u64> {
        let span = self.span(&pair);
        let value = pair.as_str().parse().unwrap_or_else(|_| {
            self.diagnostics.push(
                Diagnostic::error(
                    codes::NUMBER_OUT_OF_RANGE,
                    span,
                    format!("`{}` is too large", pair.as_str()),
                )
                .label("out of range")
                .help("whole numbers here must be below 2^64"),
            );
            0
        });
        Spanned::new(value, span)
    }

    pub(super) fn qty(&mut self, pair: Pair<Rule>) -> Quantity {
        let span = self.span(&pair);
        let mut inner = pair.into_inner();
        let number = inner.next().expect("grammar: qty number");
        let value = self.number(&number);
        let unit = inner.next().map(|u| {
            let node = match u.as_str() {
                "mm" => Unit::Mm,
                "cm" => Unit::Cm,
                "m" => Unit::M,
                "deg" => Unit::Deg,
                "rad" => Unit::Rad,
                "%" => Unit::Percent,
                _ => Unit::Px,
            };
            Spanned::new(node, self.span(&u))
        });
        Quantity { value, unit, span }
    }

    pub(super) fn vec3(&mut self, pair: Pair<Rule>) -> Vec3 {
        let span = self.span(&pair);
        let mut inner = pair.into_inner();
        let mut next = || self.qty(inner.next().expect("grammar: vec3 component"));
        let xyz = [next(), next(), next()];
        Vec3 { xyz, span }
    }

    pub(super) fn axis(&self, pair: Pair<Rule>) -> Spanned<Axis> {
        let text = pair.as_str();
        let sign = if text.starts_with('-') { -1 } else { 1 };
        let axis = plane_index(&text[1..]);
        Spanned::new(Axis { sign, axis }, self.span(&pair))
    }

    pub(super) fn inst(&mut self, pair: Pair<Rule>) -> InstRef {
        let span = self.span(&pair);
        let mut inner = pair.into_inner();
        let name = self.ident(inner.next().expect("grammar: inst name"));
        let index = inner.next().map(|p| self.int(p));
        InstRef { name, index, span }
    }

    pub(super) fn mref(&mut self, pair: Pair<Rule>) -> MountRef {
        let span = self.span(&pair);
        let mut inner = pair.into_inner();
        let inst = self.inst(inner.next().expect("grammar: mref inst"));
        let path = inner.map(|p| self.ident(p)).collect();
        MountRef { inst, path, span }
    }
}

/// `x`, `y` or `z` as 0, 1, 2.
pub(super) fn plane_index(text: &str) -> usize {
    match text {
        "x" => 0,
        "y" => 1,
        _ => 2,
    }
}
