//! Warnings about a part whose numbers are probably not what the author
//! meant: a size no assembly has (the wrong `units`), and a mount that is
//! not on the surface of a part shaped by `shape` (generated error
//! placements near it would collide and be dropped without a word).
//! Mounts of meshes are not tested: a hole's mount sits at the centre of
//! its mouth, which is off a holed mesh's surface by the hole's radius.

use super::units::LENGTH_UNITS;
use crate::diagnostics::{codes, Diagnostic, Diagnostics};
use crate::model::{Geometry, LintThresholds, PartDef};
use crate::source::Span;
use nalgebra::{Point3, Vector2, Vector3};

/// The part's extent in metres: its largest bounding-box side.
fn extent(geometry: &Geometry) -> f64 {
    match geometry {
        Geometry::Box { size } => size.iter().copied().fold(0.0, f64::max),
        Geometry::Cylinder { radius, height } => (2.0 * radius).max(*height),
        Geometry::Sphere { radius } => 2.0 * radius,
        Geometry::Mesh { mesh, .. } => mesh.bounds().sides().max(),
    }
}

fn diagonal(geometry: &Geometry) -> f64 {
    match geometry {
        Geometry::Box { size } => Vector3::from(*size).norm(),
        Geometry::Cylinder { radius, height } => Vector2::new(2.0 * radius, *height).norm(),
        Geometry::Sphere { radius } => 2.0 * radius * 3f64.sqrt(),
        Geometry::Mesh { mesh, .. } => mesh.bounds().diagonal(),
    }
}

/// `shape_span` is the part's `shape` or `mesh` line; `scale` the metres
/// per written unit.
pub fn lint_part(
    part: &PartDef,
    shape_span: Span,
    scale: f64,
    limits: &LintThresholds,
    diags: &mut Diagnostics,
) {
    let across = extent(&part.geometry);
    if across > 0.0 && !(limits.smallest..=limits.largest).contains(&across) {
        diags.push(implausible(part, shape_span, across, scale, limits));
        // Off-surface distances of a part of the wrong size mean nothing.
        return;
    }
    if matches!(part.geometry, Geometry::Mesh { .. }) {
        return;
    }
    let tolerance = limits
        .surface
        .max(limits.surface_share * diagonal(&part.geometry));
    for m in &part.mounts {
        let signed = signed_distance(&part.geometry, &m.origin);
        if signed.abs() <= tolerance {
            continue;
        }
        let (where_, fix) = if signed < 0.0 {
            ("inside", "move it out onto the face it mates on; if it is the floor of a hole, model the part as a mesh with the hole")
        } else {
            ("outside", "move it onto the face it mates on")
        };
        diags.push(
            Diagnostic::warning(
                codes::MOUNT_OFF_SURFACE,
                m.span,
                format!(
                    "mount `{}` is {} {where_} the surface of `{}`",
                    m.id,
                    length(signed.abs(), scale),
                    part.name
                ),
            )
            .label(format!("{where_} the part, off its surface"))
            .help(format!(
                "{fix}; a mount more than {} off the surface makes the error placements generated around it collide, and they are dropped (`check {{ surface … }}` sets this tolerance)",
                length(tolerance, scale)
            )),
        );
    }
}

/// Negative inside the primitive; meshes are not measured (0).
fn signed_distance(geometry: &Geometry, p: &Point3<f64>) -> f64 {
    match geometry {
        Geometry::Box { size } => {
            let q = p.coords.abs() - Vector3::from(*size) / 2.0;
            q.map(|c| c.max(0.0)).norm() + q.max().min(0.0)
        }
        Geometry::Cylinder { radius, height } => {
            let q = Vector2::new(p.coords.xy().norm() - radius, p.z.abs() - height / 2.0);
            q.map(|c| c.max(0.0)).norm() + q.max().min(0.0)
        }
        Geometry::Sphere { radius } => p.coords.norm() - radius,
        Geometry::Mesh { .. } => 0.0,
    }
}

