//! A connector declared target first: `connector hole fits peg` where
//! every step that mates the two kinds puts a `peg` into a `hole`. Each of
//! those steps is already `asm::kinds-do-not-fit`; this says once, at the
//! connector, that the line itself is the mistake.

use crate::diagnostics::{codes, Diagnostic, Diagnostics};
use crate::model::Model;
use crate::source::Span;
use std::collections::BTreeMap;

/// `(moving kind, target kind)` of each connector, with the line of its
/// first declaration.
pub type ConnectorSpans = BTreeMap<(String, String), Span>;

pub fn warn_reversed(model: &Model, spans: &ConnectorSpans, diags: &mut Diagnostics) {
    // How often each (moving kind, target kind) is mated.
    let mut uses: BTreeMap<(&str, &str), usize> = BTreeMap::new();
    for m in model.steps.iter().flat_map(|s| &s.matings) {
        let (a, b) = (model.mount(m.moving), model.mount(m.target));
        *uses.entry((&a.kind, &b.kind)).or_default() += 1;
    }
    for ((from, to), span) in spans {
        let count = |a: &str, b: &str| uses.get(&(a, b)).copied().unwrap_or(0);
        let backwards = count(to, from);
        if from == to || count(from, to) > 0 || backwards == 0 || model.fits(to, from) {
            continue;
        }
        let matings = match backwards {
            1 => "the one step that mates these kinds puts".to_string(),
            n => format!("all {n} matings of these kinds put"),
        };
        diags.push(
            Diagnostic::warning(
                codes::CONNECTOR_REVERSED,
                *span,
                format!(
                    "`connector {from} fits {to}` seems declared the wrong way round: {matings} a `{to}` mount into a `{from}` mount"
                ),
            )
            .label("no step mounts it this way")
            .help(format!(
                "the moving mount's kind comes first: write `connector {to} fits {from}`"
            )),
        );
    }
}
