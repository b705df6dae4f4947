//! Rule expressions: names bound, calls checked, types inferred.

use super::calls;
pub use super::types::expect;
use super::types::mismatch;
use super::units;
use crate::diagnostics::{codes, suggest, Diagnostic, Diagnostics};
use crate::model::{Binding, CmpOp, Expr, ExprKind, Member, ParamValue, Type, Var};
use crate::source::Span;
use crate::syntax::ast::{self, BinOp};
use std::collections::BTreeMap;

/// What a rule expression can name: the bindings of §4, the `for`
/// variables declared so far and the rule's parameters.
pub struct Scope<'a> {
    pub fors: Vec<(String, Type)>,
    pub params: &'a BTreeMap<String, ParamValue>,
}

impl Scope<'_> {
    fn lookup(&self, name: &str) -> Option<(Var, Type)> {
        if let Some(i) = self.fors.iter().rposition(|(n, _)| n == name) {
            return Some((Var::For(i), self.fors[i].1.clone()));
        }
        if let Some(v) = self.params.get(name) {
            return Some((Var::Param(name.to_string()), v.ty()));
        }
        Binding::ALL
            .iter()
            .find(|(_, n)| *n == name)
            .map(|(b, _)| (Var::Binding(*b), b.ty()))
    }

    fn names(&self) -> Vec<&str> {
        let mut names: Vec<&str> = Binding::ALL.iter().map(|(_, n)| *n).collect();
        names.extend(self.params.keys().map(String::as_str));
        names.extend(self.fors.iter().map(|(n, _)| n.as_str()));
        names
    }
}

/// Resolves and types one expression. One arm per kind of expression, each
/// a few lines; one match keeps the typing rules side by side, which is
/// why the function is longer than most.
pub fn resolve(e: &ast::Expr, scope: &Scope, diags: &mut Diagnostics) -> Option<Expr> {
    let (kind, ty) = match &e.kind {
        ast::ExprKind::Path(segments) => return resolve_path(segments, scope, diags),
        ast::ExprKind::Qty(q) => {
            let v = units::value(q, None);
            let ty = v.ty();
            (ExprKind::Literal(v), ty)
        }
        ast::ExprKind::Str(s) => (ExprKind::Literal(ParamValue::Text(s.clone())), Type::Text),
        ast::ExprKind::List(items) => {
            let items: Vec<Expr> = items
                .iter()
                .map(|i| resolve(i, scope, diags))
                .collect::<Option<_>>()?;
            let elem = items.first().map(|i| i.ty.clone()).unwrap_or(Type::Any);
            for item in &items[1..] {
                if !item.ty.compatible(&elem) {
                    diags.push(mismatch(
                        item,
                        &elem,
                        "every element of a list has the same type",
                    ));
                    return None;
                }
            }
            (ExprKind::List(items), Type::List(Box::new(elem)))
        }
        ast::ExprKind::Not(inner) => {
            let inner = resolve(inner, scope, diags)?;
            expect(&inner, &Type::Bool, diags)?;
            (ExprKind::Not(Box::new(inner)), Type::Bool)
        }
        ast::ExprKind::Binary(op, l, r) => {
            let l = resolve(l, scope, diags);
            let r = resolve(r, scope, diags);
            let (l, r) = (l?, r?);
            binary(*op, l, r, e.span, diags)?
        }
        ast::ExprKind::Call(name, args) => {
            let func = calls::lookup(name, diags)?;
            let slots = calls::match_args(func, name, args, e.span, diags)?;
            // Every argument is resolved, so that each reports its errors.
            let resolved: Vec<Option<Option<Expr>>> = slots
                .iter()
                .map(|a| a.map(|a| resolve(a, scope, diags)))
                .collect();
            let slots: Vec<Option<Expr>> = resolved
                .into_iter()
                .map(|slot| match slot {
                    None => Some(None),
                    Some(arg) => arg.map(Some),
                })
                .collect::<Option<_>>()?;
            calls::typed(func, slots, e.span, diags)?
        }
    };
    Some(Expr {
        kind,
        ty,
        span: e.span,
    })
}

