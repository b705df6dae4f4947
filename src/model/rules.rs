//! Resolved rules: the interpreter's input. Expressions are typed and every
//! name is bound, so evaluation cannot meet an unknown name.

use crate::source::Span;
use std::collections::BTreeMap;

#[derive(Debug, Clone)]
pub struct RuleDef {
    /// The pack the rule comes from (`std`, or a file stem).
    pub pack: String,
    pub name: String,
    pub category: String,
    pub params: BTreeMap<String, ParamValue>,
    pub message: Template,
    pub repair: Template,
    pub allow_overlap: bool,
    pub fors: Vec<ForDef>,
    pub action: Action,
    pub span: Span,
}

impl RuleDef {
    /// `std.wrong_location`.
    pub fn qualified(&self) -> String {
        format!("{}.{}", self.pack, self.name)
    }
}

/// A parameter value, normalised: lengths in metres, angles in radians,
/// fractions as 0..1.
#[derive(Debug, Clone, PartialEq)]
pub enum ParamValue {
    Length(f64),
    Fraction(f64),
    Angle(f64),
    Number(f64),
    Text(String),
    Name(String),
    List(Vec<ParamValue>),
}

impl ParamValue {
    pub fn ty(&self) -> Type {
        match self {
            ParamValue::Length(_) => Type::Length,
            ParamValue::Fraction(_) => Type::Fraction,
            ParamValue::Angle(_) => Type::Angle,
            ParamValue::Number(_) => Type::Number,
            ParamValue::Text(_) | ParamValue::Name(_) => Type::Text,
            ParamValue::List(items) => {
                Type::List(Box::new(items.first().map(|v| v.ty()).unwrap_or(Type::Any)))
            }
        }
    }
}

#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Type {
    Bool,
    Number,
    Length,
    Angle,
    Fraction,
    Text,
    Part,
    Mount,
    Step,
    State,
    List(Box<Type>),
    /// The element type of an empty list.
    Any,
}

impl Type {
    pub fn describe(&self) -> String {
        match self {
            Type::Bool => "a condition".into(),
            Type::Number => "a number".into(),
            Type::Length => "a length".into(),
            Type::Angle => "an angle".into(),
            Type::Fraction => "a fraction (%)".into(),
            Type::Text => "text".into(),
            Type::Part => "a part".into(),
            Type::Mount => "a mount".into(),
            Type::Step => "a step".into(),
            Type::State => "a state".into(),
            Type::List(t) => format!("a list of {}", t.describe_plural()),
            Type::Any => "anything".into(),
        }
    }

    fn describe_plural(&self) -> String {
        match self {
            Type::Any => "values".into(),
            Type::List(_) => "lists".into(),
            other => {
                let one = other.describe();
                let word = one
                    .split_once(' ')
                    .map(|(_, w)| w.to_string())
                    .unwrap_or(one);
                format!("{word}s")
            }
        }
    }

    /// Lengths and fractions compare with each other: a fraction is of the
    /// state's extent.
    pub fn is_length_like(&self) -> bool {
        matches!(self, Type::Length | Type::Fraction)
    }

    pub fn compatible(&self, other: &Type) -> bool {
        match (self, other) {
            (Type::Any, _) | (_, Type::Any) => true,
            (a, b) if a.is_length_like() && b.is_length_like() => true,
            (Type::List(a), Type::List(b)) => a.compatible(b),
            (a, b) => a == b,
        }
    }
}

/// The names a rule sees for each correct edge (docs/language.md#names-in-a-rule).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Binding {
    Part,
    Own,
    Expected,
    State,
    Next,
    Extent,
    Sites,
    Spares,
    Placed,
    Twins,
}

