//! The confusion matrix of states, as ultralytics' `ConfusionMatrix`
//! builds it: detections at or above a confidence, matched to labels of
//! any class at IoU >= 0.5, one to one; an unmatched label counts as
//! missed (predicted "background"), an unmatched detection as a false
//! alarm (true "background").
//!
//! ultralytics keeps, per detection, its best label and then, per label,
//! its best detection; here the pairs are taken greedily by descending IoU
//! (the validators' tie order), which gives the same matches except where
//! a detection's second-best label would be free.

use std::collections::HashMap;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

use super::draw::{csv_field, font, Figure, MAX_TICK_LABELS};
use super::order::StateOrder;
use crate::eval::dataset::Dataset;
use crate::eval::yolo::{by_descending_iou, iou_pairs, Xyxy};

/// The IoU a detection needs to match a label.
pub const IOU: f32 = 0.5;

/// Up to this many states each cell shows its fraction.
const MAX_CELL_VALUES: usize = 15;

/// Pixels of confusion.png.
pub(super) const SIZE: (u32, u32) = (1000, 1000);

/// Counts by (true, predicted) position in a [`StateOrder`], the last row
/// and column being "background".
#[derive(Debug, Clone, PartialEq)]
pub struct ConfusionMatrix {
    pub order: StateOrder,
    /// `(n + 1) x (n + 1)`, row-major, rows true, columns predicted.
    pub counts: Vec<Vec<u64>>,
    pub conf: f64,
}

/// Matches every image's labels and detections (`confidence >= conf`).
pub fn confusion_matrix(dataset: &Dataset, order: &StateOrder, conf: f64) -> ConfusionMatrix {
    let n = order.len();
    let pos: HashMap<usize, usize> = order
        .classes
        .iter()
        .enumerate()
        .map(|(i, c)| (c.index, i))
        .collect();
    let at = |class: usize| pos.get(&class).copied().unwrap_or(n);
    let mut counts = vec![vec![0u64; n + 1]; n + 1];
    for image in &dataset.images {
        let labels: Vec<(usize, Xyxy)> = image
            .labels
            .iter()
            .map(|l| (l.class, l.bbox.into()))
            .collect();
        let dets: Vec<(usize, Xyxy)> = image
            .predictions
            .iter()
            .filter(|p| p.confidence >= conf)
            .map(|p| (p.class, p.bbox.into()))
            .collect();
        let pairs = iou_pairs(&labels, &dets, false);
        let mut label_taken = vec![false; labels.len()];
        let mut det_taken = vec![false; dets.len()];
        for p in by_descending_iou(&pairs) {
            let (v, l, d) = pairs[p];
            if v < IOU {
                break;
            }
            if !label_taken[l] && !det_taken[d] {
                label_taken[l] = true;
                det_taken[d] = true;
                counts[at(labels[l].0)][at(dets[d].0)] += 1;
            }
        }
        for (l, _) in label_taken.iter().enumerate().filter(|(_, t)| !**t) {
            counts[at(labels[l].0)][n] += 1;
        }
        for (d, _) in det_taken.iter().enumerate().filter(|(_, t)| !**t) {
            counts[n][at(dets[d].0)] += 1;
        }
    }
    ConfusionMatrix {
        order: order.clone(),
        counts,
        conf,
    }
}

impl ConfusionMatrix {
    /// A row divided by its sum (0 for an empty row).
    pub fn normalised_row(&self, row: usize) -> Vec<f64> {
        let sum: u64 = self.counts[row].iter().sum();
        self.counts[row]
            .iter()
            .map(|&c| if sum == 0 { 0.0 } else { c as f64 / sum as f64 })
            .collect()
    }

    /// The id of a class (its index when the order lacks it).
    fn id_of(&self, class: usize) -> String {
        let named = self.order.classes.iter().find(|c| c.index == class);
        named.map_or_else(|| class.to_string(), |c| c.id.clone())
    }

    /// The axis ids, background last.
    fn ids(&self) -> Vec<String> {
        let mut ids: Vec<String> = self.order.classes.iter().map(|c| c.id.clone()).collect();
        ids.push("background".into());
        ids
    }

    /// Counts in plot order: `true_class,true_state,true_name,kind,made_in`
    /// (`made_in`: an error state's correct state) then one column per
    /// predicted state (by id) and `background`.
    pub fn to_csv(&self) -> String {
        let ids = self.ids();
        let mut out = String::from("true_class,true_state,true_name,kind,made_in");
        for id in &ids {
            out.push(',');
            out.push_str(&csv_field(id));
        }
        out.push('\n');
        for (row, counts) in self.counts.iter().enumerate() {
            let (index, id, name, kind, made_in) = match self.order.classes.get(row) {
                Some(c) => (
                    c.index.to_string(),
                    c.id.as_str(),
                    c.name.as_str(),
                    if c.error.is_some() {
                        "error"
                    } else {
                        "correct"
                    },
                    c.error.flatten().map_or(String::new(), |m| self.id_of(m)),
                ),
                None => (String::new(), "background", "", "background", String::new()),
            };
            out.push_str(&format!(
                "{index},{},{},{kind},{}",
                csv_field(id),
                csv_field(name),
                csv_field(&made_in)
            ));
            for c in counts {
                out.push_str(&format!(",{c}"));
            }
            out.push('\n');
        }
        out
    }
}

