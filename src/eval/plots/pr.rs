//! Precision-recall curves per class at IoU 0.5: the curves the YOLO
//! convention integrates for AP50 (its 101 recall points, the precision
//! envelope at each), one thin line per class and their mean thick.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::draw::{csv_field, font, Figure, FONT};
use super::order::StateOrder;
use crate::eval::dataset::Dataset;
use crate::eval::numpy_ops::trapezoid;
use crate::eval::yolo::{pr_curves, PrCurve};

/// Pixels of pr.png.
pub(super) const SIZE: (u32, u32) = (1000, 800);

/// Above this many classes the legend names only the mean.
const MAX_LEGEND: usize = 12;

pub(super) struct PrFigure {
    /// (axis id, name, curve), in class order.
    curves: Vec<(String, String, PrCurve)>,
    /// The mean precision at each recall point.
    mean: Vec<f64>,
    map50: f64,
}

impl PrFigure {
    pub fn of(dataset: &Dataset, order: &StateOrder) -> Self {
        let curves: Vec<(String, String, PrCurve)> = pr_curves(dataset)
            .into_iter()
            .map(|c| {
                let named = order.classes.iter().find(|p| p.index == c.class);
                let id = named.map_or_else(|| c.class.to_string(), |p| p.id.clone());
                let name = named.map(|p| p.name.clone()).unwrap_or_default();
                (id, name, c)
            })
            .collect();
        let n = curves.len().max(1) as f64;
        let points = curves.first().map_or(0, |c| c.2.recall.len());
        let mean = (0..points)
            .map(|i| curves.iter().map(|c| c.2.precision[i]).sum::<f64>() / n)
            .collect();
        let map50 = curves
            .iter()
            .map(|c| trapezoid(&c.2.precision, &c.2.recall))
            .sum::<f64>()
            / n;
        PrFigure {
            curves,
            mean,
            map50,
        }
    }

    /// `class,state,name,recall,precision`, class by class, then the mean
    /// as class `all`.
    pub fn to_csv(&self) -> String {
        let mut out = String::from("class,state,name,recall,precision\n");
        for (id, name, c) in &self.curves {
            for (r, p) in c.recall.iter().zip(&c.precision) {
                out.push_str(&format!(
                    "{},{},{},{r},{p}\n",
                    c.class,
                    csv_field(id),
                    csv_field(name)
                ));
            }
        }
        if let Some((_, _, first)) = self.curves.first() {
            for (r, p) in first.recall.iter().zip(&self.mean) {
                out.push_str(&format!("all,all,mean,{r},{p}\n"));
            }
        }
        out
    }
}

impl Figure for PrFigure {
    fn draw<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
    ) -> Result<(), DrawingAreaErrorKind<DB::ErrorType>> {
        area.fill(&WHITE)?;
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!("Precision-recall at IoU 0.5: mAP50 = {:.3}", self.map50),
                (FONT, 22.0),
            )
            .margin(20)
            .x_label_area_size(50)
            .y_label_area_size(60)
            .build_cartesian_2d(0.0f64..1.0, 0.0f64..1.05)?;
        chart
            .configure_mesh()
            .x_desc("recall")
            .y_desc("precision")
            .label_style(font(14.0))
            .axis_desc_style(font(16.0))
            .max_light_lines(1)
            .light_line_style(RGBColor(240, 240, 240))
            .draw()?;
        let legend = self.curves.len() <= MAX_LEGEND;
        for (i, (id, _, c)) in self.curves.iter().enumerate() {
            // Many classes: grey, as ultralytics draws them, so the mean
            // stands out; few: a colour each, named in the legend.
            let colour = if legend {
                Palette99::pick(i).to_rgba()
            } else {
                RGBColor(150, 150, 150).mix(0.6)
            };
            let points = c.recall.iter().copied().zip(c.precision.iter().copied());
            let series = chart.draw_series(LineSeries::new(points, colour.stroke_width(1)))?;
            if legend {
                let ap = trapezoid(&c.precision, &c.recall);
                series
                    .label(format!("{id} {ap:.3}"))
                    .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], colour));
            }
        }
        let mean = self
            .curves
            .first()
            .map(|(_, _, c)| c.recall.iter().copied().zip(self.mean.iter().copied()));
        if let Some(points) = mean {
            let thick = BLUE.stroke_width(4);
            chart
                .draw_series(LineSeries::new(points, thick))?
                .label(format!(
                    "all classes {:.3} mAP50 ({} curves)",
                    self.map50,
                    self.curves.len()
                ))
                .legend(move |(x, y)| PathElement::new([(x, y), (x + 20, y)], thick));
        }
        chart
            .configure_series_labels()
            .position(SeriesLabelPosition::LowerLeft)
            .label_font(font(13.0))
            .background_style(WHITE.mix(0.85))
            .border_style(BLACK)
            .draw()
    }
}