impl Binding {
    pub const ALL: [(Binding, &'static str); 10] = [
        (Binding::Part, "part"),
        (Binding::Own, "own"),
        (Binding::Expected, "expected"),
        (Binding::State, "state"),
        (Binding::Next, "next"),
        (Binding::Extent, "extent"),
        (Binding::Sites, "sites"),
        (Binding::Spares, "spares"),
        (Binding::Placed, "placed"),
        (Binding::Twins, "twins"),
    ];

    pub fn ty(self) -> Type {
        match self {
            Binding::Part => Type::Part,
            Binding::Own | Binding::Expected => Type::Mount,
            Binding::State => Type::State,
            Binding::Next => Type::Step,
            Binding::Extent => Type::Length,
            Binding::Sites => Type::List(Box::new(Type::Mount)),
            Binding::Spares | Binding::Placed | Binding::Twins => Type::List(Box::new(Type::Part)),
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Func {
    Mirrored,
    Compatible,
    Free,
    Distance,
    Similar,
    Fits,
    Range,
}

/// A named argument of a function (`size: 20%`): optional, a fraction of
/// the state's extent or a length, with its default fraction.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NamedArg {
    pub name: &'static str,
    pub default: f64,
}

const SIMILAR_ARGS: &[NamedArg] = &[
    NamedArg {
        name: "size",
        default: 0.30,
    },
    NamedArg {
        name: "surface",
        default: 0.05,
    },
];

const MIRRORED_ARGS: &[NamedArg] = &[NamedArg {
    name: "tolerance",
    default: 0.02,
}];

impl Func {
    pub const ALL: [(Func, &'static str); 7] = [
        (Func::Mirrored, "mirrored"),
        (Func::Compatible, "compatible"),
        (Func::Free, "free"),
        (Func::Distance, "distance"),
        (Func::Similar, "similar"),
        (Func::Fits, "fits"),
        (Func::Range, "range"),
    ];

    /// The positional parameters and the result. `range` is generic (its
    /// three arguments share a type), so its entry is checked on its own
    /// by the resolver.
    pub fn signature(self) -> (Vec<Type>, Type) {
        match self {
            Func::Mirrored => (vec![Type::Mount], Type::List(Box::new(Type::Mount))),
            Func::Compatible => (vec![Type::Mount, Type::Mount], Type::Bool),
            Func::Free => (vec![Type::Mount], Type::Bool),
            Func::Distance => (vec![Type::Mount, Type::Mount], Type::Length),
            Func::Similar => (vec![Type::Part, Type::Part], Type::Bool),
            Func::Fits => (vec![Type::Part, Type::Mount], Type::Bool),
            Func::Range => (vec![Type::Any; 3], Type::List(Box::new(Type::Any))),
        }
    }

    /// The named arguments, in the order they follow the positional ones
    /// in a resolved call (an omitted one is its default there).
    pub fn named(self) -> &'static [NamedArg] {
        match self {
            Func::Similar => SIMILAR_ARGS,
            Func::Mirrored => MIRRORED_ARGS,
            _ => &[],
        }
    }
}

/// Fields reachable with `a.b`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Member {
    /// Mount → the part it is on; step → the part it adds.
    Part,
    /// Step → its own mount.
    Own,
    /// Step → its target mount.
    Expected,
    /// Part or mount → its type or kind, as text.
    Kind,
    /// Anything → its name, as text.
    Name,
}

impl Member {
    pub fn lookup(on: &Type, name: &str) -> Option<(Member, Type)> {
        match (on, name) {
            (Type::Mount | Type::Step, "part") => Some((Member::Part, Type::Part)),
            (Type::Step, "own") => Some((Member::Own, Type::Mount)),
            (Type::Step, "expected") => Some((Member::Expected, Type::Mount)),
            (Type::Mount, "kind") | (Type::Part, "type") => Some((Member::Kind, Type::Text)),
            (Type::Mount | Type::Part | Type::Step, "name") => Some((Member::Name, Type::Text)),
            _ => None,
        }
    }

    pub fn names_for(on: &Type) -> &'static [&'static str] {
        match on {
            Type::Mount => &["part", "kind", "name"],
            Type::Step => &["part", "own", "expected", "name"],
            Type::Part => &["type", "name"],
            _ => &[],
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub enum Var {
    Binding(Binding),
    /// The n-th `for` variable of the rule.
    For(usize),
    Param(String),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CmpOp {
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
}

#[derive(Debug, Clone, PartialEq)]
pub enum ExprKind {
    Var(Var),
    Member(Box<Expr>, Member),
    /// The positional arguments, then every named one of
    /// [`Func::named`] in its order, defaults filled in.
    Call(Func, Vec<Expr>),
    List(Vec<Expr>),
    Literal(ParamValue),
    Not(Box<Expr>),
    And(Box<Expr>, Box<Expr>),
    Or(Box<Expr>, Box<Expr>),
    Compare(CmpOp, Box<Expr>, Box<Expr>),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub ty: Type,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ForDef {
    pub var: String,
    pub source: Expr,
    pub filter: Option<Expr>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Action {
    Place {
        what: Expr,
        on: Expr,
        turned: Option<Expr>,
        /// The axis of the site's mount frame `turned` is about, with its
        /// sign; +z (the facing axis) when not given.
        turned_about: (i8, usize),
        /// Axis index 0..2 with its sign, of the part's own frame.
        flipped: Option<(i8, usize)>,
    },
    /// `swap what with other`: `what` goes where the placed `other` sits,
    /// `other` goes on `expected`.
    Swap {
        what: Expr,
        with: Expr,
    },
    /// `add what on site`: the step done, and `what` placed on `site` too.
    Add {
        what: Expr,
        on: Expr,
    },
    Omit(Skip),
    /// `early`: a step that waits for this one done in its place.
    Early,
}

/// How far an `omit` skips.
#[derive(Debug, Clone, PartialEq)]
pub enum Skip {
    /// `omit` (1) or `omit N`: this many steps, the first being the edge's.
    Count(usize),
    /// `omit until STEP`: every step before `step`, which is done. The name
    /// is checked against the assembly's steps when a rule is selected.
    Until { step: String, span: Span },
}

/// A `message`/`repair` text with `{name}` holes.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Template {
    pub pieces: Vec<Piece>,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Piece {
    Text(String),
    Hole(Expr),
}
