//! The preview (`asmc preview`): a thumbnail of every state drawn by the
//! built-in renderer — the newest part blue, an error's wrong part red with
//! a green ghost where it belongs — and the graph for the HTML report.

use crate::graph::{EdgeKind, ExtendedGraph, StateKind};
use crate::model::Model;
use crate::preview::{
    self, palette, DrawItem, PreviewEdge, PreviewError, PreviewGraph, PreviewState, View,
};
use image::RgbImage;
use petgraph::visit::EdgeRef;

pub const THUMBNAIL_SIZE: u32 = 256;

/// One thumbnail per state, in state order, all from one view that
/// frames even misplaced parts, so that they compare at a glance.
pub fn thumbnails(model: &Model, g: &ExtendedGraph) -> Result<Vec<RgbImage>, PreviewError> {
    let bounds = g
        .states()
        .filter_map(|s| {
            crate::geometry::world_bounds(
                s.config
                    .placed()
                    .map(|(i, p)| (&*g.meshes[model.instances[i].part], p)),
            )
        })
        .reduce(|a, b| a.merged(&b))
        .unwrap_or_else(|| crate::geometry::Aabb::from_point(nalgebra::Point3::origin()));
    let view = View::three_quarter(&bounds, THUMBNAIL_SIZE, THUMBNAIL_SIZE)?;
    // In parallel, in state order, so the output does not depend on the
    // thread count.
    let frames: Vec<Vec<DrawItem>> = g.states().map(|s| draw_items(model, g, s)).collect();
    preview::render_thumbnails(&frames, &view, palette::BACKGROUND)
}

/// The report's graph and one thumbnail per state, in state order.
pub fn scene(
    model: &Model,
    g: &ExtendedGraph,
) -> Result<(PreviewGraph, Vec<RgbImage>), PreviewError> {
    let images = thumbnails(model, g)?;
    let states = g.states().map(preview_state).collect();
    let edges = g
        .graph
        .edge_references()
        .map(|e| {
            let (kind, label) = match e.weight() {
                EdgeKind::Step { step } => (preview::ArrowKind::Step, step.clone()),
                EdgeKind::Error { rule, .. } => (preview::ArrowKind::Error, rule.clone()),
                EdgeKind::Repair { instruction } => {
                    (preview::ArrowKind::Repair, instruction.clone())
                }
            };
            PreviewEdge {
                from: g.graph[e.source()].id.clone(),
                to: g.graph[e.target()].id.clone(),
                kind,
                label,
            }
        })
        .collect();
    Ok((
        PreviewGraph {
            assembly: g.assembly.clone(),
            states,
            edges,
        },
        images,
    ))
}

/// The newest part blue; in an error state the wrong part red and a green
/// ghost where the intended state has it.
fn draw_items<'a>(
    model: &Model,
    g: &'a ExtendedGraph,
    s: &'a crate::graph::State,
) -> Vec<DrawItem<'a>> {
    let newest = g.newest(s.index);
    let colour = if s.kind == StateKind::Error {
        palette::WRONG
    } else {
        palette::NEWEST
    };
    let mut items: Vec<DrawItem> = s
        .config
        .placed()
        .map(|(i, pose)| {
            let c = if newest.contains(&i) {
                colour
            } else {
                palette::PART
            };
            DrawItem::solid(&g.meshes[model.instances[i].part], *pose, c, i as u32 + 1)
        })
        .collect();
    if let Some(cause) = s.causes.first() {
        let intended = &g.state(cause.to).config;
        for (i, pose) in intended.placed() {
            if s.config.poses[i].as_ref() != Some(pose) {
                items.push(DrawItem::ghost(
                    &g.meshes[model.instances[i].part],
                    *pose,
                    palette::EXPECTED,
                ));
            }
        }
    }
    items
}

fn preview_state(s: &crate::graph::State) -> PreviewState {
    let repair = s.repairs();
    let message = (!s.causes.is_empty()).then(|| {
        s.causes
            .iter()
            .map(|c| c.cause.message.as_str())
            .collect::<Vec<_>>()
            .join("; ")
    });
    PreviewState {
        id: s.id.clone(),
        name: s.name.clone(),
        kind: match s.kind {
            StateKind::Correct => preview::CardKind::Correct,
            StateKind::Error => preview::CardKind::Error,
        },
        message,
        repair,
        thumbnail: format!("thumbs/{}.png", s.id),
    }
}
