//! Unit normalisation, applied once: lengths to metres, angles to radians,
//! percentages to fractions.

use crate::diagnostics::{codes, Diagnostic};
use crate::model::ParamValue;
use crate::syntax::ast::{Quantity, Unit};

/// Metres per unit of a length unit name (`units mm`).
pub fn length_scale(unit: &str) -> Option<f64> {
    match unit {
        "mm" => Some(0.001),
        "cm" => Some(0.01),
        "m" => Some(1.0),
        _ => None,
    }
}

/// A length in metres; a bare number is in the file's units.
pub fn length(q: &Quantity, default_scale: f64) -> Result<f64, Diagnostic> {
    let scale = match q.unit.as_ref().map(|u| u.node) {
        None => default_scale,
        Some(Unit::Mm) => 0.001,
        Some(Unit::Cm) => 0.01,
        Some(Unit::M) => 1.0,
        Some(_) => return Err(wrong_unit(q, "a length", "mm, cm or m")),
    };
    Ok(q.value * scale)
}

/// An angle in radians; a bare number is in degrees.
pub fn angle(q: &Quantity) -> Result<f64, Diagnostic> {
    match q.unit.as_ref().map(|u| u.node) {
        None | Some(Unit::Deg) => Ok(q.value.to_radians()),
        Some(Unit::Rad) => Ok(q.value),
        Some(_) => Err(wrong_unit(q, "an angle", "deg or rad")),
    }
}

/// A fraction 0..1 written as a percentage.
pub fn fraction(q: &Quantity) -> Result<f64, Diagnostic> {
    match q.unit.as_ref().map(|u| u.node) {
        Some(Unit::Percent) => Ok(q.value / 100.0),
        Some(_) => Err(wrong_unit(q, "a percentage", "%")),
        None => Err(Diagnostic::error(
            codes::WRONG_UNIT,
            q.span,
            "expected a percentage, found a bare number",
        )
        .label("no unit")
        .help(format!("write `{}%`", q.value))),
    }
}

/// A count of pixels, with or without `px`.
pub fn pixels(q: &Quantity) -> Result<u64, Diagnostic> {
    match q.unit.as_ref().map(|u| u.node) {
        None | Some(Unit::Px) if q.value >= 0.0 && q.value.fract() == 0.0 => Ok(q.value as u64),
        None | Some(Unit::Px) => Err(Diagnostic::error(
            codes::WRONG_UNIT,
            q.span,
            "a pixel count must be a whole number, zero or more",
        )
        .label("not a pixel count")),
        Some(_) => Err(wrong_unit(q, "a pixel count", "px")),
    }
}

/// A quantity as a rule value: its unit decides its type. A bare number is
/// a plain number unless `bare_length` says lengths are meant.
pub fn value(q: &Quantity, bare_length: Option<f64>) -> ParamValue {
    match q.unit.as_ref().map(|u| u.node) {
        Some(Unit::Mm) => ParamValue::Length(q.value * 0.001),
        Some(Unit::Cm) => ParamValue::Length(q.value * 0.01),
        Some(Unit::M) => ParamValue::Length(q.value),
        Some(Unit::Deg) => ParamValue::Angle(q.value.to_radians()),
        Some(Unit::Rad) => ParamValue::Angle(q.value),
        Some(Unit::Percent) => ParamValue::Fraction(q.value / 100.0),
        Some(Unit::Px) => ParamValue::Number(q.value),
        None => match bare_length {
            Some(scale) => ParamValue::Length(q.value * scale),
            None => ParamValue::Number(q.value),
        },
    }
}

fn wrong_unit(q: &Quantity, wanted: &str, units: &str) -> Diagnostic {
    let unit = q.unit.as_ref().expect("only a written unit can be wrong");
    Diagnostic::error(
        codes::WRONG_UNIT,
        unit.span,
        format!(
            "expected {wanted}, but `{}` is not a unit of it",
            unit.node.as_str()
        ),
    )
    .label(format!("expected {units}"))
    .help(format!("write {wanted} in {units}"))
}
