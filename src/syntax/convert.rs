//! pest parse tree → AST. The grammar guarantees the shape of each pair, so
//! the accessors below only fail on a grammar/convert mismatch, which the
//! test suite exercises on every construct.

use super::ast::*;
use super::errors::syntax_diagnostic;
use super::parser::{AsmParser, Rule};
use crate::diagnostics::{codes, Diagnostic};
use crate::source::{FileId, Span};
use pest::iterators::{Pair, Pairs};
use pest::pratt_parser::{Assoc, Op, PrattParser};
use pest::Parser;
use std::sync::OnceLock;

/// Deeper bracket nesting than this is refused before pest sees it: pest
/// and the converter recurse, and no real file nests this deep.
pub const MAX_NESTING: usize = 64;

/// Operators and operands in one expression: expressions are converted and
/// evaluated recursively, so chains like `not not … x` are bounded too.
const MAX_EXPR_TERMS: usize = 512;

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

struct Convert {
    file: FileId,
    diagnostics: Vec<Diagnostic>,
}

impl Convert {
    /// The pair's span without the whitespace pest skipped at its end
    /// (a rule ending in an optional part takes the blanks before it).
    fn span(&self, pair: &Pair<Rule>) -> Span {
        let s = pair.as_span();
        let trimmed = s
            .as_str()
            .trim_end_matches([' ', '\t', '\r', '\n', '\u{FEFF}']);
        Span::new(self.file, s.start(), s.start() + trimmed.len())
    }

    fn ident(&self, pair: Pair<Rule>) -> Ident {
        Spanned::new(pair.as_str().to_string(), self.span(&pair))
    }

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

