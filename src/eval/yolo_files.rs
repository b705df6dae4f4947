//! Reading YOLO text files: one `STEM.txt` per image, labels `cls cx cy w h`
//! and predictions `cls cx cy w h conf`, all normalised to 0..1.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use rayon::prelude::*;

use super::dataset::{Dataset, Image, Label, NormBox, Prediction};
use super::error::EvalError;

/// Reads a label folder and a prediction folder into a [`Dataset`].
///
/// Images are the union of the two folders' stems, sorted: an image without
/// a label file is a background image (as in YOLO datasets) and one without a
/// prediction file has no detections. `num_classes`, when known, turns a
/// class index at or above it into an error instead of a silent extra class.
pub fn read_dataset(
    labels_dir: &Path,
    predictions_dir: &Path,
    num_classes: Option<usize>,
) -> Result<Dataset, EvalError> {
    read_folders(labels_dir, Some(predictions_dir), num_classes)
}

/// [`read_dataset`], with no predictions when `predictions_dir` is `None`.
pub fn read_folders(
    labels_dir: &Path,
    predictions_dir: Option<&Path>,
    num_classes: Option<usize>,
) -> Result<Dataset, EvalError> {
    let labels = list_txt_files(labels_dir, "labels")?;
    let predictions = match predictions_dir {
        Some(dir) => list_txt_files(dir, "predictions")?,
        None => BTreeMap::new(),
    };
    let mut stems: Vec<&String> = labels.keys().chain(predictions.keys()).collect();
    stems.sort();
    stems.dedup();

    let images = stems
        .par_iter()
        .map(|stem| {
            let labels = match labels.get(*stem) {
                Some(path) => read_label_file(path, num_classes)?
                    .into_iter()
                    .map(|(_, label)| label)
                    .collect(),
                None => Vec::new(),
            };
            let predictions = match predictions.get(*stem) {
                Some(path) => parse_file(path, num_classes, Kind::Prediction)?
                    .into_iter()
                    .map(|(_, r)| Prediction {
                        class: r.class,
                        bbox: r.bbox,
                        confidence: r.confidence,
                    })
                    .collect(),
                None => Vec::new(),
            };
            Ok(Image {
                name: (*stem).clone(),
                labels,
                predictions,
            })
        })
        .collect::<Result<Vec<_>, EvalError>>()?;
    Ok(Dataset { images })
}

/// One label file's boxes, each with its 1-based line number.
pub(super) fn read_label_file(
    path: &Path,
    num_classes: Option<usize>,
) -> Result<Vec<(usize, Label)>, EvalError> {
    Ok(parse_file(path, num_classes, Kind::Label)?
        .into_iter()
        .map(|(line, r)| {
            let label = Label {
                class: r.class,
                bbox: r.bbox,
            };
            (line, label)
        })
        .collect())
}

pub(super) fn list_txt_files(
    dir: &Path,
    what: &'static str,
) -> Result<BTreeMap<String, PathBuf>, EvalError> {
    if !dir.is_dir() {
        return Err(EvalError::MissingFolder {
            what,
            path: dir.to_path_buf(),
        });
    }
    let io = |source| EvalError::Io {
        path: dir.to_path_buf(),
        source,
    };
    let mut files = BTreeMap::new();
    for entry in fs::read_dir(dir).map_err(io)? {
        let path = entry.map_err(io)?.path();
        if path.extension().is_some_and(|e| e == "txt") && path.is_file() {
            if let Some(stem) = path.file_stem() {
                files.insert(stem.to_string_lossy().into_owned(), path);
            }
        }
    }
    Ok(files)
}

#[derive(Clone, Copy, PartialEq)]
enum Kind {
    Label,
    Prediction,
}

struct Row {
    class: usize,
    bbox: NormBox,
    confidence: f64,
}

