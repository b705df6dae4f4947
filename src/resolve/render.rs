//! The `render` block → render settings, the method's defaults elsewhere.

use super::confine::Reach;
use super::units;
use crate::diagnostics::{codes, suggest, Diagnostic, Diagnostics};
use crate::model::{Camera, RenderSettings};
use crate::source::Span;
use crate::syntax::ast::{self, RenderItem};
use std::collections::BTreeMap;
use std::path::Path;

const CAMERA_PRESETS: [&str; 1] = ["hololens2_pv"];
const SPLITS: [&str; 3] = ["train", "val", "test"];
/// Larger images than this are a typo; no detector takes them.
const MAX_IMAGE_SIDE: u64 = 16384;
/// Render jobs per state: each is a line of `render/jobs.jsonl` and an
/// image to render, so a typo here would fill the disk. The method uses
/// 1500.
pub const MAX_SAMPLES: u64 = 1_000_000;

/// `dir` is the assembly's folder, which the backgrounds path is relative to.
pub fn resolve_render(
    blocks: &[&ast::Render],
    dir: &Path,
    reach: &Reach,
    diags: &mut Diagnostics,
) -> RenderSettings {
    let mut settings = RenderSettings::default();
    let mut seen: BTreeMap<&'static str, Span> = BTreeMap::new();
    for item in blocks.iter().flat_map(|b| &b.items) {
        let (key, span) = key_of(item);
        if !first_time(&mut seen, key, span, diags) {
            continue;
        }
        match item {
            RenderItem::Camera(c) => {
                if let Some(cam) = camera(c, diags) {
                    settings.camera = cam;
                }
            }
            RenderItem::Image(s) => {
                if let Some(size) = image_size(s, diags) {
                    settings.image = size;
                }
            }
            RenderItem::Samples(n) if n.node == 0 => diags.push(
                Diagnostic::error(
                    codes::BAD_RENDER_SETTING,
                    n.span,
                    "at least one sample per state is needed",
                )
                .label("zero samples")
                .help("the method renders 1500 images per state"),
            ),
            RenderItem::Samples(n) if n.node > MAX_SAMPLES => diags.push(
                Diagnostic::error(
                    codes::BAD_RENDER_SETTING,
                    n.span,
                    format!("{} samples per state are too many", n.node),
                )
                .label("too many samples")
                .help(format!(
                    "at most {MAX_SAMPLES} images per state are rendered; the method uses 1500"
                )),
            ),
            RenderItem::Samples(n) => settings.samples_per_state = n.node,
            RenderItem::Split(parts) => {
                if let Some(split) = split(parts, diags) {
                    settings.split = split;
                }
            }
            // The renderer reads this folder, so it is confined like a mesh.
            RenderItem::Backgrounds(b) => match reach.resolve(dir, &b.node) {
                Ok(_) => settings.backgrounds = Some(b.node.clone()),
                Err(why) => diags.push(why.diagnostic("backgrounds folder", &b.node, b.span)),
            },
            RenderItem::MinVisible(q) => match units::pixels(q) {
                Ok(px) => settings.min_visible_px = px,
                Err(d) => diags.push(d),
            },
            RenderItem::Seed(s) => settings.seed = s.node,
        }
    }
    settings
}

/// Whether `key`, at `span`, is set for the first time among the settings
/// `seen` so far; a second time is reported, and its value is not read.
pub(super) fn first_time(
    seen: &mut BTreeMap<&'static str, Span>,
    key: &'static str,
    span: Span,
    diags: &mut Diagnostics,
) -> bool {
    match seen.get(key) {
        Some(first) => {
            diags.push(set_twice(key, span, *first));
            false
        }
        None => {
            seen.insert(key, span);
            true
        }
    }
}

/// `key` of a block of settings (`render`, `material`) given again at `span`.
pub(super) fn set_twice(key: &str, span: Span, first: Span) -> Diagnostic {
    Diagnostic::error(
        codes::DUPLICATE_SETTING,
        span,
        format!("`{key}` is set twice"),
    )
    .label("set again here")
    .with_secondary(first, "first set here")
    .help("keep one of them")
}

fn key_of(item: &RenderItem) -> (&'static str, Span) {
    match item {
        RenderItem::Camera(c) => ("camera", c.span),
        RenderItem::Image(s) => ("image", s.span),
        RenderItem::Samples(s) => ("samples", s.span),
        RenderItem::Split(s) => ("split", s.span),
        RenderItem::Backgrounds(s) => ("backgrounds", s.span),
        RenderItem::MinVisible(q) => ("min_visible", q.span),
        RenderItem::Seed(s) => ("seed", s.span),
    }
}

fn image_size(s: &ast::Spanned<(u64, u64)>, diags: &mut Diagnostics) -> Option<(u32, u32)> {
    let (w, h) = s.node;
    if (1..=MAX_IMAGE_SIDE).contains(&w) && (1..=MAX_IMAGE_SIDE).contains(&h) {
        return Some((w as u32, h as u32));
    }
    diags.push(
        Diagnostic::error(
            codes::BAD_RENDER_SETTING,
            s.span,
            format!("an image of {w} x {h} pixels cannot be rendered"),
        )
        .label("size out of range")
        .help(format!(
            "each side is 1 to {MAX_IMAGE_SIDE} pixels; the method uses 512 x 512"
        )),
    );
    None
}

