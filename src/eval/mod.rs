//! `asmc eval`: mAP50 and mAP50-95 per class and overall, in the two
//! conventions users compare detectors with: pycocotools (`coco`) and the
//! YOLO validators' `ap_per_class` (`yolo`). Both reproduce their reference
//! to 1e-6 on the committed fixtures (`tests/eval_reference.rs`).
//! [`SideBySide`] sets the reports of several previous-state protocols
//! beside each other; [`TestSets`] the synthetic and the real test set of
//! `--real` ([`map_split`] reads the real one) one after the other.

mod coco;
mod dataset;
mod error;
mod numpy_ops;
mod plots;
#[cfg(feature = "backends")]
mod real_images;
mod report;
pub mod sequences;
mod side_by_side;
mod test_sets;
mod thresholds;
mod yolo;
mod yolo_files;

use std::path::{Path, PathBuf};

pub use coco::{coco_map, MAX_DETS};
pub use dataset::{Dataset, Image, Label, NormBox, Prediction};
pub use error::EvalError;
pub use plots::{
    confusion_matrix, write_plots, ConfusionMatrix, PlotClass, StateOrder, DEFAULT_PLOTS_CONF,
    MAX_TICK_LABELS,
};
#[cfg(feature = "backends")]
pub use real_images::{map_split, RealSplit, REAL_TEST_SPLIT};
pub use report::{ClassAp, Convention, Decoding, EvalReport, ModelRun};
pub use side_by_side::SideBySide;
pub use test_sets::{SetReport, TestSet, TestSets};
pub use yolo::yolo_map;
pub use yolo_files::{read_dataset, read_folders};

/// Evaluates the predictions in one folder against the labels in another
/// (YOLO text files matched by stem). With `class_names`, a class index
/// beyond the list is an error and the report carries the names.
pub fn evaluate(
    labels_dir: &Path,
    predictions_dir: &Path,
    convention: Convention,
    class_names: Option<&[String]>,
) -> Result<EvalReport, EvalError> {
    evaluate_plotted(labels_dir, predictions_dir, convention, class_names, None)
}

/// What `asmc eval --plots` asks for: the folder, the states' order and
/// the confusion matrix's confidence threshold.
#[derive(Debug, Clone)]
pub struct PlotRequest {
    pub dir: PathBuf,
    pub order: StateOrder,
    pub conf: f64,
}

/// [`evaluate`], and with `plots` the figures of [`write_plots`] from the
/// same dataset.
pub fn evaluate_plotted(
    labels_dir: &Path,
    predictions_dir: &Path,
    convention: Convention,
    class_names: Option<&[String]>,
    plots: Option<&PlotRequest>,
) -> Result<EvalReport, EvalError> {
    let dataset = read_dataset(
        labels_dir,
        predictions_dir,
        class_names.map(<[String]>::len),
    )?;
    let report = evaluate_dataset(&dataset, convention)?;
    if let Some(p) = plots {
        write_plots(&dataset, &p.order, &p.dir, p.conf)?;
    }
    Ok(match class_names {
        Some(names) => report.with_class_names(names),
        None => report,
    })
}

/// [`coco_map`] or [`yolo_map`], by convention.
pub fn evaluate_dataset(
    dataset: &Dataset,
    convention: Convention,
) -> Result<EvalReport, EvalError> {
    match convention {
        Convention::Coco => coco_map(dataset),
        Convention::Yolo => yolo_map(dataset),
    }
}
