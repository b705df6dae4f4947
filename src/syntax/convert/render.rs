//! The `render` and `check` blocks.

use super::converter::Convert;
use crate::syntax::ast::*;
use crate::syntax::parser::Rule;
use pest::iterators::{Pair, Pairs};

impl Convert {
    pub(super) fn render_item(&mut self, pair: Pair<Rule>) -> RenderItem {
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
}

impl Convert {
    pub(super) fn check_item(&mut self, pair: Pair<Rule>) -> CheckItem {
        let span = self.span(&pair);
        let kind = pair.as_rule();
        // The keywords (`surface`, `or`, `to`) aside, only quantities.
        let mut q: Vec<Quantity> = pair
            .into_inner()
            .filter(|p| p.as_rule() == Rule::qty)
            .map(|p| self.qty(p))
            .collect();
        match kind {
            Rule::c_surface => CheckItem::Surface(Spanned::new(q, span)),
            Rule::c_sizes => {
                let to = q.pop().expect("grammar: sizes to");
                let from = q.pop().expect("grammar: sizes from");
                CheckItem::Sizes(Spanned::new((from, to), span))
            }
            _ => CheckItem::Interpenetration(Spanned::new(
                q.pop().expect("grammar: interpenetration"),
                span,
            )),
        }
    }
}