fn camera(c: &ast::Spanned<ast::Camera>, diags: &mut Diagnostics) -> Option<Camera> {
    match &c.node {
        ast::Camera::Preset(name) if name.node == "hololens2_pv" => Some(Camera::hololens2_pv()),
        ast::Camera::Preset(name) => {
            diags.push(
                Diagnostic::error(codes::UNKNOWN_CAMERA, name.span, format!("there is no camera preset `{}`", name.node))
                    .label("unknown preset")
                    .help(suggest(&name.node, CAMERA_PRESETS).unwrap_or_else(|| {
                        "the presets are hololens2_pv; or give intrinsics: `camera { fx 1000 fy 1000 cx 640 cy 360 size 1280 x 720 }`".into()
                    })),
            );
            None
        }
        ast::Camera::Intrinsics { params, size } => {
            let mut values: BTreeMap<&str, f64> = BTreeMap::new();
            let mut ok = true;
            for (key, value) in params {
                if values.insert(&key.node, value.node).is_some() {
                    ok = false;
                    diags.push(
                        Diagnostic::error(
                            codes::DUPLICATE_SETTING,
                            key.span,
                            format!("`{}` is given twice", key.node),
                        )
                        .label("given again"),
                    );
                } else if value.node.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater)
                    && (key.node == "fx" || key.node == "fy")
                {
                    ok = false;
                    diags.push(
                        Diagnostic::error(
                            codes::BAD_RENDER_SETTING,
                            value.span,
                            "a focal length must be greater than zero",
                        )
                        .label("not positive"),
                    );
                }
            }
            let missing: Vec<&str> = ["fx", "fy", "cx", "cy"]
                .into_iter()
                .filter(|k| !values.contains_key(k))
                .collect();
            if !missing.is_empty() || size.is_none() {
                let mut what: Vec<String> = missing.iter().map(|k| format!("`{k}`")).collect();
                if size.is_none() {
                    what.push("`size W x H`".into());
                }
                diags.push(
                    Diagnostic::error(
                        codes::BAD_RENDER_SETTING,
                        c.span,
                        format!("the camera lacks {}", what.join(", ")),
                    )
                    .label("incomplete intrinsics")
                    .help("write `camera { fx 1000 fy 1000 cx 640 cy 360 size 1280 x 720 }`"),
                );
                return None;
            }
            let (width, height) = image_size(size.as_ref()?, diags)?;
            ok.then(|| Camera {
                fx: values["fx"],
                fy: values["fy"],
                cx: values["cx"],
                cy: values["cy"],
                width,
                height,
            })
        }
    }
}

fn split(
    parts: &ast::Spanned<Vec<(ast::Quantity, ast::Ident)>>,
    diags: &mut Diagnostics,
) -> Option<[f64; 3]> {
    let mut out = [0.0; 3];
    let mut given = [false; 3];
    let mut ok = true;
    for (q, name) in &parts.node {
        let Some(i) = SPLITS.iter().position(|s| *s == name.node) else {
            ok = false;
            diags.push(
                Diagnostic::error(
                    codes::BAD_SPLIT,
                    name.span,
                    format!("`{}` is not a dataset split", name.node),
                )
                .label("unknown split")
                .help(
                    suggest(&name.node, SPLITS)
                        .unwrap_or_else(|| "the splits are train, val and test".into()),
                ),
            );
            continue;
        };
        if given[i] {
            ok = false;
            diags.push(
                Diagnostic::error(
                    codes::BAD_SPLIT,
                    name.span,
                    format!("`{}` is given twice", name.node),
                )
                .label("given again"),
            );
            continue;
        }
        given[i] = true;
        match units::fraction(q) {
            Ok(f) if (0.0..=1.0).contains(&f) => out[i] = f,
            Ok(_) => {
                ok = false;
                diags.push(
                    Diagnostic::error(codes::BAD_SPLIT, q.span, "a share is between 0% and 100%")
                        .label("out of range"),
                );
            }
            Err(d) => {
                ok = false;
                diags.push(d);
            }
        }
    }
    let total: f64 = out.iter().sum();
    if ok && (total - 1.0).abs() > 1e-9 {
        diags.push(
            Diagnostic::error(
                codes::BAD_SPLIT,
                parts.span,
                format!("the split adds up to {}%, not 100%", fmt_percent(total)),
            )
            .label("shares must sum to 100%")
            .help("e.g. `split 70% train, 10% val, 20% test`"),
        );
        return None;
    }
    ok.then_some(out)
}

fn fmt_percent(f: f64) -> String {
    let p = f * 100.0;
    if (p - p.round()).abs() < 1e-9 {
        format!("{}", p.round())
    } else {
        format!("{p:.2}")
    }
}
