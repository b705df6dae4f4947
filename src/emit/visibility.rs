//! `asmc build --check-visibility`: which states' newest part the
//! configured camera barely sees, drawn by the built-in renderer from the
//! camera's intrinsics at a three-quarter view that frames the state.
//! Such states make few training frames survive the renderer's
//! `min_visible` filter.

use crate::geometry::world_bounds;
use crate::graph::ExtendedGraph;
use crate::model::Model;
use crate::preview::{self, palette, DrawItem, Intrinsics, PreviewError, View};

/// A state whose newest part shows fewer pixels than `min_visible`.
#[derive(Debug, Clone, PartialEq)]
pub struct Hidden {
    pub state: String,
    pub name: String,
    pub part: String,
    pub pixels: usize,
    pub min_visible: u64,
}

pub fn hidden_newest(model: &Model, g: &ExtendedGraph) -> Result<Vec<Hidden>, PreviewError> {
    let cam = &model.render.camera;
    // The camera scaled to the rendered image size with square pixels, as
    // the renderer does: `min_visible` counts pixels of that image.
    let (w, h) = model.render.image;
    let s = (f64::from(w) / f64::from(cam.width)).min(f64::from(h) / f64::from(cam.height));
    let k = Intrinsics {
        fx: cam.fx * s,
        fy: cam.fy * s,
        cx: cam.cx * s + (f64::from(w) - f64::from(cam.width) * s) / 2.0,
        cy: cam.cy * s + (f64::from(h) - f64::from(cam.height) * s) / 2.0,
    };
    let mut out = Vec::new();
    for s in g.states() {
        let newest = g.newest(s.index);
        let mesh = |i: usize| &*g.meshes[model.instances[i].part];
        let Some(bounds) = world_bounds(s.config.placed().map(|(i, p)| (mesh(i), p))) else {
            continue;
        };
        if newest.is_empty() {
            continue;
        }
        let items: Vec<DrawItem> = s
            .config
            .placed()
            .map(|(i, pose)| DrawItem::solid(mesh(i), *pose, palette::PART, i as u32 + 1))
            .collect();
        let view = View::three_quarter_with(k, &bounds, w, h)?;
        let frame = preview::render(&items, &view, palette::BACKGROUND);
        for i in newest {
            let pixels = frame.visible_pixels(i as u32 + 1);
            if (pixels as u64) < model.render.min_visible_px {
                out.push(Hidden {
                    state: s.id.clone(),
                    name: s.name.clone(),
                    part: model.instances[i].name.clone(),
                    pixels,
                    min_visible: model.render.min_visible_px,
                });
            }
        }
    }
    Ok(out)
}
