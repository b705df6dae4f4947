//! The assembly and its items: parts, mounts, the start, steps and their
//! matings, and the `errors` block's rule uses and settings.

use super::converter::Convert;
use super::literals::plane_index;
use crate::source::Span;
use crate::syntax::ast::*;
use crate::syntax::parser::Rule;
use pest::iterators::{Pair, Pairs};

impl Convert {
    pub(super) fn assembly(&mut self, pair: Pair<Rule>) -> Assembly {
        let span = self.span(&pair);
        let mut inner = pair.into_inner();
        inner.next(); // kw_assembly
        let name = self.ident(inner.next().expect("grammar: assembly name"));
        let items = inner.map(|p| self.item(p)).collect();
        Assembly { name, items, span }
    }

    pub(super) fn item(&mut self, pair: Pair<Rule>) -> Item {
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
            Rule::errors => Item::Errors(self.errors(inner, span)),
            Rule::render => Item::Render(Render {
                items: inner.map(|p| self.render_item(p)).collect(),
                span,
            }),
            Rule::check => Item::Check(Check {
                items: inner.map(|p| self.check_item(p)).collect(),
                span,
            }),
            other => unreachable!("grammar: unexpected item {other:?}"),
        }
    }

    pub(super) fn part(&mut self, mut inner: Pairs<Rule>, span: Span) -> Part {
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
                    let mut strings = p.into_inner().filter(|q| q.as_rule() == Rule::string);
                    let path = self.string(strings.next().expect("grammar: mesh path"));
                    let node = strings.next().map(|n| self.string(n));
                    items.push(PartItem::Mesh(MeshSource { path, node }));
                }
                Rule::type_decl => {
                    let t = self.ident(p.into_inner().nth(1).expect("grammar: type name"));
                    items.push(PartItem::Type(t));
                }
                Rule::material => items.push(PartItem::Material(self.material(p, pspan))),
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

    fn material(&mut self, pair: Pair<Rule>, span: Span) -> Material {
        let fields = pair
            .into_inner()
            .skip(1) // kw_material
            .map(|field| {
                let kind = field.as_rule();
                let value = field.into_inner().nth(1).expect("grammar: material value");
                match kind {
                    Rule::m_colour => MaterialField::Colour(Spanned::new(
                        value.as_str().to_string(),
                        self.span(&value),
                    )),
                    Rule::m_roughness => MaterialField::Roughness(Spanned::new(
                        self.number(&value),
                        self.span(&value),
                    )),
                    Rule::m_texture => MaterialField::Texture(self.string(value)),
                    _ => MaterialField::NormalMap(self.string(value)),
                }
            })
            .collect();
        Material { fields, span }
    }

    pub(super) fn mount(&mut self, pair: Pair<Rule>) -> Mount {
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

    pub(super) fn start(&mut self, mut inner: Pairs<Rule>, span: Span) -> Start {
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

    pub(super) fn step(&mut self, mut inner: Pairs<Rule>, span: Span) -> Step {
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

    pub(super) fn mating(&mut self, pair: Pair<Rule>) -> Mating {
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

    fn errors(&mut self, inner: Pairs<Rule>, span: Span) -> Errors {
        let mut uses = Vec::new();
        let mut settings = Vec::new();
        for p in inner {
            let pspan = self.span(&p);
            let kind = p.as_rule();
            let mut line = p.into_inner().skip(1);
            match kind {
                Rule::errors_use => uses.extend(line.map(|u| self.rule_use(u))),
                Rule::e_depth => {
                    let q = self.qty(line.next().expect("grammar: depth"));
                    settings.push(ErrorsSetting::Depth(Spanned::new(q, pspan)));
                }
                Rule::e_indistinguishable => {
                    let q = self.qty(line.next().expect("grammar: indistinguishable"));
                    settings.push(ErrorsSetting::Indistinguishable(Spanned::new(q, pspan)));
                }
                _ => {
                    let q = self.qty(line.next().expect("grammar: collision"));
                    settings.push(ErrorsSetting::Collision(Spanned::new(q, pspan)));
                }
            }
        }
        Errors {
            uses,
            settings,
            span,
        }
    }

    pub(super) fn rule_use(&mut self, pair: Pair<Rule>) -> RuleUse {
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

    pub(super) fn param_set(&mut self, pair: Pair<Rule>) -> ParamSet {
        let span = self.span(&pair);
        let mut inner = pair.into_inner().filter(|p| p.as_rule() != Rule::kw_param);
        let name = self.ident(inner.next().expect("grammar: param name"));
        let value = self.value(inner.next().expect("grammar: param value"));
        ParamSet { name, value, span }
    }

    pub(super) fn value(&mut self, pair: Pair<Rule>) -> Value {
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
}
