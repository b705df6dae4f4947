//! One assembly → `Model`: settings, parts, start, partitions, steps,
//! render settings, thresholds and the rules that will run.

use super::confine::Reach;
use super::connectors::{self, ConnectorSpans};
use super::imports::{Importer, Pack};
use super::parts::{self, axis_vector};
use super::rules::{check_skipped_steps, resolve_pack, select, ResolvedPack};
use super::steps::{self, Names};
use super::{render, thresholds, units};
use crate::diagnostics::{codes, suggest, Diagnostic, Diagnostics, Severity};
use crate::model::{Model, Plane, StartDef};
use crate::source::{Sources, Span};
use crate::syntax::ast::{self, Item};
use nalgebra::{Isometry3, Translation3, Unit, UnitQuaternion};
use std::collections::BTreeSet;
use std::path::Path;

pub fn resolve_assembly(
    file: &ast::File,
    a: &ast::Assembly,
    path: &Path,
    reach: &Reach,
    sources: &mut Sources,
    diags: &mut Diagnostics,
) -> Option<Model> {
    let errors_before = diags.count(Severity::Error);
    let packs = import_packs(file, path, reach, sources, diags);
    let dir = path.parent().unwrap_or(Path::new(""));

    let mut title: Option<&ast::Spanned<String>> = None;
    let mut units_item: Option<&ast::Spanned<String>> = None;
    let mut connector_spans = ConnectorSpans::new();
    let (mut part_items, mut partition_items, mut step_items) =
        (Vec::new(), Vec::new(), Vec::new());
    let (mut starts, mut errors, mut renders, mut checks, mut symmetries) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    for item in &a.items {
        match item {
            Item::Title(t) => {
                once(diags, "title", t.span, title.map(|x| x.span));
                title = Some(t);
            }
            Item::Units(u) => {
                once(diags, "units", u.span, units_item.map(|x| x.span));
                units_item = Some(u);
            }
            Item::Connector(c) => {
                connector_spans
                    .entry((c.from.node.clone(), c.to.node.clone()))
                    .or_insert(c.span);
            }
            Item::Part(p) => part_items.push(p),
            Item::Partition(p) => partition_items.push(p),
            Item::Start(s) => starts.push(s),
            Item::Step(s) => step_items.push(s),
            Item::Errors(e) => errors.push(e),
            Item::Render(r) => renders.push(r),
            Item::Check(c) => checks.push(c),
            Item::Symmetry(s) => symmetries.push(s),
        }
    }
    // The grammar only admits mm, cm and m.
    let scale = units_item
        .and_then(|u| units::length_scale(&u.node))
        .unwrap_or(0.001);

    let lints = thresholds::resolve_lints(&checks, scale, diags);
    let parts = parts::resolve_parts(&part_items, scale, &lints, dir, reach, diags);
    if parts.too_many {
        return None;
    }
    let connectors: BTreeSet<(String, String)> = connector_spans.keys().cloned().collect();
    warn_unknown_kinds(&parts.parts, &connectors, diags);
    let mut model = Model {
        name: a.name.node.clone(),
        title: title.map(|t| t.node.clone()),
        connectors,
        parts: parts.parts,
        instances: parts.instances,
        partitions: Vec::new(),
        start: StartDef {
            instance: usize::MAX,
            pose: Isometry3::identity(),
            span: a.name.span,
        },
        steps: Vec::new(),
        rules: Vec::new(),
        errors: thresholds::resolve_errors_settings(&errors, scale, diags),
        render: render::resolve_render(&renders, dir, reach, diags),
        lints,
        symmetry_planes: Vec::new(),
        span: a.span,
    };
    let start = resolve_start(&starts, &model, a, scale, diags);
    model.start = start?;
    model.partitions = steps::resolve_partitions(&partition_items, &Names::new(&model), diags);
    model.steps = steps::resolve_steps(&step_items, &model, &connector_spans, diags);
    connectors::warn_reversed(&model, &connector_spans, diags);
    for s in symmetries {
        match units::length(&s.at, scale) {
            Ok(at) => model.symmetry_planes.push(Plane {
                axis: s.axis.node,
                at,
            }),
            Err(d) => diags.push(d),
        }
    }
    model.rules = select(&packs, &errors, scale, diags);
    check_skipped_steps(&model.rules, &model, diags);
    (diags.count(Severity::Error) == errors_before).then_some(model)
}

