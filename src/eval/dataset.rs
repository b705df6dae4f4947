//! The in-memory form of a labelled, predicted image set.
//!
//! Coordinates stay exactly as read (normalised `cx cy w h`); each
//! convention derives its own box form from them with the same arithmetic as
//! the reference implementation, so that IoUs agree to the last bit.

use std::collections::BTreeMap;

/// A box in YOLO's normalised centre form.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NormBox {
    pub cx: f64,
    pub cy: f64,
    pub w: f64,
    pub h: f64,
}

/// One ground-truth box.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Label {
    pub class: usize,
    pub bbox: NormBox,
}

/// One detection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Prediction {
    pub class: usize,
    pub bbox: NormBox,
    pub confidence: f64,
}

/// One image: its labels and predictions in file order (the order decides
/// ties, as it does in the reference implementations).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Image {
    pub name: String,
    pub labels: Vec<Label>,
    pub predictions: Vec<Prediction>,
}

/// Images in evaluation order: the order breaks ties in confidence across
/// images, exactly like image ids do in pycocotools. [`super::read_dataset`]
/// sorts them by file stem.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Dataset {
    pub images: Vec<Image>,
}

/// The class indices that occur in a dataset, each with a dense slot (its
/// rank), so that per-class work is sized by the classes present and not by
/// the largest index a file names.
pub(crate) struct ClassTable {
    pub classes: Vec<usize>,
    pub labels: Vec<usize>,
    pub predictions: Vec<usize>,
}

impl ClassTable {
    pub fn of(dataset: &Dataset) -> Self {
        let mut counts: BTreeMap<usize, (usize, usize)> = BTreeMap::new();
        for im in &dataset.images {
            for l in &im.labels {
                counts.entry(l.class).or_default().0 += 1;
            }
            for p in &im.predictions {
                counts.entry(p.class).or_default().1 += 1;
            }
        }
        ClassTable {
            classes: counts.keys().copied().collect(),
            labels: counts.values().map(|c| c.0).collect(),
            predictions: counts.values().map(|c| c.1).collect(),
        }
    }

    pub fn len(&self) -> usize {
        self.classes.len()
    }

    pub fn has_labels(&self) -> bool {
        self.labels.iter().any(|&n| n > 0)
    }

    /// The slot of a class of the dataset the table was built from.
    pub fn slot(&self, class: usize) -> usize {
        self.classes
            .binary_search(&class)
            .expect("every class of the dataset is in its table")
    }
}
