//! `asm::unused-param`: a rule's parameter that nothing in the rule reads.
//! Functions read no parameter by name, so a `size` that is declared but
//! never passed as `size: size` is one of these.

use crate::diagnostics::{codes, Diagnostic, Diagnostics};
use crate::model::{Action, Expr, ExprKind, Func, Piece, RuleDef, Var};
use crate::syntax::ast::{self, RuleItem};
use std::collections::BTreeSet;

/// Warns about each `param` of `rule` that `def`, its resolved form, never
/// reads.
pub fn check(rule: &ast::Rule, def: &RuleDef, diags: &mut Diagnostics) {
    let mut read = BTreeSet::new();
    let mut called = BTreeSet::new();
    for e in exprs_of(def) {
        walk(e, &mut read, &mut called);
    }
    for item in &rule.items {
        let RuleItem::Param(p) = item else { continue };
        if read.contains(p.name.node.as_str()) {
            continue;
        }
        diags.push(
            Diagnostic::warning(
                codes::UNUSED_PARAM,
                p.name.span,
                format!(
                    "rule `{}` never reads its parameter `{}`",
                    def.name, p.name.node
                ),
            )
            .label("declared, never read")
            .help(help(&p.name.node, &called)),
        );
    }
}

fn help(name: &str, called: &BTreeSet<&'static str>) -> String {
    let takes_it = Func::ALL
        .iter()
        .find(|(f, n)| called.contains(n) && f.named().iter().any(|a| a.name == name));
    match takes_it {
        Some((_, func)) => format!(
            "`{func}` reads no parameter by name: pass it as `{func}(…, {name}: {name})`, or remove the `param` line"
        ),
        None => format!(
            "use `{name}` in a condition, an argument or a message (`{{{name}}}`), or remove the `param` line"
        ),
    }
}

fn exprs_of(def: &RuleDef) -> Vec<&Expr> {
    let mut out = Vec::new();
    for f in &def.fors {
        out.push(&f.source);
        out.extend(f.filter.as_ref());
    }
    if let Action::Place {
        what, on, turned, ..
    } = &def.action
    {
        out.extend([what, on]);
        out.extend(turned.as_ref());
    }
    for piece in def.message.pieces.iter().chain(&def.repair.pieces) {
        if let Piece::Hole(e) = piece {
            out.push(e);
        }
    }
    out
}

fn walk<'e>(e: &'e Expr, read: &mut BTreeSet<&'e str>, called: &mut BTreeSet<&'static str>) {
    match &e.kind {
        ExprKind::Var(Var::Param(name)) => {
            read.insert(name);
        }
        ExprKind::Var(_) | ExprKind::Literal(_) => {}
        ExprKind::Member(inner, _) | ExprKind::Not(inner) => walk(inner, read, called),
        ExprKind::Call(func, args) => {
            called.extend(Func::ALL.iter().filter(|(f, _)| f == func).map(|(_, n)| *n));
            for a in args {
                walk(a, read, called);
            }
        }
        ExprKind::List(items) => {
            for a in items {
                walk(a, read, called);
            }
        }
        ExprKind::And(a, b) | ExprKind::Or(a, b) | ExprKind::Compare(_, a, b) => {
            walk(a, read, called);
            walk(b, read, called);
        }
    }
}
