//! `asmc eval --model`: the detector runs over labelled images with the
//! method's protocol, then the predictions are evaluated.

mod common;

use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

/// Labels for the fixture frames: the fixture model puts one box of the
/// frame's class in each quadrant. Returns the classes that occur.
fn write_labels(labels: &Path) -> std::collections::BTreeSet<u64> {
    let expected = expected();
    std::fs::create_dir_all(labels).unwrap();
    let mut classes = std::collections::BTreeSet::new();
    for f in expected["frames"].as_array().unwrap() {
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
        std::fs::write(labels.join(format!("{}.txt", stem(f))), text).unwrap();
    }
    classes
}

fn expected() -> Value {
    let path = common::root().join("tests/fixtures/runtime/expected.json");
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

fn stem(frame: &Value) -> String {
    Path::new(frame["file"].as_str().unwrap())
        .file_stem()
        .unwrap()
        .to_string_lossy()
        .into_owned()
}

/// `asmc eval --model MODEL` over the fixture frames with these labels.
fn eval_fixture(model: &str, labels: &Path, extra: &[&str]) -> Output {
    let fixtures = common::root().join("tests/fixtures/runtime");
    Command::new(env!("CARGO_BIN_EXE_asmc"))
        .args(["eval", "--model"])
        .arg(fixtures.join(model))
        .arg("--tables")
        .arg(fixtures.join("runtime.json"))
        .arg("--images")
        .arg(fixtures.join("frames"))
        .arg("--labels")
        .arg(labels)
        .args(extra)
        .output()
        .unwrap()
}

fn succeeded(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

#[test]
fn a_detector_that_finds_every_labelled_box_scores_map_one() {
    let dir = tempfile::tempdir().unwrap();
    let labels = dir.path().join("labels");
    let classes = write_labels(&labels);
    let predictions = dir.path().join("predictions");
    let out = eval_fixture(
        "colour_yolo.onnx",
        &labels,
        &[
            "--format",
            "json",
            "--predictions",
            predictions.to_str().unwrap(),
        ],
    );
    let report = succeeded(&out);
    assert_eq!(report["convention"], "coco");
    assert_eq!(report["decoding"], "single-label");
    assert_eq!(report["state_aware"], false);
    assert!(
        (report["map50"].as_f64().unwrap() - 1.0).abs() < 1e-9,
        "{report}"
    );
    assert_eq!(report["per_class"].as_array().unwrap().len(), classes.len());
    // The predictions were kept where asked, one file per image.
    assert_eq!(
        std::fs::read_dir(&predictions).unwrap().count(),
        expected()["frames"].as_array().unwrap().len()
    );
}

#[test]
fn prev_state_all_evaluates_each_protocol_side_by_side() {
    let dir = tempfile::tempdir().unwrap();
    let labels = dir.path().join("labels");
    write_labels(&labels);
    let predictions = dir.path().join("predictions");
    let args = ["--prev-state", "all", "--predictions"];
    let out = eval_fixture(
        "colour_stateyolo.onnx",
        &labels,
        &[
            &args[..],
            &[predictions.to_str().unwrap(), "--format", "json"],
        ]
        .concat(),
    );
    let report = succeeded(&out);
    let protocols = report["protocols"].as_array().unwrap();
    let names: Vec<&str> = protocols
        .iter()
        .map(|p| p["prev_state"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["self", "predecessor", "none"]);
    assert!(protocols.iter().all(|p| p["state_aware"] == true));
    assert!(protocols.iter().all(|p| p["map50"].as_f64().is_some()));
    // Each protocol's predictions in a folder of its name.
    for name in names {
        assert!(predictions.join(name).join("000.txt").is_file(), "{name}");
    }
    // The table: one column pair per protocol, in the order asked.
    let out = eval_fixture(
        "colour_stateyolo.onnx",
        &labels,
        &["--prev-state", "none,self", "--multi-label"],
    );
    assert!(out.status.success());
    let table = String::from_utf8(out.stdout).unwrap();
    assert!(table.contains("multi-label decoding"), "{table}");
    let header = table
        .lines()
        .find(|l| l.starts_with("previous state"))
        .unwrap();
    assert!(header.find("none") < header.find("self"), "{table}");
    assert!(table.lines().last().unwrap().starts_with("all"), "{table}");
}

#[test]
fn a_model_without_a_previous_state_ignores_the_protocols_and_says_so() {
    let dir = tempfile::tempdir().unwrap();
    let labels = dir.path().join("labels");
    write_labels(&labels);
    let out = eval_fixture(
        "colour_yolo.onnx",
        &labels,
        &["--prev-state", "all", "--format", "json"],
    );
    let report = succeeded(&out);
    assert!(report["prev_state"].is_null(), "{report}");
    assert_eq!(report["state_aware"], false);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(
        stderr.contains("has no previous-state input: --prev-state does not apply"),
        "{stderr}"
    );
}

#[test]
fn a_given_sequence_must_name_every_image() {
    let dir = tempfile::tempdir().unwrap();
    let labels = dir.path().join("labels");
    write_labels(&labels);
    let seq = dir.path().join("seq.txt");
    let lines: String = expected()["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| format!("{} S0\n", stem(f)))
        .collect();
    std::fs::write(&seq, &lines).unwrap();
    let given = format!("labels:{}", seq.display());
    let out = eval_fixture(
        "colour_stateyolo.onnx",
        &labels,
        &["--prev-state", &given, "--format", "json"],
    );
    let report = succeeded(&out);
    assert_eq!(report["prev_state"], given);
    // Without the first image's line the run stops before the model loads.
    std::fs::write(&seq, lines.lines().skip(1).collect::<Vec<_>>().join("\n")).unwrap();
    let out = eval_fixture("colour_stateyolo.onnx", &labels, &["--prev-state", &given]);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(1), "{stderr}");
    assert!(
        stderr.contains("gives no previous state for image `000`"),
        "{stderr}"
    );
}

#[test]
fn unknown_protocols_and_protocols_without_a_model_are_usage_errors() {
    let out = eval_fixture(
        "colour_stateyolo.onnx",
        Path::new("x"),
        &["--prev-state", "previous"],
    );
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains("expected self, predecessor, none, labels:FILE or all"),
        "{stderr}"
    );
    for flag in [&["--prev-state", "none"][..], &["--multi-label"]] {
        let out = Command::new(env!("CARGO_BIN_EXE_asmc"))
            .args(["eval", "--labels", "x", "--predictions", "y"])
            .args(flag)
            .output()
            .unwrap();
        assert_eq!(out.status.code(), Some(2), "{flag:?}");
    }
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
