//! The in-memory form of a labelled, predicted image set.
//!
//! Coordinates stay exactly as read (normalised `cx cy w h`); each
//! convention derives its own box form from them with the same arithmetic as
//! the reference implementation, so that IoUs agree to the last bit.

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

impl Dataset {
    /// One past the highest class index that occurs in labels or predictions.
    pub fn class_bound(&self) -> usize {
        self.images
            .iter()
            .flat_map(|im| {
                im.labels
                    .iter()
                    .map(|l| l.class)
                    .chain(im.predictions.iter().map(|p| p.class))
            })
            .max()
            .map_or(0, |c| c + 1)
    }

    /// Ground-truth and prediction counts per class index, up to `bound`.
    pub fn class_counts(&self, bound: usize) -> (Vec<usize>, Vec<usize>) {
        let mut labels = vec![0; bound];
        let mut predictions = vec![0; bound];
        for im in &self.images {
            for l in &im.labels {
                labels[l.class] += 1;
            }
            for p in &im.predictions {
                predictions[p.class] += 1;
            }
        }
        (labels, predictions)
    }
}