fn resolve_path(segments: &[ast::Ident], scope: &Scope, diags: &mut Diagnostics) -> Option<Expr> {
    let first = &segments[0];
    let Some((var, ty)) = scope.lookup(&first.node) else {
        let names = scope.names();
        diags.push(
            Diagnostic::error(
                codes::UNKNOWN_NAME,
                first.span,
                format!("`{}` names nothing in this rule", first.node),
            )
            .label("unknown name")
            .help(
                suggest(&first.node, names.iter().copied())
                    .unwrap_or_else(|| format!("the names in scope are {}", names.join(", "))),
            ),
        );
        return None;
    };
    let mut expr = Expr {
        kind: ExprKind::Var(var),
        ty,
        span: first.span,
    };
    for seg in &segments[1..] {
        let Some((member, ty)) = Member::lookup(&expr.ty, &seg.node) else {
            let fields = Member::names_for(&expr.ty);
            let help = if fields.is_empty() {
                "this value has no fields".to_string()
            } else {
                suggest(&seg.node, fields.iter().copied())
                    .unwrap_or_else(|| format!("its fields are {}", fields.join(", ")))
            };
            diags.push(
                Diagnostic::error(
                    codes::UNKNOWN_NAME,
                    seg.span,
                    format!("{} has no field `{}`", expr.ty.describe(), seg.node),
                )
                .label("unknown field")
                .help(help),
            );
            return None;
        };
        let span = expr.span.to(seg.span);
        expr = Expr {
            kind: ExprKind::Member(Box::new(expr), member),
            ty,
            span,
        };
    }
    Some(expr)
}

fn binary(
    op: BinOp,
    l: Expr,
    r: Expr,
    span: Span,
    diags: &mut Diagnostics,
) -> Option<(ExprKind, Type)> {
    let (l, r) = (Box::new(l), Box::new(r));
    let cmp = match op {
        BinOp::And | BinOp::Or => {
            expect(&l, &Type::Bool, diags)?;
            expect(&r, &Type::Bool, diags)?;
            let kind = if op == BinOp::And {
                ExprKind::And(l, r)
            } else {
                ExprKind::Or(l, r)
            };
            return Some((kind, Type::Bool));
        }
        BinOp::Eq => CmpOp::Eq,
        BinOp::Ne => CmpOp::Ne,
        BinOp::Lt => CmpOp::Lt,
        BinOp::Le => CmpOp::Le,
        BinOp::Gt => CmpOp::Gt,
        BinOp::Ge => CmpOp::Ge,
    };
    if !l.ty.compatible(&r.ty) {
        let help = if matches!(l.ty, Type::Number) || matches!(r.ty, Type::Number) {
            "give the number a unit, e.g. `5mm`, `90deg` or `20%`".to_string()
        } else {
            format!("`{}` compares values of one type", op.as_str())
        };
        diags.push(
            Diagnostic::error(
                codes::TYPE_MISMATCH,
                span,
                format!(
                    "cannot compare {} with {}",
                    l.ty.describe(),
                    r.ty.describe()
                ),
            )
            .label("these do not compare")
            .help(help),
        );
        return None;
    }
    let ordered = matches!(cmp, CmpOp::Lt | CmpOp::Le | CmpOp::Gt | CmpOp::Ge);
    if ordered
        && !matches!(
            l.ty,
            Type::Number | Type::Length | Type::Fraction | Type::Angle
        )
    {
        diags.push(
            Diagnostic::error(
                codes::TYPE_MISMATCH,
                span,
                format!("{} has no order", l.ty.describe()),
            )
            .label(format!(
                "`{}` needs numbers, lengths or angles",
                op.as_str()
            )),
        );
        return None;
    }
    Some((ExprKind::Compare(cmp, l, r), Type::Bool))
}
