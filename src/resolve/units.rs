//! Unit normalisation, applied once: lengths to metres, angles to radians,
//! percentages to fractions.

use crate::diagnostics::{codes, Diagnostic};
use crate::model::ParamValue;
use crate::syntax::ast::{Quantity, Unit};

/// The units an assembly may declare (`units mm`): symbol, name, metres
/// per unit.
pub const LENGTH_UNITS: [(&str, &str, f64); 3] = [
    ("mm", "millimetres", 0.001),
    ("cm", "centimetres", 0.01),
    ("m", "metres", 1.0),
];

/// Metres per unit of a length unit name (`units mm`).
pub fn length_scale(unit: &str) -> Option<f64> {
    LENGTH_UNITS
        .iter()
        .find(|(symbol, _, _)| *symbol == unit)
        .map(|(_, _, scale)| *scale)
}

/// Lengths lie within this many metres of zero: an assembly on a workbench
/// is metres across, and squares and cubes of lengths (areas, volumes,
/// distances) must stay far from overflow in every later stage.
pub const MAX_LENGTH_M: f64 = 1000.0;
/// A length that is not zero is at least this long (a nanometre): smaller
/// ones are below every tolerance and their squares underflow.
pub const MIN_LENGTH_M: f64 = 1e-9;
/// Angles lie within this many degrees of zero (a hundred turns).
pub const MAX_ANGLE_DEG: f64 = 36_000.0;

/// A length in metres; a bare number is in the file's units.
pub fn length(q: &Quantity, default_scale: f64) -> Result<f64, Diagnostic> {
    let scale = match q.unit.as_ref().map(|u| u.node) {
        None => default_scale,
        Some(Unit::Mm) => 0.001,
        Some(Unit::Cm) => 0.01,
        Some(Unit::M) => 1.0,
        Some(_) => return Err(wrong_unit(q, "a length", "mm, cm or m")),
    };
    let m = q.value * scale;
    let magnitude = m.abs();
    if m.is_finite() && (magnitude == 0.0 || (MIN_LENGTH_M..=MAX_LENGTH_M).contains(&magnitude)) {
        Ok(m)
    } else {
        Err(out_of_range(
            q,
            format!("a length of {m:e} m is out of range"),
            format!("lengths are 0, or between {MIN_LENGTH_M:e} m and {MAX_LENGTH_M} m either way"),
        ))
    }
}

/// An angle in radians; a bare number is in degrees.
pub fn angle(q: &Quantity) -> Result<f64, Diagnostic> {
    let rad = match q.unit.as_ref().map(|u| u.node) {
        None | Some(Unit::Deg) => q.value.to_radians(),
        Some(Unit::Rad) => q.value,
        Some(_) => return Err(wrong_unit(q, "an angle", "deg or rad")),
    };
    if rad.is_finite() && rad.abs().to_degrees() <= MAX_ANGLE_DEG {
        Ok(rad)
    } else {
        Err(out_of_range(
            q,
            format!("an angle of {:e} degrees is out of range", rad.to_degrees()),
            format!("angles lie between -{MAX_ANGLE_DEG} and {MAX_ANGLE_DEG} degrees"),
        ))
    }
}

pub fn out_of_range(q: &Quantity, message: String, help: String) -> Diagnostic {
    Diagnostic::error(codes::NUMBER_OUT_OF_RANGE, q.span, message)
        .label("out of range")
        .help(help)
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

/// A whole number of at least 1, without a unit (`depth 2`); `what` names
/// it in the messages (`a depth`).
pub fn positive_count(q: &Quantity, what: &str) -> Result<usize, Diagnostic> {
    if let Some(unit) = &q.unit {
        return Err(Diagnostic::error(
            codes::WRONG_UNIT,
            unit.span,
            format!(
                "{what} is a plain count, but it has the unit `{}`",
                unit.node.as_str()
            ),
        )
        .label("no unit here")
        .help(format!(
            "write the whole number alone: `{}`",
            q.value.round().max(1.0)
        )));
    }
    if q.value >= 1.0 && q.value.fract() == 0.0 && q.value <= u32::MAX as f64 {
        return Ok(q.value as usize);
    }
    let help = if q.value < 1.0 {
        "1 is the least (and the default)".to_string()
    } else if q.value <= u32::MAX as f64 {
        format!("write a whole number, such as `{}`", q.value.floor())
    } else {
        format!("write a whole number from 1 to {}", u32::MAX)
    };
    Err(out_of_range(
        q,
        format!("{what} is a whole number of at least 1, not {}", q.value),
        help,
    ))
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
