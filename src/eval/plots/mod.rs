//! `asmc eval --plots DIR`: the confusion matrix of states and the
//! precision-recall curves per class, each as PNG, SVG and CSV.
//!
//! Both figures are drawn once per backend by the same code (plotters' SVG
//! backend, and its bitmap backend into an RGB buffer that `image` encodes
//! as PNG); the text uses the bundled DejaVu Sans Mono, so the output does
//! not depend on the fonts of the machine and the same input gives the same
//! bytes.

mod confusion;
mod draw;
mod order;
mod pr;

use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::dataset::Dataset;
use super::error::EvalError;

pub use confusion::{confusion_matrix, ConfusionMatrix};
pub use draw::MAX_TICK_LABELS;
use draw::{Figure, FONT};
pub use order::{PlotClass, StateOrder};

/// ultralytics' `ConfusionMatrix(conf=0.25)`.
pub const DEFAULT_PLOTS_CONF: f64 = 0.25;

/// Writes confusion.{png,svg,csv} and pr.{png,svg,csv} into `dir` (made if
/// missing). `classes` names and orders the states (see [`StateOrder`]; a
/// class of the dataset it lacks is appended);
/// detections below `conf` do not count in the confusion matrix.
pub fn write_plots(
    dataset: &Dataset,
    classes: &StateOrder,
    dir: &Path,
    conf: f64,
) -> Result<(), EvalError> {
    prepare_dir(dir)?;
    register_font()?;
    let classes = classes.clone().with_dataset(dataset);
    let matrix = confusion_matrix(dataset, &classes, conf);
    write_text(&dir.join("confusion.csv"), &matrix.to_csv())?;
    save(&matrix, dir, "confusion", confusion::SIZE)?;
    let curves = pr::PrFigure::of(dataset, &classes);
    write_text(&dir.join("pr.csv"), &curves.to_csv())?;
    save(&curves, dir, "pr", pr::SIZE)
}

fn prepare_dir(dir: &Path) -> Result<(), EvalError> {
    if dir.exists() && !dir.is_dir() {
        return Err(EvalError::Plot {
            path: dir.to_path_buf(),
            message: "--plots names a file, not a folder".into(),
        });
    }
    std::fs::create_dir_all(dir).map_err(|source| EvalError::Write {
        path: dir.to_path_buf(),
        source,
    })
}

fn register_font() -> Result<(), EvalError> {
    static FONT_BYTES: &[u8] = include_bytes!("../../../assets/fonts/DejaVuSansMono.ttf");
    plotters::style::register_font(FONT, FontStyle::Normal, FONT_BYTES).map_err(|_| {
        EvalError::Plot {
            path: PathBuf::from("assets/fonts/DejaVuSansMono.ttf"),
            message: "the bundled font does not load".into(),
        }
    })
}

fn write_text(path: &Path, text: &str) -> Result<(), EvalError> {
    std::fs::write(path, text).map_err(|source| EvalError::Write {
        path: path.to_path_buf(),
        source,
    })
}

/// `STEM.svg` and `STEM.png` of a figure.
fn save(figure: &impl Figure, dir: &Path, stem: &str, size: (u32, u32)) -> Result<(), EvalError> {
    let svg_path = dir.join(format!("{stem}.svg"));
    let plot_error = |path: &Path, e: String| EvalError::Plot {
        path: path.to_path_buf(),
        message: e,
    };
    let mut svg = String::new();
    {
        let area = SVGBackend::with_string(&mut svg, size).into_drawing_area();
        figure
            .draw(&area)
            .and_then(|()| area.present())
            .map_err(|e| plot_error(&svg_path, e.to_string()))?;
    }
    write_text(&svg_path, &svg)?;

    let png_path = dir.join(format!("{stem}.png"));
    let mut rgb = vec![0u8; size.0 as usize * size.1 as usize * 3];
    {
        let area = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        figure
            .draw(&area)
            .and_then(|()| area.present())
            .map_err(|e| plot_error(&png_path, e.to_string()))?;
    }
    let image = image::RgbImage::from_raw(size.0, size.1, rgb)
        .ok_or_else(|| plot_error(&png_path, "the drawing buffer has the wrong size".into()))?;
    image
        .save_with_format(&png_path, image::ImageFormat::Png)
        .map_err(|e| plot_error(&png_path, e.to_string()))
}
