//! Evaluation of typed rule expressions for one correct edge.

use super::context::EdgeContext;
use super::value::{number, PartVal, Value};
use crate::geometry::{mirrored_sites, Axis, Plane};
use crate::model::{Binding, CmpOp, Expr, ExprKind, Func, Member, ParamValue, RuleDef, Var};

/// What the names of one rule are bound to while it runs on one edge.
pub struct Env<'a> {
    pub cx: &'a EdgeContext<'a>,
    pub rule: &'a RuleDef,
    pub fors: Vec<Value>,
    /// The step an `omit` skips to, for `{next.…}`.
    pub next: Option<usize>,
}

pub type EvalResult = Result<Value, String>;

impl Env<'_> {
    pub fn eval(&self, e: &Expr) -> EvalResult {
        Ok(match &e.kind {
            ExprKind::Var(Var::Binding(b)) => self.binding(*b)?,
            ExprKind::Var(Var::For(i)) => self
                .fors
                .get(*i)
                .cloned()
                .ok_or("`for` variable not bound")?,
            ExprKind::Var(Var::Param(name)) => param_value(
                self.rule
                    .params
                    .get(name)
                    .ok_or_else(|| format!("parameter `{name}` missing"))?,
            ),
            ExprKind::Member(base, member) => self.member(self.eval(base)?, *member)?,
            ExprKind::Call(func, args) => {
                let args: Vec<Value> = args
                    .iter()
                    .map(|a| self.eval(a))
                    .collect::<Result<_, _>>()?;
                self.call(*func, &args)?
            }
            ExprKind::List(items) => Value::List(
                items
                    .iter()
                    .map(|i| self.eval(i))
                    .collect::<Result<_, _>>()?,
            ),
            ExprKind::Literal(v) => param_value(v),
            ExprKind::Not(inner) => Value::Bool(!self.truth(inner)?),
            ExprKind::And(a, b) => Value::Bool(self.truth(a)? && self.truth(b)?),
            ExprKind::Or(a, b) => Value::Bool(self.truth(a)? || self.truth(b)?),
            ExprKind::Compare(op, a, b) => {
                Value::Bool(self.compare(*op, &self.eval(a)?, &self.eval(b)?)?)
            }
        })
    }

    pub fn truth(&self, e: &Expr) -> Result<bool, String> {
        match self.eval(e)? {
            Value::Bool(b) => Ok(b),
            other => Err(format!("expected a condition, got {other:?}")),
        }
    }

    fn binding(&self, b: Binding) -> EvalResult {
        let cx = self.cx;
        let first = &cx.step().matings[0];
        Ok(match b {
            Binding::Part => Value::Part(cx.group_value()),
            Binding::Own => Value::Mount(first.moving),
            Binding::Expected => Value::Mount(first.target),
            Binding::State => Value::State,
            Binding::Next => match self.next.or_else(|| cx.next_steps().first().copied()) {
                Some(s) => Value::Step(s),
                None => Value::Text("nothing".into()),
            },
            Binding::Extent => Value::Length(cx.extent),
            Binding::Sites => Value::List(cx.sites().into_iter().map(Value::Mount).collect()),
            Binding::Spares => Value::List(cx.spares().into_iter().map(Value::Part).collect()),
        })
    }

    fn member(&self, v: Value, member: Member) -> EvalResult {
        let m = self.cx.model;
        Ok(match (v, member) {
            (Value::Mount(at), Member::Part) => Value::Part(self.cx.instance_value(at.instance)),
            (Value::Step(s), Member::Part) => Value::Part(self.cx.step_group(s)),
            (Value::Step(s), Member::Own) => Value::Mount(m.steps[s].matings[0].moving),
            (Value::Step(s), Member::Expected) => Value::Mount(m.steps[s].matings[0].target),
            (Value::Mount(at), Member::Kind) => Value::Text(m.mount(at).kind.clone()),
            (Value::Part(p), Member::Kind) => Value::Text(
                p.instances
                    .first()
                    .map(|&i| m.part_of(i).type_name.clone())
                    .unwrap_or_default(),
            ),
            (v, Member::Name) => Value::Text(self.display(&v)),
            (Value::Text(t), _) => Value::Text(t),
            (v, member) => return Err(format!("{v:?} has no field {member:?}")),
        })
    }

    fn call(&self, func: Func, args: &[Value]) -> EvalResult {
        let cx = self.cx;
        Ok(match (func, args) {
            (Func::Compatible, [Value::Mount(a), Value::Mount(b)]) => Value::Bool(
                cx.model
                    .fits(&cx.model.mount(*a).kind, &cx.model.mount(*b).kind),
            ),
            (Func::Free, [Value::Mount(s)]) => Value::Bool(!cx.u().occupied.contains(s)),
            (Func::Distance, [Value::Mount(a), Value::Mount(b)]) => {
                let (pa, pb) = (cx.mount_position(*a), cx.mount_position(*b));
                Value::Length((pa - pb).norm())
            }
            (Func::Mirrored, [Value::Mount(m)]) => {
                Value::List(self.mirrored(*m).into_iter().map(Value::Mount).collect())
            }
            (Func::Similar, [Value::Part(p), Value::Part(q)]) => Value::Bool(self.similar(p, q)?),
            (func, args) => return Err(format!("bad call {func:?}({args:?})")),
        })
    }

    /// The free or occupied sites whose mirror image is within `tolerance`
    /// of `m`, across the planes through the state's centre and the
    /// assembly's declared symmetry planes.
    fn mirrored(&self, m: crate::model::MountAt) -> Vec<crate::model::MountAt> {
        let cx = self.cx;
        let sites = cx.site_index();
        let mut planes: Vec<Plane> = Plane::through_centre(&cx.bounds).to_vec();
        planes.extend(cx.model.symmetry_planes.iter().map(|p| Plane {
            axis: Axis::ALL[p.axis],
            coord: p.at,
        }));
        let tolerance = self.length_param("tolerance", 0.02);
        mirrored_sites(&sites.index, &cx.mount_position(m), &planes, tolerance)
            .into_iter()
            .map(|i| sites.sites[i])
            .filter(|&s| s != m)
            .collect()
    }

    fn similar(&self, p: &PartVal, q: &PartVal) -> Result<bool, String> {
        let ([a], [b]) = (p.instances.as_slice(), q.instances.as_slice()) else {
            // Groups are compared member by member by no rule of the method.
            return Ok(false);
        };
        let cx = self.cx;
        let (ma, mb) = (
            &cx.shapes.of(cx.model, *a).surface,
            &cx.shapes.of(cx.model, *b).surface,
        );
        let size = self.fraction_param("size", 0.30);
        let surface = self.fraction_param("surface", 0.05);
        // A poisoned lock means another edge's thread panicked, and the
        // build is failing anyway.
        cx.similarity
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .similar_surfaces(ma, mb, size, surface)
            .map_err(|e| e.to_string())
    }

    /// A length parameter: a fraction is of the state's extent.
    fn length_param(&self, name: &str, default_fraction: f64) -> f64 {
        match self.rule.params.get(name) {
            Some(ParamValue::Length(l)) => *l,
            Some(ParamValue::Fraction(f)) => f * self.cx.extent,
            _ => default_fraction * self.cx.extent,
        }
    }

    /// A fraction parameter; a length is taken relative to the extent.
    fn fraction_param(&self, name: &str, default: f64) -> f64 {
        match self.rule.params.get(name) {
            Some(ParamValue::Fraction(f)) => *f,
            Some(ParamValue::Length(l)) if self.cx.extent > 0.0 => l / self.cx.extent,
            _ => default,
        }
    }

    /// A value as the number comparisons use: a fraction is of the extent.
    pub fn number(&self, v: &Value) -> Option<f64> {
        match v {
            Value::Number(x) | Value::Length(x) | Value::Angle(x) => Some(*x),
            Value::Fraction(f) => Some(f * self.cx.extent),
            _ => None,
        }
    }

    fn compare(&self, op: CmpOp, a: &Value, b: &Value) -> Result<bool, String> {
        if let (Some(x), Some(y)) = (self.number(a), self.number(b)) {
            // Lengths and angles come out of float arithmetic: compare with
            // a tolerance far below any real difference.
            let eps = 1e-9;
            return Ok(match op {
                CmpOp::Eq => (x - y).abs() <= eps,
                CmpOp::Ne => (x - y).abs() > eps,
                CmpOp::Lt => x < y - eps,
                CmpOp::Le => x <= y + eps,
                CmpOp::Gt => x > y + eps,
                CmpOp::Ge => x >= y - eps,
            });
        }
        let equal = match (a, b) {
            (Value::Part(p), Value::Part(q)) => p.instances == q.instances,
            (x, y) => x == y,
        };
        match op {
            CmpOp::Eq => Ok(equal),
            CmpOp::Ne => Ok(!equal),
            _ => Err(format!("cannot order {a:?} and {b:?}")),
        }
    }

    /// How a value reads in a message.
    pub fn display(&self, v: &Value) -> String {
        let m = self.cx.model;
        match v {
            Value::Bool(b) => b.to_string(),
            Value::Number(x) => number(*x),
            Value::Length(x) => format!("{}mm", number(x * 1000.0)),
            Value::Fraction(f) => format!("{}%", number(f * 100.0)),
            Value::Angle(a) => format!("{}deg", number(a.to_degrees())),
            Value::Text(t) => t.clone(),
            Value::Part(p) => p.name.clone(),
            Value::Mount(at) => m.mount_name(*at),
            Value::Step(s) => m.steps[*s].id.clone(),
            Value::State => self.cx.state_name().to_string(),
            Value::List(items) => items
                .iter()
                .map(|i| self.display(i))
                .collect::<Vec<_>>()
                .join(", "),
        }
    }
}

fn param_value(v: &ParamValue) -> Value {
    match v {
        ParamValue::Length(x) => Value::Length(*x),
        ParamValue::Fraction(x) => Value::Fraction(*x),
        ParamValue::Angle(x) => Value::Angle(*x),
        ParamValue::Number(x) => Value::Number(*x),
        ParamValue::Text(t) | ParamValue::Name(t) => Value::Text(t.clone()),
        ParamValue::List(items) => Value::List(items.iter().map(param_value).collect()),
    }
}
