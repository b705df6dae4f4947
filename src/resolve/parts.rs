//! Parts, their geometry and mounts, and the expansion into instances.

use super::confine::Reach;
use super::meshes::MeshLoader;
use super::rules::duplicate;
use super::units;
use crate::diagnostics::{codes, Diagnostic, Diagnostics};
use crate::model::{Geometry, Instance, LintThresholds, Material, MountDef, PartDef};
use crate::source::Span;
use crate::syntax::ast::{self, Facing, PartItem, Shape};
use nalgebra::{Point3, Vector3};
use std::collections::BTreeMap;
use std::path::Path;

/// More instances than this in one part is a typo, not an assembly.
const MAX_COUNT: u64 = 10_000;
/// Instances of all parts together. Every state holds a pose per
/// instance, so this bounds the memory of each state; no instruction a
/// person follows has more parts.
pub const MAX_INSTANCES: usize = 10_000;

pub struct Parts {
    pub parts: Vec<PartDef>,
    pub instances: Vec<Instance>,
    /// More than [`MAX_INSTANCES`] (reported): checking the steps of such
    /// an assembly would only bury that error under thousands of others.
    pub too_many: bool,
}

pub fn resolve_parts(
    items: &[&ast::Part],
    scale: f64,
    lints: &LintThresholds,
    dir: &Path,
    reach: &Reach,
    diags: &mut Diagnostics,
) -> Parts {
    let mut seen: BTreeMap<&str, Span> = BTreeMap::new();
    let mut parts = Vec::new();
    let mut instances = Vec::new();
    let mut too_many = false;
    let mut meshes = MeshLoader::new(reach);
    for part in items {
        if let Some(first) = seen.get(part.name.node.as_str()) {
            diags.push(duplicate("part", &part.name, *first));
            continue;
        }
        seen.insert(&part.name.node, part.name.span);
        let Some(def) = resolve_part(part, scale, lints, dir, reach, &mut meshes, diags) else {
            continue;
        };
        if instances.len() + def.count > MAX_INSTANCES {
            diags.push(
                Diagnostic::error(
                    codes::TOO_MANY_INSTANCES,
                    part.count.as_ref().map_or(part.name.span, |c| c.span),
                    format!(
                        "with this part the assembly has {} part instances; at most {MAX_INSTANCES} are allowed",
                        instances.len() + def.count
                    ),
                )
                .label("this part's instances pass the limit")
                .help("split the assembly into sub-assemblies, or count a bag of identical small parts once"),
            );
            too_many = true;
            break;
        }
        let index = parts.len();
        match part.count {
            None => instances.push(Instance {
                name: def.name.clone(),
                part: index,
            }),
            Some(_) => instances.extend((0..def.count).map(|i| Instance {
                name: format!("{}[{i}]", def.name),
                part: index,
            })),
        }
        parts.push(def);
    }
    Parts {
        parts,
        instances,
        too_many,
    }
}

fn resolve_part(
    part: &ast::Part,
    scale: f64,
    lints: &LintThresholds,
    dir: &Path,
    reach: &Reach,
    meshes: &mut MeshLoader<'_>,
    diags: &mut Diagnostics,
) -> Option<PartDef> {
    let count = match &part.count {
        None => 1,
        Some(c) if (1..=MAX_COUNT).contains(&c.node) => c.node as usize,
        Some(c) => {
            diags.push(
                Diagnostic::error(
                    codes::INVALID_SIZE,
                    c.span,
                    format!("a part has 1 to {MAX_COUNT} instances, not {}", c.node),
                )
                .label("instance count out of range"),
            );
            return None;
        }
    };
    let mut geometry: Option<(Geometry, Span)> = None;
    let mut type_name: Option<&ast::Ident> = None;
    let mut material: Option<(Material, Span)> = None;
    let mut mounts: Vec<MountDef> = Vec::new();
    let mut mount_spans: BTreeMap<&str, Span> = BTreeMap::new();
    // False once a geometry item was wrong (and reported).
    let mut ok = true;
    for item in &part.items {
        match item {
            PartItem::Shape(s) => {
                let g = shape(&s.node, scale, diags);
                ok &= set_geometry(&mut geometry, g, s.span, diags);
            }
            PartItem::Mesh(m) => {
                let g = meshes.mesh(m, dir, scale, diags);
                ok &= set_geometry(&mut geometry, g, m.path.span, diags);
            }
            PartItem::Type(t) => {
                if let Some(first) = type_name {
                    diags.push(one_per_part("type", t.span, first.span));
                }
                type_name = Some(t);
            }
            PartItem::Material(m) => {
                let resolved = super::materials::material(m, dir, reach, diags);
                match &material {
                    Some((_, first)) => diags.push(one_per_part("material", m.span, *first)),
                    None => material = Some((resolved, m.span)),
                }
            }
            PartItem::Mount(m) => {
                if let Some(first) = mount_spans.get(m.id.node.as_str()) {
                    diags.push(duplicate("mount", &m.id, *first));
                    continue;
                }
                mount_spans.insert(&m.id.node, m.id.span);
                match mount(m, scale, diags) {
                    Ok(def) => mounts.push(def),
                    Err(d) => diags.push(d),
                }
            }
        }
    }
    if geometry.is_none() && ok {
        diags.push(
            Diagnostic::error(codes::MISSING_GEOMETRY, part.name.span, format!("part `{}` has no geometry", part.name.node))
                .label("no shape or mesh")
                .help("add `shape box(x, y, z)`, `shape cylinder(r: R, h: H)`, `shape sphere(r: R)` or `mesh \"FILE\"`"),
        );
    }
    // A part whose geometry is broken is still declared, so that the steps
    // naming it are checked too; the errors already reported keep the
    // model from being built.
    let checked_geometry = geometry.as_ref().filter(|_| ok).map(|(_, span)| *span);
    let geometry = geometry
        .map(|(g, _)| g)
        .unwrap_or(Geometry::Box { size: [0.0; 3] });
    let def = PartDef {
        name: part.name.node.clone(),
        type_name: type_name
            .map(|t| t.node.clone())
            .unwrap_or_else(|| part.name.node.clone()),
        count,
        geometry,
        material: material.map(|(m, _)| m).unwrap_or_default(),
        mounts,
        span: part.span,
    };
    if let Some(shape_span) = checked_geometry {
        super::lints::lint_part(&def, shape_span, scale, lints, diags);
    }
    Some(def)
}