fn implausible(
    part: &PartDef,
    span: Span,
    across: f64,
    scale: f64,
    limits: &LintThresholds,
) -> Diagnostic {
    let too_big = across > limits.largest;
    // The unit under which the same numbers give a plausible part, and
    // one of at least a centimetre: a millimetre part is rarer than a
    // `units` mistake.
    let better = LENGTH_UNITS
        .into_iter()
        .filter(|(_, _, s)| *s != scale)
        .map(|(symbol, _, s)| (symbol, across / scale * s))
        .find(|(_, a)| (limits.smallest.max(0.01)..=limits.largest).contains(a));
    let help = match better {
        Some((unit, a)) => format!(
            "the numbers read as {unit} give {}: write `units {unit}` at the top of the assembly, or convert the numbers",
            metres(a)
        ),
        None => "check the numbers against the assembly's `units` (mm unless set)".to_string(),
    };
    Diagnostic::warning(
        codes::IMPLAUSIBLE_SIZE,
        span,
        format!(
            "part `{}` is {} across, {} for an assembly",
            part.name,
            metres(across),
            if too_big { "too large" } else { "too small" }
        ),
    )
    .label(format!(
        "read in the assembly's units, {}",
        written_unit(scale).1
    ))
    .help(format!(
        "{help}; if the part really is this size, widen the plausible sizes ({} to {}) with `check {{ sizes … to … }}`",
        metres(limits.smallest),
        metres(limits.largest)
    ))
}

/// The symbol and name of the assembly's unit, from its scale.
fn written_unit(scale: f64) -> (&'static str, &'static str) {
    LENGTH_UNITS
        .iter()
        .find(|(_, _, s)| *s == scale)
        .map_or(("mm", "millimetres"), |(symbol, name, _)| (*symbol, *name))
}

/// A length in the written unit, as the author reads it.
fn length(metres_: f64, scale: f64) -> String {
    format!("{} {}", round(metres_ / scale), written_unit(scale).0)
}

/// A size in the unit that reads best.
fn metres(m: f64) -> String {
    if m >= 1.0 {
        format!("{} m", round(m))
    } else if m >= 0.01 {
        format!("{} cm", round(m * 100.0))
    } else {
        format!("{} mm", round(m * 1000.0))
    }
}

/// Three significant digits, without trailing zeros.
fn round(x: f64) -> String {
    let digits = (2 - x.abs().log10().floor() as i32).max(0) as usize;
    let text = format!("{x:.digits$}");
    if text.contains('.') {
        text.trim_end_matches('0').trim_end_matches('.').to_string()
    } else {
        text
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn distances_to_primitives_are_signed_and_exact() {
        let board = Geometry::Box {
            size: [0.3, 0.012, 0.1],
        };
        assert!((signed_distance(&board, &Point3::new(0.0, 0.006, 0.0))).abs() < 1e-12);
        assert!((signed_distance(&board, &Point3::new(0.0, 0.0, 0.0)) + 0.006).abs() < 1e-12);
        assert!((signed_distance(&board, &Point3::new(0.0, 0.016, 0.0)) - 0.01).abs() < 1e-12);
        let dowel = Geometry::Cylinder {
            radius: 0.004,
            height: 0.015,
        };
        assert!(signed_distance(&dowel, &Point3::new(0.0, 0.0, 0.0075)).abs() < 1e-12);
        assert!((signed_distance(&dowel, &Point3::new(0.006, 0.0, 0.0)) - 0.002).abs() < 1e-12);
        let ball = Geometry::Sphere { radius: 0.01 };
        assert!((signed_distance(&ball, &Point3::new(0.0, 0.0, 0.0)) + 0.01).abs() < 1e-12);
    }

    #[test]
    fn numbers_read_with_three_digits() {
        assert_eq!(round(600.0), "600");
        assert_eq!(round(0.6), "0.6");
        assert_eq!(round(6.0), "6");
        assert_eq!(round(0.0123), "0.0123");
        assert_eq!(metres(600.0), "600 m");
        assert_eq!(metres(0.6), "60 cm");
    }
}
