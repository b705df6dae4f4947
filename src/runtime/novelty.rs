//! Knowing when the detector does not know (docs/formats.md#the-embedding-output):
//! a model exported with `asmc-train --embedding` gives each frame an
//! embedding (the SupCon projection, unit length) beside its detections and
//! carries per-class statistics measured on validation images: each class's
//! mean embedding and one distance threshold. A detection whose frame lies
//! farther from its class's mean than the threshold looks like no state of
//! the graph; the tracker votes over such frames and reports `unmodelled`.

use super::tables::RuntimeTables;
use serde::Deserialize;

/// The ONNX `metadata_props` key `asmc-train --embedding` writes.
pub const METADATA_KEY: &str = "asmc_embedding";
/// The name of the embedding output.
pub const OUTPUT_NAME: &str = "embedding";
/// The `format` tag of the statistics this runtime reads.
pub const FORMAT: &str = "asmc-embedding/1";
/// How many known states an `unmodelled` event names as the nearest.
pub const NEAREST: usize = 3;
/// The longest embedding read; a projection of a YOLO neck is 256 to 512 wide.
const MAX_DIM: usize = 4096;

// Other keys (the calibration's description) are for people reading the model.
#[derive(Debug, Deserialize)]
struct StatsFile {
    format: String,
    metric: String,
    dim: usize,
    target_false_alarm: f64,
    threshold: f64,
    classes: Vec<ClassFile>,
}

#[derive(Debug, Deserialize)]
struct ClassFile {
    class: usize,
    state: String,
    images: u64,
    mean: Vec<f64>,
}

/// The per-class statistics of a model's embedding, checked against the
/// tables it runs with.
#[derive(Debug, Clone, PartialEq)]
pub struct EmbeddingStats {
    dim: usize,
    threshold: f32,
    target_false_alarm: f64,
    /// Unit mean embedding of each class with validation images, by class.
    means: Vec<Option<Vec<f32>>>,
}

/// How far one frame's embedding is from the known states.
#[derive(Debug, Clone, PartialEq)]
pub struct Novelty {
    /// Cosine distance to the detected class's mean; `None` when that
    /// class had no validation images, so nothing can be said.
    pub distance: Option<f32>,
    /// The distance is above the model's threshold.
    pub far: bool,
    /// The known states nearest to the frame, nearest first: (class, distance).
    pub nearest: Vec<(usize, f32)>,
}

impl EmbeddingStats {
    /// Parses the metadata value `text` for a model whose embedding output
    /// is `dim` wide (when its shape says), against `tables`.
    pub fn parse(
        text: &str,
        dim: Option<usize>,
        tables: &RuntimeTables,
    ) -> Result<EmbeddingStats, String> {
        let file: StatsFile = serde_json::from_str(text)
            .map_err(|e| format!("`{METADATA_KEY}` is not valid: {e}"))?;
        if file.format != FORMAT {
            return Err(format!(
                "`{METADATA_KEY}` has format `{}`; this asmc reads `{FORMAT}` (export the model again with this release's asmc-train)",
                file.format
            ));
        }
        if file.metric != "cosine" {
            return Err(format!(
                "`{METADATA_KEY}` uses the metric `{}`; only `cosine` is known",
                file.metric
            ));
        }
        if file.dim == 0 || file.dim > MAX_DIM {
            return Err(format!(
                "`{METADATA_KEY}` says the embedding has {} values; expected 1 to {MAX_DIM}",
                file.dim
            ));
        }
        if let Some(d) = dim.filter(|&d| d != file.dim) {
            return Err(format!(
                "the `{OUTPUT_NAME}` output has {d} values but `{METADATA_KEY}` describes {}",
                file.dim
            ));
        }
        if !(file.threshold.is_finite() && (0.0..=2.0).contains(&file.threshold)) {
            return Err(format!(
                "`{METADATA_KEY}` has the threshold {}; a cosine distance lies in 0..=2",
                file.threshold
            ));
        }
        let mut means = vec![None; tables.num_classes()];
        for c in &file.classes {
            let entry = tables.classes.get(c.class).ok_or_else(|| {
                format!(
                    "`{METADATA_KEY}` has statistics of class {}, but the tables have {} classes",
                    c.class,
                    tables.num_classes()
                )
            })?;
            if entry.state != c.state {
                return Err(format!(
                    "`{METADATA_KEY}` names class {} `{}`, the tables `{}`: the model was calibrated on another build",
                    c.class, c.state, entry.state
                ));
            }
            if c.mean.len() != file.dim {
                return Err(format!(
                    "`{METADATA_KEY}`: the mean of {} has {} values, not {}",
                    c.state,
                    c.mean.len(),
                    file.dim
                ));
            }
            let mean = unit(&c.mean).ok_or_else(|| {
                format!(
                    "`{METADATA_KEY}`: the mean of {} is not a finite, non-zero vector",
                    c.state
                )
            })?;
            if c.images == 0 {
                return Err(format!(
                    "`{METADATA_KEY}`: {} has a mean of no images",
                    c.state
                ));
            }
            if means[c.class].replace(mean).is_some() {
                return Err(format!("`{METADATA_KEY}` has class {} twice", c.class));
            }
        }
        if means.iter().all(Option::is_none) {
            return Err(format!("`{METADATA_KEY}` has statistics of no class"));
        }
        Ok(EmbeddingStats {
            dim: file.dim,
            threshold: file.threshold as f32,
            target_false_alarm: file.target_false_alarm,
            means,
        })
    }