/// The file's rows, each with its 1-based line number.
fn parse_file(
    path: &Path,
    num_classes: Option<usize>,
    kind: Kind,
) -> Result<Vec<(usize, Row)>, EvalError> {
    let text = fs::read_to_string(path).map_err(|source| EvalError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    let mut rows = Vec::new();
    for (index, line) in text.lines().enumerate() {
        let fields: Vec<&str> = line.split_whitespace().collect();
        if fields.is_empty() {
            continue;
        }
        let row = parse_row(&fields, num_classes, kind).map_err(|e| e.at(path, index + 1))?;
        rows.push((index + 1, row));
    }
    Ok(rows)
}

/// A line-level problem, located later by [`RowError::at`].
enum RowError {
    Parse(String),
    ClassOutOfRange { class: usize, num_classes: usize },
    OutOfUnitRange { field: &'static str, value: f64 },
}

impl RowError {
    fn at(self, path: &Path, line: usize) -> EvalError {
        let path = path.to_path_buf();
        match self {
            RowError::Parse(message) => EvalError::Parse {
                path,
                line,
                message,
            },
            RowError::ClassOutOfRange { class, num_classes } => EvalError::ClassOutOfRange {
                path,
                line,
                class,
                num_classes,
            },
            RowError::OutOfUnitRange { field, value } => EvalError::OutOfUnitRange {
                path,
                line,
                field,
                value,
            },
        }
    }
}

const LABEL_FIELDS: [&str; 5] = ["class", "cx", "cy", "w", "h"];
const PREDICTION_FIELDS: [&str; 6] = ["class", "cx", "cy", "w", "h", "conf"];

fn parse_row(fields: &[&str], num_classes: Option<usize>, kind: Kind) -> Result<Row, RowError> {
    let names: &[&'static str] = match kind {
        Kind::Label => &LABEL_FIELDS,
        Kind::Prediction => &PREDICTION_FIELDS,
    };
    if fields.len() != names.len() {
        return Err(RowError::Parse(format!(
            "expected {} fields `{}`, found {}",
            names.len(),
            names.join(" "),
            fields.len()
        )));
    }
    let class = parse_class(fields[0])?;
    if let Some(n) = num_classes {
        if class >= n {
            return Err(RowError::ClassOutOfRange {
                class,
                num_classes: n,
            });
        }
    }
    let mut values = [0.0; 5];
    for (slot, (text, name)) in values.iter_mut().zip(fields[1..].iter().zip(&names[1..])) {
        let value: f64 = text
            .parse()
            .ok()
            .filter(|v: &f64| v.is_finite())
            .ok_or_else(|| RowError::Parse(format!("`{text}` is not a number ({name})")))?;
        if !(0.0..=1.0).contains(&value) {
            return Err(RowError::OutOfUnitRange { field: name, value });
        }
        *slot = value;
    }
    Ok(Row {
        class,
        bbox: NormBox {
            cx: values[0],
            cy: values[1],
            w: values[2],
            h: values[3],
        },
        confidence: values[4],
    })
}

/// Class indices are integers, but some exporters write them as `3.0`.
fn parse_class(text: &str) -> Result<usize, RowError> {
    if let Ok(class) = text.parse::<usize>() {
        return Ok(class);
    }
    match text.parse::<f64>() {
        Ok(v) if v.is_finite() && v >= 0.0 && v.fract() == 0.0 && v < u32::MAX as f64 => {
            Ok(v as usize)
        }
        _ => Err(RowError::Parse(format!(
            "`{text}` is not a class index (a non-negative integer)"
        ))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) {
        fs::write(dir.join(name), text).expect("write fixture");
    }

    fn dirs() -> (tempfile::TempDir, PathBuf, PathBuf) {
        let root = tempfile::tempdir().expect("tempdir");
        let l = root.path().join("labels");
        let p = root.path().join("preds");
        fs::create_dir(&l).expect("mkdir");
        fs::create_dir(&p).expect("mkdir");
        (root, l, p)
    }

    #[test]
    fn reads_union_of_stems_sorted_in_file_order() {
        let (_root, l, p) = dirs();
        write(&l, "b.txt", "1 0.5 0.5 0.2 0.2\n\n0 0.1 0.1 0.1 0.1\r\n");
        write(&p, "a.txt", "2 0.5 0.5 0.2 0.2 0.9\n");
        write(&p, "b.txt", "1.0 0.5 0.5 0.2 0.2 0.25\n");
        write(&l, "notes.md", "ignored");
        let ds = read_dataset(&l, &p, None).expect("reads");
        let names: Vec<_> = ds.images.iter().map(|i| i.name.as_str()).collect();
        assert_eq!(names, ["a", "b"]);
        assert!(ds.images[0].labels.is_empty());
        assert_eq!(ds.images[0].predictions[0].class, 2);
        assert_eq!(ds.images[1].labels.len(), 2);
        assert_eq!(ds.images[1].labels[1].class, 0);
        assert_eq!(ds.images[1].predictions[0].class, 1);
        assert_eq!(ds.images[1].predictions[0].confidence, 0.25);
    }

    #[test]
    fn missing_folder_is_named() {
        let (_root, l, _p) = dirs();
        let err = read_dataset(&l, Path::new("/nonexistent/preds"), None).unwrap_err();
        assert!(matches!(
            err,
            EvalError::MissingFolder {
                what: "predictions",
                ..
            }
        ));
        assert!(err.to_string().contains("/nonexistent/preds"));
    }

    #[test]
    fn bad_line_reports_file_and_line() {
        let (_root, l, p) = dirs();
        write(&l, "x.txt", "0 0.5 0.5 0.2 0.2\n0 0.5 abc 0.2 0.2\n");
        let err = read_dataset(&l, &p, None).unwrap_err();
        let text = err.to_string();
        assert!(text.contains("x.txt:2:"), "{text}");
        assert!(text.contains("`abc` is not a number (cy)"), "{text}");
    }

    #[test]
    fn wrong_field_count_is_an_error() {
        let (_root, l, p) = dirs();
        write(&p, "x.txt", "0 0.5 0.5 0.2 0.2\n");
        let text = read_dataset(&l, &p, None).unwrap_err().to_string();
        assert!(text.contains("x.txt:1: expected 6 fields"), "{text}");
    }

    #[test]
    fn box_outside_unit_range_is_an_error() {
        let (_root, l, p) = dirs();
        write(&l, "x.txt", "0 0.5 0.5 1.2 0.2\n");
        let err = read_dataset(&l, &p, None).unwrap_err();
        assert!(matches!(
            err,
            EvalError::OutOfUnitRange {
                field: "w",
                line: 1,
                ..
            }
        ));
    }

    #[test]
    fn class_out_of_range_given_a_class_count() {
        let (_root, l, p) = dirs();
        write(&l, "x.txt", "0 0.5 0.5 0.2 0.2\n3 0.5 0.5 0.2 0.2\n");
        assert!(read_dataset(&l, &p, None).is_ok());
        let err = read_dataset(&l, &p, Some(3)).unwrap_err();
        assert!(matches!(
            err,
            EvalError::ClassOutOfRange {
                class: 3,
                num_classes: 3,
                line: 2,
                ..
            }
        ));
    }

    #[test]
    fn negative_or_fractional_class_is_an_error() {
        let (_root, l, p) = dirs();
        write(&l, "x.txt", "-1 0.5 0.5 0.2 0.2\n");
        assert!(matches!(
            read_dataset(&l, &p, None),
            Err(EvalError::Parse { .. })
        ));
        write(&l, "x.txt", "1.5 0.5 0.5 0.2 0.2\n");
        assert!(matches!(
            read_dataset(&l, &p, None),
            Err(EvalError::Parse { .. })
        ));
    }

    #[test]
    fn non_finite_values_are_rejected() {
        let (_root, l, p) = dirs();
        write(&p, "x.txt", "0 0.5 0.5 0.2 0.2 NaN\n");
        assert!(matches!(
            read_dataset(&l, &p, None),
            Err(EvalError::Parse { .. })
        ));
    }
}