fn once(diags: &mut Diagnostics, what: &str, span: Span, first: Option<Span>) {
    if let Some(first) = first {
        diags.push(
            Diagnostic::error(
                codes::DUPLICATE_SETTING,
                span,
                format!("`{what}` is set twice"),
            )
            .label("set again here")
            .with_secondary(first, "first set here")
            .help("keep one of them"),
        );
    }
}

fn import_packs(
    file: &ast::File,
    path: &Path,
    reach: &Reach,
    sources: &mut Sources,
    diags: &mut Diagnostics,
) -> Vec<ResolvedPack> {
    let packs: Vec<Pack> = {
        let mut importer = Importer::new(sources, diags, reach, path);
        importer.import_all(&file.uses, path);
        importer.packs
    };
    let mut out: Vec<ResolvedPack> = Vec::new();
    for pack in &packs {
        if let Some(first) = out.iter().find(|p| p.name == pack.name) {
            diags.push(
                Diagnostic::error(
                    codes::DUPLICATE_NAME,
                    pack.used_at,
                    format!("two rule packs are named `{}`", pack.name),
                )
                .label("second pack of this name")
                .with_secondary(first.used_at, "first imported here")
                .help("a pack is named after its file stem; rename one of the files"),
            );
            continue;
        }
        out.push(resolve_pack(pack, sources, diags));
    }
    out
}

/// Kinds that no connector mentions are usually typos of ones that do.
fn warn_unknown_kinds(
    parts: &[crate::model::PartDef],
    connectors: &BTreeSet<(String, String)>,
    diags: &mut Diagnostics,
) {
    let known: BTreeSet<&str> = connectors
        .iter()
        .flat_map(|(a, b)| [a.as_str(), b.as_str()])
        .collect();
    for part in parts {
        for m in &part.mounts {
            if known.contains(m.kind.as_str()) {
                continue;
            }
            let help = suggest(&m.kind, known.iter().copied()).unwrap_or_else(|| {
                format!(
                    "add a line like `connector {} fits KIND`, or correct the kind",
                    m.kind
                )
            });
            diags.push(
                Diagnostic::warning(
                    codes::UNKNOWN_KIND,
                    m.span,
                    format!("no connector mentions the mount kind `{}`", m.kind),
                )
                .label("nothing fits this mount")
                .help(help),
            );
        }
    }
}

fn resolve_start(
    starts: &[&ast::Start],
    model: &Model,
    a: &ast::Assembly,
    scale: f64,
    diags: &mut Diagnostics,
) -> Option<StartDef> {
    let Some(first) = starts.first() else {
        let hint = model
            .parts
            .first()
            .map(|p| {
                format!(
                    "add `start {}` to name the part the assembly begins with",
                    p.name
                )
            })
            .unwrap_or_else(|| "declare a part and `start` with it".into());
        diags.push(
            Diagnostic::error(
                codes::MISSING_START,
                a.name.span,
                format!("assembly `{}` has no `start`", a.name.node),
            )
            .label("no first part")
            .help(hint),
        );
        return None;
    };
    for again in &starts[1..] {
        once(diags, "start", again.span, Some(first.span));
    }
    let instance = Names::new(model)
        .instance(&first.part)
        .map_err(|d| diags.push(d))
        .ok()?;
    let translation = match &first.at {
        Some(v) => match parts::point(v, scale) {
            Ok(p) => p.coords,
            Err(d) => {
                diags.push(d);
                return None;
            }
        },
        None => nalgebra::Vector3::zeros(),
    };
    let rotation = match &first.rotated {
        Some((angle, axis)) => match units::angle(angle) {
            Ok(rad) => {
                UnitQuaternion::from_axis_angle(&Unit::new_normalize(axis_vector(axis.node)), rad)
            }
            Err(d) => {
                diags.push(d);
                return None;
            }
        },
        None => UnitQuaternion::identity(),
    };
    Some(StartDef {
        instance,
        pose: Isometry3::from_parts(Translation3::from(translation), rotation),
        span: first.span,
    })
}
