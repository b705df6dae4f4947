//! The abstract syntax tree. Every node carries the span it was parsed from,
//! so that every later diagnostic can point at the exact text.

use crate::source::Span;

#[derive(Debug, Clone, PartialEq)]
pub struct Spanned<T> {
    pub node: T,
    pub span: Span,
}

impl<T> Spanned<T> {
    pub fn new(node: T, span: Span) -> Self {
        Spanned { node, span }
    }
}

pub type Ident = Spanned<String>;

#[derive(Debug, Clone, PartialEq)]
pub struct File {
    pub uses: Vec<Use>,
    pub body: Body,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Body {
    Assembly(Assembly),
    Rules(Vec<Rule>),
}

#[derive(Debug, Clone, PartialEq)]
pub enum UseTarget {
    Std,
    Path(String),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Use {
    pub target: Spanned<UseTarget>,
    pub span: Span,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Unit {
    Mm,
    Cm,
    M,
    Deg,
    Rad,
    Percent,
    Px,
}

impl Unit {
    pub fn as_str(self) -> &'static str {
        match self {
            Unit::Mm => "mm",
            Unit::Cm => "cm",
            Unit::M => "m",
            Unit::Deg => "deg",
            Unit::Rad => "rad",
            Unit::Percent => "%",
            Unit::Px => "px",
        }
    }
}

/// A number as written, with its unit if any. Not yet normalised: the
/// assembly's `units` apply at resolve time.
#[derive(Debug, Clone, PartialEq)]
pub struct Quantity {
    pub value: f64,
    pub unit: Option<Spanned<Unit>>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Vec3 {
    pub xyz: [Quantity; 3],
    pub span: Span,
}

/// `+x`, `-z`, …: `axis` is 0, 1 or 2 and `sign` is +1 or -1.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Axis {
    pub sign: i8,
    pub axis: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Assembly {
    pub name: Ident,
    pub items: Vec<Item>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Item {
    Title(Spanned<String>),
    Units(Spanned<String>),
    Connector(Connector),
    Part(Part),
    Partition(Partition),
    Start(Start),
    Step(Step),
    Errors(Errors),
    Render(Render),
    Check(Check),
    Symmetry(Symmetry),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Connector {
    pub from: Ident,
    pub to: Ident,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Symmetry {
    /// 0, 1 or 2 for the plane `x = …`, `y = …`, `z = …`.
    pub axis: Spanned<usize>,
    pub at: Quantity,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Part {
    pub name: Ident,
    pub count: Option<Spanned<u64>>,
    pub items: Vec<PartItem>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum PartItem {
    Shape(Spanned<Shape>),
    Mesh(MeshSource),
    Type(Ident),
    Material(Material),
    Mount(Mount),
}

/// `mesh "PATH"`, or `mesh "PATH" node "NAME"` for one node of a glTF
/// scene.
#[derive(Debug, Clone, PartialEq)]
pub struct MeshSource {
    pub path: Spanned<String>,
    pub node: Option<Spanned<String>>,
}

/// `material { colour #8b5a2b roughness 0.6 … }`: how the renderers draw a
/// part; its values are checked when resolving.
#[derive(Debug, Clone, PartialEq)]
pub struct Material {
    pub fields: Vec<MaterialField>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum MaterialField {
    /// As written, `#` included.
    Colour(Spanned<String>),
    Roughness(Spanned<f64>),
    Texture(Spanned<String>),
    NormalMap(Spanned<String>),
}

#[derive(Debug, Clone, PartialEq)]
pub enum Shape {
    Box([Quantity; 3]),
    Cylinder { r: Quantity, h: Quantity },
    Sphere { r: Quantity },
}

#[derive(Debug, Clone, PartialEq)]
pub enum Facing {
    Axis(Spanned<Axis>),
    Vector(Vec3),
}

impl Facing {
    pub fn span(&self) -> Span {
        match self {
            Facing::Axis(a) => a.span,
            Facing::Vector(v) => v.span,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Mount {
    pub id: Ident,
    pub kind: Ident,
    pub at: Vec3,
    pub facing: Facing,
    pub roll: Option<Quantity>,
    pub span: Span,
}

/// `side` or `side[1]`.
#[derive(Debug, Clone, PartialEq)]
pub struct InstRef {
    pub name: Ident,
    pub index: Option<Spanned<u64>>,
    pub span: Span,
}

/// `side[0].p1`, or `partition.member.mount`: `path` holds every name after
/// the first, the last being the mount.
#[derive(Debug, Clone, PartialEq)]
pub struct MountRef {
    pub inst: InstRef,
    pub path: Vec<Ident>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Partition {
    pub name: Ident,
    pub members: Vec<InstRef>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Start {
    pub part: InstRef,
    pub at: Option<Vec3>,
    pub rotated: Option<(Quantity, Spanned<Axis>)>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Step {
    pub id: Ident,
    pub title: Option<Spanned<String>>,
    pub after: Vec<Ident>,
    pub matings: Vec<Mating>,
    pub labels: Vec<Spanned<Label>>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Label {
    Int(u64),
    Text(String),
}

#[derive(Debug, Clone, PartialEq)]
pub struct Mating {
    pub moving: MountRef,
    pub target: MountRef,
    pub turned: Option<Quantity>,
    pub occupies: Vec<MountRef>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Errors {
    pub uses: Vec<RuleUse>,
    pub settings: Vec<ErrorsSetting>,
    pub span: Span,
}

/// A setting line of an `errors` block: the thresholds of generation's
/// checks (docs/language.md#error-state-generation).
#[derive(Debug, Clone, PartialEq)]
pub enum ErrorsSetting {
    /// `depth 2`: how many errors a chain may hold.
    Depth(Spanned<Quantity>),
    /// `indistinguishable 1%`
    Indistinguishable(Spanned<Quantity>),
    /// `collision 1mm`
    Collision(Spanned<Quantity>),
}

#[derive(Debug, Clone, PartialEq)]
pub struct RuleUse {
    pub pack: Ident,
    pub rule: Ident,
    pub params: Vec<ParamSet>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct ParamSet {
    pub name: Ident,
    pub value: Value,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Value {
    Qty(Quantity),
    List(Vec<Value>, Span),
    Str(Spanned<String>),
    Ident(Ident),
}

impl Value {
    pub fn span(&self) -> Span {
        match self {
            Value::Qty(q) => q.span,
            Value::List(_, s) => *s,
            Value::Str(s) => s.span,
            Value::Ident(i) => i.span,
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Render {
    pub items: Vec<RenderItem>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum RenderItem {
    Camera(Spanned<Camera>),
    Image(Spanned<(u64, u64)>),
    Samples(Spanned<u64>),
    Split(Spanned<Vec<(Quantity, Ident)>>),
    Backgrounds(Spanned<String>),
    MinVisible(Quantity),
    Seed(Spanned<u64>),
}

/// `check { … }`: the thresholds of the geometry lints.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    pub items: Vec<CheckItem>,
    pub span: Span,
}

/// Each spanned over its whole line.
#[derive(Debug, Clone, PartialEq)]
pub enum CheckItem {
    /// `surface 0.5mm or 1%`: one or two quantities, a length and a share.
    Surface(Spanned<Vec<Quantity>>),
    /// `sizes 1mm to 10m`
    Sizes(Spanned<(Quantity, Quantity)>),
    /// `interpenetration 1mm`
    Interpenetration(Spanned<Quantity>),
}

#[derive(Debug, Clone, PartialEq)]
pub enum Camera {
    Preset(Ident),
    Intrinsics {
        params: Vec<(Ident, Spanned<f64>)>,
        size: Option<Spanned<(u64, u64)>>,
    },
}

#[derive(Debug, Clone, PartialEq)]
pub struct Rule {
    pub name: Ident,
    pub items: Vec<RuleItem>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum RuleItem {
    Category(Ident),
    Param(ParamSet),
    Message(Spanned<String>),
    Repair(Spanned<String>),
    AllowOverlap(Span),
    For(ForClause),
    Place(Place),
    Swap(Swap),
    Add(Add),
    Omit(Omit),
    Early(Span),
}

#[derive(Debug, Clone, PartialEq)]
pub struct ForClause {
    pub var: Ident,
    pub source: Expr,
    pub filter: Option<Expr>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Place {
    pub what: Expr,
    pub on: Expr,
    pub turned: Option<Expr>,
    /// `turned … about AXIS`: an axis of the site's mount frame; without
    /// it the turn is about the facing axis (+z).
    pub turned_about: Option<Spanned<Axis>>,
    pub flipped: Option<Spanned<Axis>>,
    pub span: Span,
}

/// `swap WHAT with OTHER`.
#[derive(Debug, Clone, PartialEq)]
pub struct Swap {
    pub what: Expr,
    pub with: Expr,
    pub span: Span,
}

/// `add WHAT on SITE`.
#[derive(Debug, Clone, PartialEq)]
pub struct Add {
    pub what: Expr,
    pub on: Expr,
    pub span: Span,
}

/// `omit`, `omit N` or `omit until STEP`.
#[derive(Debug, Clone, PartialEq)]
pub struct Omit {
    pub skip: Option<Skip>,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum Skip {
    Count(Spanned<u64>),
    Until(Ident),
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BinOp {
    Or,
    And,
    Eq,
    Ne,
    Lt,
    Le,
    Gt,
    Ge,
}

impl BinOp {
    pub fn as_str(self) -> &'static str {
        match self {
            BinOp::Or => "or",
            BinOp::And => "and",
            BinOp::Eq => "==",
            BinOp::Ne => "!=",
            BinOp::Lt => "<",
            BinOp::Le => "<=",
            BinOp::Gt => ">",
            BinOp::Ge => ">=",
        }
    }
}

#[derive(Debug, Clone, PartialEq)]
pub struct Expr {
    pub kind: ExprKind,
    pub span: Span,
}

#[derive(Debug, Clone, PartialEq)]
pub enum ExprKind {
    Not(Box<Expr>),
    Binary(BinOp, Box<Expr>, Box<Expr>),
    Call(Ident, Vec<Arg>),
    List(Vec<Expr>),
    Qty(Quantity),
    Str(String),
    /// `name` or `name.member`.
    Path(Vec<Ident>),
}

/// A call's argument: positional, or named (`size: 20%`).
#[derive(Debug, Clone, PartialEq)]
pub struct Arg {
    pub name: Option<Ident>,
    pub value: Expr,
}