    fn use_line(&mut self, pair: Pair<Rule>) -> Use {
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

    fn string(&mut self, pair: Pair<Rule>) -> Spanned<String> {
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

    fn number(&mut self, pair: &Pair<Rule>) -> f64 {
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

    fn int(&mut self, pair: Pair<Rule>) -> Spanned<u64> {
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

    fn qty(&mut self, pair: Pair<Rule>) -> Quantity {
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

    fn vec3(&mut self, pair: Pair<Rule>) -> Vec3 {
        let span = self.span(&pair);
        let mut inner = pair.into_inner();
        let mut next = || self.qty(inner.next().expect("grammar: vec3 component"));
        let xyz = [next(), next(), next()];
        Vec3 { xyz, span }
    }

    fn axis(&self, pair: Pair<Rule>) -> Spanned<Axis> {
        let text = pair.as_str();
        let sign = if text.starts_with('-') { -1 } else { 1 };
        let axis = plane_index(&text[1..]);
        Spanned::new(Axis { sign, axis }, self.span(&pair))
    }

    fn inst(&mut self, pair: Pair<Rule>) -> InstRef {
        let span = self.span(&pair);
        let mut inner = pair.into_inner();
        let name = self.ident(inner.next().expect("grammar: inst name"));
        let index = inner.next().map(|p| self.int(p));
        InstRef { name, index, span }
    }

    fn mref(&mut self, pair: Pair<Rule>) -> MountRef {
        let span = self.span(&pair);
        let mut inner = pair.into_inner();
        let inst = self.inst(inner.next().expect("grammar: mref inst"));
        let path = inner.map(|p| self.ident(p)).collect();
        MountRef { inst, path, span }
    }

    fn assembly(&mut self, pair: Pair<Rule>) -> Assembly {
        let span = self.span(&pair);
        let mut inner = pair.into_inner();
        inner.next(); // kw_assembly
        let name = self.ident(inner.next().expect("grammar: assembly name"));
        let items = inner.map(|p| self.item(p)).collect();
        Assembly { name, items, span }
    }

    fn item(&mut self, pair: Pair<Rule>) -> Item {
        let span = self.span(&pair);
        let kind = pair.as_rule();
        let mut inner = pair.into_inner();
        inner.next(); // the keyword
        match kind {
            Rule::title => Item::Title(self.string(inner.next().expect("grammar: title"))),
            Rule::units => Item::Units(self.ident(inner.next().expect("grammar: units"))),
            Rule::connector => {
                let from = self.ident(inner.next().expect("grammar: connector from"));
                inner.next(); // kw_fits
                let to = self.ident(inner.next().expect("grammar: connector to"));
                Item::Connector(Connector { from, to, span })
            }
            Rule::symmetry => {
                inner.next(); // kw_plane
                let ax = inner.next().expect("grammar: symmetry axis");
                let axis = Spanned::new(plane_index(ax.as_str()), self.span(&ax));
                let at = self.qty(inner.next().expect("grammar: symmetry at"));
                Item::Symmetry(Symmetry { axis, at, span })
            }
            Rule::part => Item::Part(self.part(inner, span)),
            Rule::partition => {
                let name = self.ident(inner.next().expect("grammar: partition name"));
                let members = inner.map(|p| self.inst(p)).collect();
                Item::Partition(Partition {
                    name,
                    members,
                    span,
                })
            }
            Rule::start => Item::Start(self.start(inner, span)),
            Rule::step => Item::Step(self.step(inner, span)),
            Rule::errors => Item::Errors(Errors {
                uses: inner
                    .flat_map(|u| u.into_inner().skip(1))
                    .map(|p| self.rule_use(p))
                    .collect(),
                span,
            }),
            Rule::render => Item::Render(Render {
                items: inner.map(|p| self.render_item(p)).collect(),
                span,
            }),
            other => unreachable!("grammar: unexpected item {other:?}"),
        }
    }

    fn part(&mut self, mut inner: Pairs<Rule>, span: Span) -> Part {
        let name = self.ident(inner.next().expect("grammar: part name"));
        let mut count = None;
        let mut items = Vec::new();
        for p in inner {
            let pspan = self.span(&p);
            match p.as_rule() {
                Rule::count => {
                    count = Some(self.int(p.into_inner().next().expect("grammar: count")))
                }
                Rule::shape => {
                    let shape = p.into_inner().nth(1).expect("grammar: shape");
                    let mut q: Vec<Quantity> = shape
                        .clone()
                        .into_inner()
                        .filter(|x| x.as_rule() == Rule::qty)
                        .map(|x| self.qty(x))
                        .collect();
                    let node = match shape.as_rule() {
                        Rule::box_shape => {
                            let z = q.pop().expect("grammar: box z");
                            let y = q.pop().expect("grammar: box y");
                            let x = q.pop().expect("grammar: box x");
                            Shape::Box([x, y, z])
                        }
                        Rule::cylinder_shape => {
                            let h = q.pop().expect("grammar: cylinder h");
                            let r = q.pop().expect("grammar: cylinder r");
                            Shape::Cylinder { r, h }
                        }
                        _ => Shape::Sphere {
                            r: q.pop().expect("grammar: sphere r"),
                        },
                    };
                    items.push(PartItem::Shape(Spanned::new(node, pspan)));
                }
                Rule::mesh => {
                    let s = self.string(p.into_inner().nth(1).expect("grammar: mesh path"));
                    items.push(PartItem::Mesh(s));
                }
                Rule::type_decl => {
                    let t = self.ident(p.into_inner().nth(1).expect("grammar: type name"));
                    items.push(PartItem::Type(t));
                }
                Rule::mount => items.push(PartItem::Mount(self.mount(p))),
                _ => {}
            }
        }
        Part {
            name,
            count,
            items,
            span,
        }
    }

    fn mount(&mut self, pair: Pair<Rule>) -> Mount {
        let span = self.span(&pair);
        let mut inner = pair.into_inner();
        inner.next(); // kw_mount
        let id = self.ident(inner.next().expect("grammar: mount id"));
        let kind = self.ident(inner.next().expect("grammar: mount kind"));
        inner.next(); // kw_at
        let at = self.vec3(inner.next().expect("grammar: mount at"));
        inner.next(); // kw_facing
        let f = inner.next().expect("grammar: facing");
        let facing = match f.as_rule() {
            Rule::axis => Facing::Axis(self.axis(f)),
            _ => Facing::Vector(self.vec3(f)),
        };
        let roll = inner.nth(1).map(|q| self.qty(q));
        Mount {
            id,
            kind,
            at,
            facing,
            roll,
            span,
        }
    }

    fn start(&mut self, mut inner: Pairs<Rule>, span: Span) -> Start {
        let part = self.inst(inner.next().expect("grammar: start part"));
        let mut at = None;
        let mut rotated = None;
        for p in inner {
            match p.as_rule() {
                Rule::vec3 => at = Some(self.vec3(p)),
                Rule::start_rot => {
                    let mut r = p.into_inner();
                    r.next(); // kw_rotated
                    let angle = self.qty(r.next().expect("grammar: rotation angle"));
                    r.next(); // kw_about
                    let axis = self.axis(r.next().expect("grammar: rotation axis"));
                    rotated = Some((angle, axis));
                }
                _ => {}
            }
        }
        Start {
            part,
            at,
            rotated,
            span,
        }
    }

    fn step(&mut self, mut inner: Pairs<Rule>, span: Span) -> Step {
        let id = self.ident(inner.next().expect("grammar: step id"));
        let mut step = Step {
            id,
            title: None,
            after: Vec::new(),
            matings: Vec::new(),
            labels: Vec::new(),
            span,
        };
        for p in inner {
            match p.as_rule() {
                Rule::string => step.title = Some(self.string(p)),
                Rule::after => {
                    step.after = p.into_inner().skip(1).map(|i| self.ident(i)).collect();
                }
                Rule::mating => step.matings.push(self.mating(p)),
                Rule::label => {
                    let lspan = self.span(&p);
                    let v = p.into_inner().nth(1).expect("grammar: label value");
                    let node = match v.as_rule() {
                        Rule::int => Label::Int(self.int(v).node),
                        _ => Label::Text(self.string(v).node),
                    };
                    step.labels.push(Spanned::new(node, lspan));
                }
                _ => {}
            }
        }
        step
    }

    fn mating(&mut self, pair: Pair<Rule>) -> Mating {
        let span = self.span(&pair);
        let mut inner = pair.into_inner();
        inner.next(); // kw_mount
        let moving = self.mref(inner.next().expect("grammar: moving mount"));
        inner.next(); // kw_on
        let target = self.mref(inner.next().expect("grammar: target mount"));
        let mut turned = None;
        let mut occupies = Vec::new();
        for p in inner {
            match p.as_rule() {
                Rule::turned => {
                    turned = Some(self.qty(p.into_inner().nth(1).expect("grammar: turned")))
                }
                Rule::occupies => occupies = p.into_inner().skip(1).map(|m| self.mref(m)).collect(),
                _ => {}
            }
        }
        Mating {
            moving,
            target,
            turned,
            occupies,
            span,
        }
    }

    fn rule_use(&mut self, pair: Pair<Rule>) -> RuleUse {
        let span = self.span(&pair);
        let mut inner = pair.into_inner();
        let pack = self.ident(inner.next().expect("grammar: pack name"));
        let rule = self.ident(inner.next().expect("grammar: rule name"));
        let params = inner
            .filter(|p| p.as_rule() == Rule::param_set)
            .map(|p| self.param_set(p))
            .collect();
        RuleUse {
            pack,
            rule,
            params,
            span,
        }
    }

    fn param_set(&mut self, pair: Pair<Rule>) -> ParamSet {
        let span = self.span(&pair);
        let mut inner = pair.into_inner().filter(|p| p.as_rule() != Rule::kw_param);
        let name = self.ident(inner.next().expect("grammar: param name"));
        let value = self.value(inner.next().expect("grammar: param value"));
        ParamSet { name, value, span }
    }

    fn value(&mut self, pair: Pair<Rule>) -> Value {
        let inner = pair.into_inner().next().expect("grammar: value");
        match inner.as_rule() {
            Rule::value_list => {
                let span = self.span(&inner);
                Value::List(inner.into_inner().map(|v| self.value(v)).collect(), span)
            }
            Rule::qty => Value::Qty(self.qty(inner)),
            Rule::string => Value::Str(self.string(inner)),
            _ => Value::Ident(self.ident(inner)),
        }
    }

    fn render_item(&mut self, pair: Pair<Rule>) -> RenderItem {
        let span = self.span(&pair);
        let kind = pair.as_rule();
        let mut inner = pair.into_inner();
        inner.next(); // keyword
        let size = |cx: &mut Self, inner: &mut Pairs<Rule>| {
            let w = cx.int(inner.next().expect("grammar: width")).node;
            inner.next(); // kw_x
            let h = cx.int(inner.next().expect("grammar: height")).node;
            (w, h)
        };
        match kind {
            Rule::r_camera => {
                let c = inner.next().expect("grammar: camera");
                let node = match c.as_rule() {
                    Rule::camera_block => {
                        let mut params = Vec::new();
                        let mut csize = None;
                        for p in c.into_inner() {
                            let pspan = self.span(&p);
                            if p.as_rule() == Rule::cam_size {
                                let mut s = p.into_inner();
                                s.next(); // kw_size
                                csize = Some(Spanned::new(size(self, &mut s), pspan));
                            } else {
                                let mut kv = p.into_inner();
                                let key = self.ident(kv.next().expect("grammar: cam key"));
                                let num = kv.next().expect("grammar: cam value");
                                let value = Spanned::new(self.number(&num), self.span(&num));
                                params.push((key, value));
                            }
                        }
                        Camera::Intrinsics {
                            params,
                            size: csize,
                        }
                    }
                    _ => Camera::Preset(self.ident(c)),
                };
                RenderItem::Camera(Spanned::new(node, span))
            }
            Rule::r_image => RenderItem::Image(Spanned::new(size(self, &mut inner), span)),
            Rule::r_samples => {
                RenderItem::Samples(self.int(inner.next().expect("grammar: samples")))
            }
            Rule::r_split => {
                let parts = inner
                    .map(|p| {
                        let mut sp = p.into_inner();
                        let q = self.qty(sp.next().expect("grammar: split share"));
                        let name = self.ident(sp.next().expect("grammar: split name"));
                        (q, name)
                    })
                    .collect();
                RenderItem::Split(Spanned::new(parts, span))
            }
            Rule::r_backgrounds => {
                RenderItem::Backgrounds(self.string(inner.next().expect("grammar: backgrounds")))
            }
            Rule::r_min_visible => {
                RenderItem::MinVisible(self.qty(inner.next().expect("grammar: min_visible")))
            }
            _ => RenderItem::Seed(self.int(inner.next().expect("grammar: seed"))),
        }
    }

    fn rule(&mut self, pair: Pair<Rule>) -> super::ast::Rule {
        let span = self.span(&pair);
        let mut inner = pair.into_inner();
        inner.next(); // kw_rule
        let name = self.ident(inner.next().expect("grammar: rule name"));
        let items = inner.map(|p| self.rule_item(p)).collect();
        super::ast::Rule { name, items, span }
    }

    fn rule_item(&mut self, pair: Pair<Rule>) -> RuleItem {
        let span = self.span(&pair);
        let kind = pair.as_rule();
        if kind == Rule::param {
            return RuleItem::Param(self.param_set(pair));
        }
        let mut inner = pair.into_inner();
        inner.next(); // keyword
        match kind {
            Rule::category => {
                RuleItem::Category(self.ident(inner.next().expect("grammar: category")))
            }
            Rule::message => {
                RuleItem::Message(self.string(inner.next().expect("grammar: message")))
            }
            Rule::repair => RuleItem::Repair(self.string(inner.next().expect("grammar: repair"))),
            Rule::allow_overlap => RuleItem::AllowOverlap(span),
            Rule::for_clause => {
                let var = self.ident(inner.next().expect("grammar: for var"));
                inner.next(); // kw_in
                let source = self.expr(inner.next().expect("grammar: for source"));
                let filter = inner.nth(1).map(|e| self.expr(e));
                RuleItem::For(ForClause {
                    var,
                    source,
                    filter,
                    span,
                })
            }
            Rule::place => {
                let what = self.expr(inner.next().expect("grammar: place what"));
                inner.next(); // kw_on
                let on = self.expr(inner.next().expect("grammar: place on"));
                let mut turned = None;
                let mut flipped = None;
                for p in inner {
                    match p.as_rule() {
                        Rule::place_turned => {
                            turned =
                                Some(self.expr(p.into_inner().nth(1).expect("grammar: turned")))
                        }
                        _ => {
                            flipped =
                                Some(self.axis(p.into_inner().nth(2).expect("grammar: flip axis")))
                        }
                    }
                }
                RuleItem::Place(Place {
                    what,
                    on,
                    turned,
                    flipped,
                    span,
                })
            }
            _ => RuleItem::Omit(span),
        }
    }

    fn expr(&mut self, pair: Pair<Rule>) -> Expr {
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

    fn primary(&mut self, pair: Pair<Rule>) -> Expr {
        let span = self.span(&pair);
        let kind = match pair.as_rule() {
            Rule::expr => return self.expr(pair),
            Rule::call => {
                let mut inner = pair.into_inner();
                let name = self.ident(inner.next().expect("grammar: call name"));
                ExprKind::Call(name, inner.map(|e| self.expr(e)).collect())
            }
            Rule::list => ExprKind::List(pair.into_inner().map(|e| self.expr(e)).collect()),
            Rule::qty => ExprKind::Qty(self.qty(pair)),
            Rule::string => ExprKind::Str(self.string(pair).node),
            _ => ExprKind::Path(pair.into_inner().map(|i| self.ident(i)).collect()),
        };
        Expr { kind, span }
    }
}

fn plane_index(text: &str) -> usize {
    match text {
        "x" => 0,
        "y" => 1,
        _ => 2,
    }
}
