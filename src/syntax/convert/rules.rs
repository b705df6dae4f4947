//! Rules: their parameters, `for` clauses, conditions and actions.

use super::converter::Convert;
use crate::syntax::ast::*;
use crate::syntax::parser::Rule;
use pest::iterators::Pair;

impl Convert {
    pub(super) fn rule(&mut self, pair: Pair<Rule>) -> crate::syntax::ast::Rule {
        let span = self.span(&pair);
        let mut inner = pair.into_inner();
        inner.next(); // kw_rule
        let name = self.ident(inner.next().expect("grammar: rule name"));
        let items = inner.map(|p| self.rule_item(p)).collect();
        crate::syntax::ast::Rule { name, items, span }
    }

    pub(super) fn rule_item(&mut self, pair: Pair<Rule>) -> RuleItem {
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
                let mut turned_about = None;
                let mut flipped = None;
                for p in inner {
                    match p.as_rule() {
                        Rule::place_turned => {
                            let mut parts = p.into_inner().skip(1);
                            turned = Some(self.expr(parts.next().expect("grammar: turned")));
                            turned_about = parts.nth(1).map(|a| self.axis(a));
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
                    turned_about,
                    flipped,
                    span,
                })
            }
            Rule::swap => {
                let what = self.expr(inner.next().expect("grammar: swap what"));
                inner.next(); // kw_with
                let with = self.expr(inner.next().expect("grammar: swap with"));
                RuleItem::Swap(Swap { what, with, span })
            }
            Rule::add => {
                let what = self.expr(inner.next().expect("grammar: add what"));
                inner.next(); // kw_on
                let on = self.expr(inner.next().expect("grammar: add on"));
                RuleItem::Add(Add { what, on, span })
            }
            Rule::omit => {
                let skip = inner.next().map(|p| match p.as_rule() {
                    Rule::omit_until => {
                        Skip::Until(self.ident(p.into_inner().nth(1).expect("grammar: until step")))
                    }
                    _ => Skip::Count(self.int(p.into_inner().next().expect("grammar: omit count"))),
                });
                RuleItem::Omit(Omit { skip, span })
            }
            Rule::early => RuleItem::Early(span),
            other => unreachable!("grammar: {other:?} is no rule item"),
        }
    }
}