    /// The embedding's width.
    pub fn dim(&self) -> usize {
        self.dim
    }

    /// The distance above which a detection looks like no known state.
    pub fn threshold(&self) -> f32 {
        self.threshold
    }

    /// The share of validation images above the threshold it was chosen for.
    pub fn target_false_alarm(&self) -> f64 {
        self.target_false_alarm
    }

    /// Classes with statistics.
    pub fn classes_known(&self) -> usize {
        self.means.iter().flatten().count()
    }

    /// How far `embedding` (one frame's, any length; it is normalised
    /// here) is from class `class` and the known states.
    pub fn judge(&self, embedding: &[f32], class: usize) -> Option<Novelty> {
        if embedding.len() != self.dim {
            return None;
        }
        let z = unit(&embedding.iter().map(|&v| f64::from(v)).collect::<Vec<_>>())?;
        let distance_to = |mean: &[f32]| 1.0 - z.iter().zip(mean).map(|(a, b)| a * b).sum::<f32>();
        let mut nearest: Vec<(usize, f32)> = self
            .means
            .iter()
            .enumerate()
            .filter_map(|(c, m)| m.as_deref().map(|m| (c, distance_to(m))))
            .collect();
        nearest.sort_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)));
        nearest.truncate(NEAREST);
        let distance = self
            .means
            .get(class)
            .and_then(|m| m.as_deref())
            .map(distance_to);
        Some(Novelty {
            distance,
            far: distance.is_some_and(|d| d > self.threshold),
            nearest,
        })
    }
}

/// `v` scaled to unit length, or `None` for a zero or non-finite vector.
fn unit(v: &[f64]) -> Option<Vec<f32>> {
    let norm = v.iter().map(|x| x * x).sum::<f64>().sqrt();
    (norm.is_finite() && norm > 0.0).then(|| v.iter().map(|x| (x / norm) as f32).collect())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tables() -> RuntimeTables {
        RuntimeTables::load(std::path::Path::new(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/tests/fixtures/runtime/runtime.json"
        )))
        .expect("fixture tables")
    }

    fn stats(classes: &str) -> String {
        format!(
            r#"{{"format": "asmc-embedding/1", "metric": "cosine", "dim": 2, "target_false_alarm": 0.05,
                 "threshold": 0.1, "calibration": {{"split": "val", "images": 4}}, "classes": [{classes}]}}"#
        )
    }

    #[test]
    fn a_frame_far_from_its_class_is_judged_far_with_the_nearest_states() {
        let s = EmbeddingStats::parse(
            &stats(
                r#"{"class": 0, "state": "S0", "images": 2, "mean": [2.0, 0.0]},
                   {"class": 1, "state": "S1", "images": 2, "mean": [0.0, 1.0]}"#,
            ),
            Some(2),
            &tables(),
        )
        .expect("valid");
        assert_eq!(s.classes_known(), 2);
        let near = s.judge(&[1.0, 0.1], 0).expect("judged");
        assert!(!near.far, "{near:?}");
        // 45 degrees off S0's mean: 1 - cos 45° = 0.2929 > 0.1.
        let far = s.judge(&[1.0, 1.0], 0).expect("judged");
        assert!(far.far);
        assert!((far.distance.unwrap() - 0.292_893).abs() < 1e-5, "{far:?}");
        assert_eq!(far.nearest.len(), 2);
        // A class without statistics cannot be judged far.
        let unjudged = s.judge(&[1.0, 1.0], 2).expect("judged");
        assert_eq!((unjudged.distance, unjudged.far), (None, false));
        assert_eq!(unjudged.nearest[0].0, 0, "ties go to the lower class");
        assert!(s.judge(&[1.0], 0).is_none(), "a wrong width is not judged");
    }

    #[test]
    fn statistics_of_another_build_or_shape_are_refused() {
        let t = tables();
        let err = EmbeddingStats::parse(
            &stats(r#"{"class": 0, "state": "S9", "images": 1, "mean": [1.0, 0.0]}"#),
            Some(2),
            &t,
        )
        .unwrap_err();
        assert!(err.contains("another build"), "{err}");
        let err = EmbeddingStats::parse(
            &stats(r#"{"class": 0, "state": "S0", "images": 1, "mean": [1.0, 0.0]}"#),
            Some(3),
            &t,
        )
        .unwrap_err();
        assert!(err.contains("has 3 values"), "{err}");
        let err = EmbeddingStats::parse(
            &stats(r#"{"class": 40, "state": "S0", "images": 1, "mean": [1.0, 0.0]}"#),
            None,
            &t,
        )
        .unwrap_err();
        assert!(err.contains("class 40"), "{err}");
        let err = EmbeddingStats::parse(
            &stats(r#"{"class": 0, "state": "S0", "images": 1, "mean": [0.0, 0.0]}"#),
            None,
            &t,
        )
        .unwrap_err();
        assert!(err.contains("non-zero"), "{err}");
        assert!(EmbeddingStats::parse(&stats(""), None, &t)
            .unwrap_err()
            .contains("no class"));
        assert!(EmbeddingStats::parse("{", None, &t)
            .unwrap_err()
            .contains("not valid"));
    }
}