/// White to ultralytics' dark blue.
fn shade(v: f64) -> RGBColor {
    let mix = |a: f64, b: f64| (a + (b - a) * v.clamp(0.0, 1.0)).round() as u8;
    RGBColor(mix(255.0, 8.0), mix(255.0, 48.0), mix(255.0, 107.0))
}

impl Figure for ConfusionMatrix {
    fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        area.fill(&WHITE)?;
        let cells = self.counts.len();
        let (w, h) = area.dim_in_pixel();
        let (left, top) = (110i32, 80i32);
        let side = (w as i32 - left - 30).min(h as i32 - top - 60);
        let cell = side as f64 / cells as f64;
        let x = |i: usize| left + (i as f64 * cell).round() as i32;
        let y = |i: usize| top + (i as f64 * cell).round() as i32;
        let centre = Pos::new(HPos::Center, VPos::Center);
        area.draw(&Text::new(
            format!(
                "Confusion matrix, normalised per true state (IoU >= {IOU}, conf >= {})",
                self.conf
            ),
            (w as i32 / 2, 25),
            font(20.0).pos(centre),
        ))?;
        for row in 0..cells {
            let values = self.normalised_row(row);
            for (col, &v) in values.iter().enumerate() {
                area.draw(&Rectangle::new(
                    [(x(col), y(row)), (x(col + 1), y(row + 1))],
                    shade(v).filled(),
                ))?;
                if cells <= MAX_CELL_VALUES + 1 && self.counts[row][col] > 0 {
                    let colour = if v > 0.5 { WHITE } else { BLACK };
                    area.draw(&Text::new(
                        format!("{v:.2}"),
                        ((x(col) + x(col + 1)) / 2, (y(row) + y(row + 1)) / 2),
                        font(13.0).color(&colour).pos(centre),
                    ))?;
                }
            }
        }
        area.draw(&Rectangle::new(
            [(x(0), y(0)), (x(cells), y(cells))],
            BLACK.stroke_width(1),
        ))?;
        // Grey lines before background and between the groups of error
        // states (by the state they were made in), red between correct and
        // error states.
        let cross = |at: usize, style: ShapeStyle| {
            area.draw(&PathElement::new([(x(at), y(0)), (x(at), y(cells))], style))?;
            area.draw(&PathElement::new([(x(0), y(at)), (x(cells), y(at))], style))
        };
        cross(cells - 1, RGBColor(120, 120, 120).stroke_width(1))?;
        let classes = &self.order.classes;
        for at in 1..classes.len() {
            let (before, here) = (classes[at - 1].error, classes[at].error);
            if before.is_some() && here.is_some() && before != here {
                cross(at, RGBColor(190, 190, 190).stroke_width(1))?;
            }
        }
        let first_error = classes.iter().position(|c| c.error.is_some());
        if let Some(e) = first_error.filter(|&e| e > 0) {
            cross(e, RED.stroke_width(2))?;
        }
        if cells <= MAX_TICK_LABELS + 1 {
            let size = (cell * 0.45).clamp(7.0, 14.0);
            for (i, id) in self.ids().iter().enumerate() {
                let id = if i == cells - 1 { "bg" } else { id.as_str() };
                let mid = ((x(i) + x(i + 1)) / 2, (y(i) + y(i + 1)) / 2);
                area.draw(&Text::new(
                    id.to_string(),
                    (mid.0, y(cells) + 12),
                    font(size).pos(centre),
                ))?;
                area.draw(&Text::new(
                    id.to_string(),
                    (left - 6, mid.1),
                    font(size).pos(Pos::new(HPos::Right, VPos::Center)),
                ))?;
            }
        }
        let note = if cells <= MAX_TICK_LABELS + 1 {
            "predicted state (columns; bg = background: missed label / false detection)"
        } else {
            "predicted state (columns; ids and names in confusion.csv; last = background)"
        };
        area.draw(&Text::new(
            note,
            (x(0) + side / 2, y(cells) + 38),
            font(15.0).pos(centre),
        ))?;
        let rows = if first_error.is_some_and(|e| e > 0) {
            "true state (rows; red lines: correct | error states)"
        } else {
            "true state (rows)"
        };
        area.draw(&Text::new(
            rows,
            (12, top - 30),
            font(15.0).pos(Pos::new(HPos::Left, VPos::Center)),
        ))
    }
}
