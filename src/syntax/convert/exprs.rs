//! Expressions: operator precedence (a Pratt parser) and the bound on
//! their size.

use super::converter::Convert;
use crate::diagnostics::{codes, Diagnostic};
use crate::syntax::ast::*;
use crate::syntax::parser::Rule;
use pest::iterators::Pair;
use pest::pratt_parser::{Assoc, Op, PrattParser};
use std::sync::OnceLock;

/// Operators and operands in one expression: expressions are converted and
/// evaluated recursively, so chains like `not not … x` are bounded too.
const MAX_EXPR_TERMS: usize = 512;

fn pratt() -> &'static PrattParser<Rule> {
    static PRATT: OnceLock<PrattParser<Rule>> = OnceLock::new();
    PRATT.get_or_init(|| {
        // Lowest precedence first: `not a == b` reads as `not (a == b)`.
        PrattParser::new()
            .op(Op::infix(Rule::op_or, Assoc::Left))
            .op(Op::infix(Rule::op_and, Assoc::Left))
            .op(Op::prefix(Rule::op_not))
            .op(Op::infix(Rule::op_eq, Assoc::Left)
                | Op::infix(Rule::op_ne, Assoc::Left)
                | Op::infix(Rule::op_le, Assoc::Left)
                | Op::infix(Rule::op_ge, Assoc::Left)
                | Op::infix(Rule::op_lt, Assoc::Left)
                | Op::infix(Rule::op_gt, Assoc::Left))
    })
}

impl Convert {
    pub(super) fn expr(&mut self, pair: Pair<Rule>) -> Expr {
        let span = self.span(&pair);
        let terms = pair.clone().into_inner().count();
        if terms > MAX_EXPR_TERMS {
            self.diagnostics.push(
                Diagnostic::error(
                    codes::NESTING_TOO_DEEP,
                    span,
                    format!("this expression has {terms} operators and operands; at most {MAX_EXPR_TERMS} are allowed"),
                )
                .label("too long")
                .help("split the condition into several `for … where` clauses"),
            );
            // The diagnostic keeps the model from being built; the value
            // only lets conversion go on.
            return Expr {
                kind: ExprKind::Str(String::new()),
                span,
            };
        }
        let pairs = pair.into_inner();
        // pratt calls one closure at a time, but several need `self`.
        let cell = std::cell::RefCell::new(self);
        let expr = pratt()
            .map_primary(|p| cell.borrow_mut().primary(p))
            .map_prefix(|op, rhs| {
                let span = cell.borrow().span(&op).to(rhs.span);
                Expr {
                    kind: ExprKind::Not(Box::new(rhs)),
                    span,
                }
            })
            .map_infix(|lhs, op, rhs| {
                let bin = match op.as_rule() {
                    Rule::op_or => BinOp::Or,
                    Rule::op_and => BinOp::And,
                    Rule::op_eq => BinOp::Eq,
                    Rule::op_ne => BinOp::Ne,
                    Rule::op_lt => BinOp::Lt,
                    Rule::op_le => BinOp::Le,
                    Rule::op_gt => BinOp::Gt,
                    _ => BinOp::Ge,
                };
                let span = lhs.span.to(rhs.span);
                Expr {
                    kind: ExprKind::Binary(bin, Box::new(lhs), Box::new(rhs)),
                    span,
                }
            })
            .parse(pairs);
        expr
    }

    pub(super) fn primary(&mut self, pair: Pair<Rule>) -> Expr {
        let span = self.span(&pair);
        let kind = match pair.as_rule() {
            Rule::expr => return self.expr(pair),
            Rule::call => {
                let mut inner = pair.into_inner();
                let name = self.ident(inner.next().expect("grammar: call name"));
                ExprKind::Call(name, inner.map(|a| self.arg(a)).collect())
            }
            Rule::list => ExprKind::List(pair.into_inner().map(|e| self.expr(e)).collect()),
            Rule::qty => ExprKind::Qty(self.qty(pair)),
            Rule::string => ExprKind::Str(self.string(pair).node),
            _ => ExprKind::Path(pair.into_inner().map(|i| self.ident(i)).collect()),
        };
        Expr { kind, span }
    }

    fn arg(&mut self, pair: Pair<Rule>) -> Arg {
        if pair.as_rule() != Rule::named_arg {
            return Arg {
                name: None,
                value: self.expr(pair),
            };
        }
        let mut inner = pair.into_inner();
        let name = self.ident(inner.next().expect("grammar: argument name"));
        let value = self.expr(inner.next().expect("grammar: argument value"));
        Arg {
            name: Some(name),
            value,
        }
    }
}