fn one_per_part(item: &str, span: Span, first: Span) -> Diagnostic {
    Diagnostic::error(
        codes::DUPLICATE_SETTING,
        span,
        format!("a part has one `{item}`"),
    )
    .label("given again here")
    .with_secondary(first, "first given here")
    .help("keep one of them")
}

fn set_geometry(
    slot: &mut Option<(Geometry, Span)>,
    g: Option<Geometry>,
    span: Span,
    diags: &mut Diagnostics,
) -> bool {
    if let Some((_, first)) = slot {
        diags.push(
            Diagnostic::error(
                codes::DUPLICATE_GEOMETRY,
                span,
                "a part has exactly one geometry",
            )
            .label("second geometry")
            .with_secondary(*first, "first geometry")
            .help("keep either the shape or the mesh"),
        );
        return false;
    }
    match g {
        Some(g) => {
            *slot = Some((g, span));
            true
        }
        None => false,
    }
}

fn shape(s: &Shape, scale: f64, diags: &mut Diagnostics) -> Option<Geometry> {
    let mut size = |q: &ast::Quantity| -> Option<f64> {
        match units::length(q, scale) {
            Ok(v) if v > 0.0 => Some(v),
            Ok(_) => {
                diags.push(
                    Diagnostic::error(
                        codes::INVALID_SIZE,
                        q.span,
                        "a size must be greater than zero",
                    )
                    .label("not a positive length"),
                );
                None
            }
            Err(d) => {
                diags.push(d);
                None
            }
        }
    };
    match s {
        Shape::Box([x, y, z]) => {
            let (x, y, z) = (size(x), size(y), size(z));
            Some(Geometry::Box { size: [x?, y?, z?] })
        }
        Shape::Cylinder { r, h } => {
            let (r, h) = (size(r), size(h));
            Some(Geometry::Cylinder {
                radius: r?,
                height: h?,
            })
        }
        Shape::Sphere { r } => Some(Geometry::Sphere { radius: size(r)? }),
    }
}

pub fn point(v: &ast::Vec3, scale: f64) -> Result<Point3<f64>, Diagnostic> {
    Ok(Point3::new(
        units::length(&v.xyz[0], scale)?,
        units::length(&v.xyz[1], scale)?,
        units::length(&v.xyz[2], scale)?,
    ))
}

pub fn axis_vector(a: ast::Axis) -> Vector3<f64> {
    let mut v = Vector3::zeros();
    v[a.axis] = f64::from(a.sign);
    v
}

/// A zero facing is reported and replaced by +z, so that the steps using
/// the mount are still checked.
fn mount(m: &ast::Mount, scale: f64, diags: &mut Diagnostics) -> Result<MountDef, Diagnostic> {
    let origin = point(&m.at, scale)?;
    let facing = match &m.facing {
        Facing::Axis(a) => axis_vector(a.node),
        // A direction has no unit: its components are read as written.
        Facing::Vector(v) => Vector3::new(v.xyz[0].value, v.xyz[1].value, v.xyz[2].value),
    };
    let norm = facing.norm();
    let facing = if norm.is_finite() && norm > 1e-12 {
        facing / norm
    } else {
        diags.push(
            Diagnostic::error(
                codes::ZERO_FACING,
                m.facing.span(),
                "a mount cannot face a zero-length direction",
            )
            .label("length zero")
            .help("give the outward direction, e.g. `facing +y` or `facing (0, 1, 1)`"),
        );
        Vector3::z()
    };
    let roll = m
        .roll
        .as_ref()
        .map(units::angle)
        .transpose()?
        .unwrap_or(0.0);
    Ok(MountDef {
        id: m.id.node.clone(),
        kind: m.kind.node.clone(),
        origin,
        facing,
        roll,
        span: m.span,
    })
}
