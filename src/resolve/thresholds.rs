//! The setting lines of `errors` blocks (`depth 2`, `indistinguishable
//! 1%`, `collision 1mm`) and the `check` block → how error states are
//! generated and the thresholds of the geometry lints; each is set once,
//! over all blocks.

use super::render::first_time;
use super::units;
use crate::diagnostics::{codes, Diagnostic, Diagnostics};
use crate::model::{ErrorSettings, LintThresholds};
use crate::syntax::ast::{self, CheckItem, ErrorsSetting, Quantity, Unit};
use std::collections::BTreeMap;

/// `scale` is the metres per bare number (the assembly's `units`).
pub fn resolve_errors_settings(
    blocks: &[&ast::Errors],
    scale: f64,
    diags: &mut Diagnostics,
) -> ErrorSettings {
    let mut out = ErrorSettings::default();
    let mut seen = BTreeMap::new();
    for setting in blocks.iter().flat_map(|b| &b.settings) {
        let (key, q) = match setting {
            ErrorsSetting::Depth(q) => ("depth", q),
            ErrorsSetting::Indistinguishable(q) => ("indistinguishable", q),
            ErrorsSetting::Collision(q) => ("collision", q),
        };
        // A value given again is reported as set twice, not read.
        if !first_time(&mut seen, key, q.span, diags) {
            continue;
        }
        let set = match setting {
            ErrorsSetting::Depth(q) => {
                units::positive_count(&q.node, "a depth").map(|d| out.depth = d)
            }
            ErrorsSetting::Indistinguishable(q) => {
                share(&q.node).map(|v| out.indistinguishable = v)
            }
            ErrorsSetting::Collision(q) => depth(&q.node, scale).map(|v| out.collision = v),
        };
        if let Err(d) = set {
            diags.push(d);
        }
    }
    out
}

/// `scale` as for [`resolve_errors_settings`].
pub fn resolve_lints(
    blocks: &[&ast::Check],
    scale: f64,
    diags: &mut Diagnostics,
) -> LintThresholds {
    let mut out = LintThresholds::default();
    let mut seen = BTreeMap::new();
    for item in blocks.iter().flat_map(|b| &b.items) {
        let (key, span) = match item {
            CheckItem::Surface(s) => ("surface", s.span),
            CheckItem::Sizes(s) => ("sizes", s.span),
            CheckItem::Interpenetration(q) => ("interpenetration", q.span),
        };
        if !first_time(&mut seen, key, span, diags) {
            continue;
        }
        let set = match item {
            CheckItem::Surface(s) => surface(&s.node, scale, &mut out),
            CheckItem::Sizes(s) => sizes(&s.node, scale, &mut out),
            CheckItem::Interpenetration(q) => {
                depth(&q.node, scale).map(|v| out.interpenetration = v)
            }
        };
        if let Err(d) = set {
            diags.push(d);
        }
    }
    out
}

/// `surface 0.5mm`, `surface 2%` or `surface 0.5mm or 1%`: what is not
/// written keeps its default.
fn surface(q: &[Quantity], scale: f64, out: &mut LintThresholds) -> Result<(), Diagnostic> {
    let is_share = |q: &Quantity| q.unit.as_ref().is_some_and(|u| u.node == Unit::Percent);
    if let [a, b] = q {
        if is_share(a) == is_share(b) {
            return Err(Diagnostic::error(
                codes::WRONG_UNIT,
                b.span,
                "`surface` takes a length and a percentage, one of each",
            )
            .label(if is_share(a) { "a second percentage" } else { "a second length" })
            .help("write `surface 0.5mm or 1%`: a mount may lie off the surface by the larger of the length and that share of the part's diagonal"));
        }
    }
    for q in q {
        if is_share(q) {
            out.surface_share = share(q)?;
        } else {
            out.surface = depth(q, scale)?;
        }
    }
    Ok(())
}

/// `sizes 1mm to 10m`: both lengths above zero, the first the smaller.
fn sizes(
    (from, to): &(Quantity, Quantity),
    scale: f64,
    out: &mut LintThresholds,
) -> Result<(), Diagnostic> {
    let (smallest, largest) = (size(from, scale)?, size(to, scale)?);
    if smallest >= largest {
        return Err(Diagnostic::error(
            codes::NUMBER_OUT_OF_RANGE,
            to.span,
            "the largest plausible size must be larger than the smallest",
        )
        .label("not above the smallest")
        .help("write the smallest size first: `sizes 1mm to 10m`"));
    }
    out.smallest = smallest;
    out.largest = largest;
    Ok(())
}

fn size(q: &Quantity, scale: f64) -> Result<f64, Diagnostic> {
    let m = units::length(q, scale)?;
    if m > 0.0 {
        Ok(m)
    } else {
        Err(units::out_of_range(
            q,
            "a part size must be larger than zero".into(),
            "write a length such as `1mm`".into(),
        ))
    }
}

/// A depth or distance: a length, zero or more.
fn depth(q: &Quantity, scale: f64) -> Result<f64, Diagnostic> {
    let m = units::length(q, scale)?;
    if m >= 0.0 {
        Ok(m)
    } else {
        Err(units::out_of_range(
            q,
            "this threshold cannot be negative".into(),
            "write a length of zero or more, such as `1mm`".into(),
        ))
    }
}

/// A share of a part's size: 0% or more, below 100%.
fn share(q: &Quantity) -> Result<f64, Diagnostic> {
    let f = units::fraction(q)?;
    if (0.0..1.0).contains(&f) {
        Ok(f)
    } else {
        Err(units::out_of_range(
            q,
            format!("a share of {}% is out of range", q.value),
            "write a percentage from 0% up to, but not including, 100%".into(),
        ))
    }
}
