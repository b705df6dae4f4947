//! Query planning for `for` clauses: `for site in sites where … and
//! distance(site, X) <= R` asks for the sites near X, and a k-d tree
//! answers that without testing every mount of the state (the standard
//! `wrong_location` rule runs once per edge, and a large assembly has
//! thousands of sites).

use super::eval::Env;
use super::value::Value;
use crate::model::{Binding, CmpOp, Expr, ExprKind, ForDef, Func, Var};

/// Room left around the radius: the filter itself decides, with its own
/// tolerance, so the index must only never drop a site it would keep.
const MARGIN: f64 = 1e-6;

/// The elements of the `depth`-th clause's `sites` that may pass its
/// filter, in the order of `sites`; `None` when the clause is not of that
/// form (then every element is tested). Each element returned still goes
/// through the whole filter; the ones left out fail one of its `and`ed
/// conditions.
pub fn near_sites(env: &Env, clause: &ForDef, depth: usize) -> Option<Vec<Value>> {
    if clause.source.kind != ExprKind::Var(Var::Binding(Binding::Sites)) {
        return None;
    }
    let mut conditions = Vec::new();
    conjuncts(clause.filter.as_ref()?, &mut conditions);
    let (centre, radius) = conditions
        .into_iter()
        .find_map(|c| distance_bound(c, depth))?;
    let Ok(Value::Mount(centre)) = env.eval(centre) else {
        return None;
    };
    let radius = env.number(&env.eval(radius).ok()?)?;
    let cx = env.cx;
    let sites = cx.site_index();
    let near = sites
        .index
        .within(&cx.mount_position(centre), radius + MARGIN);
    Some(
        near.into_iter()
            .map(|k| Value::Mount(sites.sites[k]))
            .collect(),
    )
}

/// The operands of a chain of `and`s.
fn conjuncts<'e>(e: &'e Expr, out: &mut Vec<&'e Expr>) {
    match &e.kind {
        ExprKind::And(a, b) => {
            conjuncts(a, out);
            conjuncts(b, out);
        }
        _ => out.push(e),
    }
}

/// `distance(v, X) <= R` (or `<`, or written the other way round) for the
/// variable `v` of clause `depth`, with X and R free of `v`: (X, R).
fn distance_bound(e: &Expr, depth: usize) -> Option<(&Expr, &Expr)> {
    let ExprKind::Compare(op, a, b) = &e.kind else {
        return None;
    };
    let (call, radius) = match op {
        CmpOp::Le | CmpOp::Lt => (a, b),
        CmpOp::Ge | CmpOp::Gt => (b, a),
        _ => return None,
    };
    let ExprKind::Call(Func::Distance, args) = &call.kind else {
        return None;
    };
    let [p, q] = args.as_slice() else {
        return None;
    };
    let is_var = |x: &Expr| x.kind == ExprKind::Var(Var::For(depth));
    let centre = match (is_var(p), is_var(q)) {
        (true, false) => q,
        (false, true) => p,
        _ => return None,
    };
    (!mentions(centre, depth) && !mentions(radius, depth)).then_some((centre, radius))
}

/// Whether `e` uses the variable of clause `depth`.
fn mentions(e: &Expr, depth: usize) -> bool {
    match &e.kind {
        ExprKind::Var(v) => *v == Var::For(depth),
        ExprKind::Member(base, _) | ExprKind::Not(base) => mentions(base, depth),
        ExprKind::Call(_, args) | ExprKind::List(args) => args.iter().any(|a| mentions(a, depth)),
        ExprKind::Literal(_) => false,
        ExprKind::And(a, b) | ExprKind::Or(a, b) | ExprKind::Compare(_, a, b) => {
            mentions(a, depth) || mentions(b, depth)
        }
    }
}
