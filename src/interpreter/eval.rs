//! Evaluation of typed rule expressions for one correct edge.

use super::context::EdgeContext;
use super::value::{number, PartVal, Value};
use crate::geometry::{mirrored_sites, Axis, Placed, Plane};
use crate::model::{
    range_values, Binding, CmpOp, Expr, ExprKind, Func, Member, ParamValue, RangeError, RuleDef,
    Var, MAX_RANGE,
};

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

    /// The part `e` names, for the action `action`.
    pub fn part(&self, e: &Expr, action: &str) -> Result<PartVal, String> {
        match self.eval(e)? {
            Value::Part(p) => Ok(p),
            other => Err(format!("`{action}` needs a part, got {other:?}")),
        }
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
            Binding::Placed => Value::List(cx.placed().into_iter().map(Value::Part).collect()),
            Binding::Twins => Value::List(cx.twins().into_iter().map(Value::Part).collect()),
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
            (Func::Mirrored, [Value::Mount(m), tolerance]) => {
                let tolerance = self.length(tolerance)?;
                Value::List(
                    self.mirrored(*m, tolerance)
                        .into_iter()
                        .map(Value::Mount)
                        .collect(),
                )
            }
            (Func::Similar, [Value::Part(p), Value::Part(q), size, surface]) => {
                let (size, surface) = (self.fraction(size)?, self.fraction(surface)?);
                Value::Bool(self.similar(p, q, size, surface)?)
            }
            (Func::Fits, [Value::Part(p), Value::Mount(site)]) => {
                Value::Bool(match p.instances[..] {
                    [one] => cx.fitting_mount(one, *site).is_some(),
                    // A group goes on only by the step's own matings.
                    _ => false,
                })
            }
            (Func::Range, [from, to, step]) => self.range(from, to, step)?,
            (func, args) => return Err(format!("bad call {func:?}({args:?})")),
        })
    }

    /// The free or occupied sites whose position, mirrored across one of
    /// the planes through the state's centre or the assembly's declared
    /// symmetry planes, is within `tolerance` of `m`, and whose part is the
    /// mirror image of `m`'s across that plane (docs/language.md#functions).
    fn mirrored(&self, m: crate::model::MountAt, tolerance: f64) -> Vec<crate::model::MountAt> {
        let cx = self.cx;
        let sites = cx.site_index();
        let mut planes: Vec<Plane> = Plane::through_centre(&cx.bounds).to_vec();
        planes.extend(cx.model.symmetry_planes.iter().map(|p| Plane {
            axis: Axis::ALL[p.axis],
            coord: p.at,
        }));
        let mut out: Vec<usize> = planes
            .iter()
            .flat_map(|plane| {
                mirrored_sites(&sites.index, &cx.mount_position(m), &[*plane], tolerance)
                    .into_iter()
                    .filter(|&k| sites.sites[k] != m)
                    .filter(move |&k| self.parts_mirror(m, sites.sites[k], plane, tolerance))
            })
            .collect();
        out.sort_unstable();
        out.dedup();
        out.into_iter().map(|k| sites.sites[k]).collect()
    }

    /// Whether the part carrying `b` is the mirror image across `plane` of
    /// the part carrying `a` (or, one part carrying both, symmetric across
    /// it). A part the state does not place (`own`, before the step) is
    /// taken where the step puts it.
    fn parts_mirror(
        &self,
        a: crate::model::MountAt,
        b: crate::model::MountAt,
        plane: &Plane,
        tolerance: f64,
    ) -> bool {
        let cx = self.cx;
        let placed = |at: crate::model::MountAt| {
            let pose = cx.u().poses[at.instance].or(cx.v().poses[at.instance])?;
            Some(Placed {
                surface: &cx.shapes.of(cx.model, at.instance).surface,
                pose,
            })
        };
        match (placed(a), placed(b)) {
            (Some(pa), Some(pb)) => {
                let part = |at: crate::model::MountAt| cx.model.instances[at.instance].part;
                cx.mirrors
                    .mirror_images([part(a), part(b)], pa, pb, plane, tolerance)
            }
            // Nothing to compare with: the positions decide.
            _ => true,
        }
    }

    fn similar(&self, p: &PartVal, q: &PartVal, size: f64, surface: f64) -> Result<bool, String> {
        let ([a], [b]) = (p.instances.as_slice(), q.instances.as_slice()) else {
            // Groups are compared member by member by no rule of the method.
            return Ok(false);
        };
        let cx = self.cx;
        let (ma, mb) = (
            &cx.shapes.of(cx.model, *a).surface,
            &cx.shapes.of(cx.model, *b).surface,
        );
        // A poisoned lock means another edge's thread panicked, and the
        // build is failing anyway.
        cx.similarity
            .lock()
            .unwrap_or_else(|poisoned| poisoned.into_inner())
            .similar_surfaces(ma, mb, size, surface)
            .map_err(|e| e.to_string())
    }

    /// A length argument: a fraction is of the state's extent.
    fn length(&self, v: &Value) -> Result<f64, String> {
        match v {
            Value::Length(l) => Ok(*l),
            Value::Fraction(f) => Ok(f * self.cx.extent),
            other => Err(format!("expected a length, got {other:?}")),
        }
    }

    /// A fraction argument; a length is taken relative to the extent.
    fn fraction(&self, v: &Value) -> Result<f64, String> {
        match v {
            Value::Fraction(f) => Ok(*f),
            Value::Length(l) if self.cx.extent > 0.0 => Ok(l / self.cx.extent),
            Value::Length(_) => Ok(0.0),
            other => Err(format!("expected a fraction, got {other:?}")),
        }
    }

    /// `range(from, to, step)`: fractions stay fractions when all three
    /// are, and are lengths of the extent beside a length.
    fn range(&self, from: &Value, to: &Value, step: &Value) -> EvalResult {
        let all_fractions = [from, to, step]
            .iter()
            .all(|v| matches!(v, Value::Fraction(_)));
        let make: fn(f64) -> Value = match (from, all_fractions) {
            (_, true) => Value::Fraction,
            (Value::Angle(_), _) => Value::Angle,
            (Value::Number(_), _) => Value::Number,
            _ => Value::Length,
        };
        let raw = |v: &Value| match v {
            Value::Fraction(f) if all_fractions => Some(*f),
            v => self.number(v),
        };
        let (Some(a), Some(b), Some(c)) = (raw(from), raw(to), raw(step)) else {
            return Err(format!("`range` of {from:?}, {to:?}, {step:?}"));
        };
        match range_values(a, b, c) {
            Ok(values) => Ok(Value::List(values.into_iter().map(make).collect())),
            Err(RangeError::Step) => Err(format!(
                "`range`'s step is {}, and must be greater than zero",
                self.display(step)
            )),
            Err(RangeError::TooLong(n)) => Err(format!(
                "`range` from {} to {} in steps of {} has {n} elements; at most {MAX_RANGE} are allowed",
                self.display(from),
                self.display(to),
                self.display(step)
            )),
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
