//! `asmc eval --model`: the detector runs over labelled images with the
//! method's protocol, then the predictions are evaluated.

mod common;

use serde_json::Value;
use std::process::Command;

#[test]
fn a_detector_that_finds_every_labelled_box_scores_map_one() {
    let root = common::root();
    let fixtures = root.join("tests/fixtures/runtime");
    let expected: Value =
        serde_json::from_str(&std::fs::read_to_string(fixtures.join("expected.json")).unwrap())
            .unwrap();
    let dir = tempfile::tempdir().unwrap();
    let labels = dir.path().join("labels");
    std::fs::create_dir_all(&labels).unwrap();
    // The fixture model puts one box of the frame's class in each quadrant.
    let mut classes = std::collections::BTreeSet::new();
    for f in expected["frames"].as_array().unwrap() {
        let stem = std::path::Path::new(f["file"].as_str().unwrap())
            .file_stem()
            .unwrap()
            .to_string_lossy()
            .into_owned();
        let text = match f["class"].as_u64() {
            Some(c) => {
                classes.insert(c);
                ["0.25 0.25", "0.75 0.25", "0.25 0.75", "0.75 0.75"]
                    .iter()
                    .map(|xy| format!("{c} {xy} 0.5 0.5\n"))
                    .collect()
            }
            None => String::new(),
        };
        std::fs::write(labels.join(format!("{stem}.txt")), text).unwrap();
    }
    let predictions = dir.path().join("predictions");
    let out = Command::new(env!("CARGO_BIN_EXE_asmc"))
        .args(["eval", "--format", "json", "--model"])
        .arg(fixtures.join("colour_yolo.onnx"))
        .arg("--tables")
        .arg(fixtures.join("runtime.json"))
        .arg("--images")
        .arg(fixtures.join("frames"))
        .arg("--labels")
        .arg(&labels)
        .arg("--predictions")
        .arg(&predictions)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let report: Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(report["convention"], "coco");
    assert!(
        (report["map50"].as_f64().unwrap() - 1.0).abs() < 1e-9,
        "{report}"
    );
    assert_eq!(report["per_class"].as_array().unwrap().len(), classes.len());
    // The predictions were kept where asked, one file per image.
    assert_eq!(
        std::fs::read_dir(&predictions).unwrap().count(),
        expected["frames"].as_array().unwrap().len()
    );
}

#[test]
fn eval_needs_predictions_or_a_model() {
    let out = Command::new(env!("CARGO_BIN_EXE_asmc"))
        .args(["eval", "--labels", "x"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn tables_of_another_format_version_are_refused_with_the_reason() {
    // `asmc eval` reads the tables with the runtime's loader: the version
    // check and the validation apply, as they do for `asmc run`.
    let fixtures = common::root().join("tests/fixtures/runtime");
    let text = std::fs::read_to_string(fixtures.join("runtime.json")).unwrap();
    let mut tables: Value = serde_json::from_str(&text).unwrap();
    tables["format"] = "asmc-runtime/99".into();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("runtime.json");
    std::fs::write(&path, tables.to_string()).unwrap();
    std::fs::create_dir_all(dir.path().join("labels")).unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_asmc"))
        .args(["eval", "--model"])
        .arg(fixtures.join("colour_yolo.onnx"))
        .arg("--tables")
        .arg(&path)
        .arg("--images")
        .arg(fixtures.join("frames"))
        .arg("--labels")
        .arg(dir.path().join("labels"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("format is `asmc-runtime/99` but this asmc reads `asmc-runtime/1`"),
        "{stderr}"
    );
}
