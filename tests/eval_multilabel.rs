//! `asmc eval --model --multi-label` against ultralytics on the same raw
//! detector outputs: tests/fixtures/multilabel holds a lookup model that
//! returns fixed outputs per image, and reference.json what ultralytics'
//! `non_max_suppression(multi_label=True)` and its validator's metrics make
//! of them (tools/multilabel_reference.py wrote both).

mod common;

use serde_json::Value;
use std::path::PathBuf;
use std::process::Command;

/// The bound; the numbers agree far closer (see the reference
/// script: boxes and scores are exact in float32 on both sides).
const TOLERANCE: f64 = 1e-4;

fn fixture() -> PathBuf {
    common::root().join("tests/fixtures/multilabel")
}

fn reference() -> Value {
    let text = std::fs::read_to_string(fixture().join("reference.json")).expect("reference");
    serde_json::from_str(&text).expect("reference.json is JSON")
}

/// `asmc eval --convention yolo` of the fixture, decoded as asked.
fn eval(extra: &[&str]) -> Value {
    let dir = fixture();
    let out = common::asmc_ok(
        Command::new(env!("CARGO_BIN_EXE_asmc"))
            .args(["eval", "--format", "json", "--convention", "yolo"])
            .args(["--conf", "0.001", "--iou", "0.7"])
            .arg("--model")
            .arg(dir.join("model.onnx"))
            .arg("--tables")
            .arg(dir.join("runtime.json"))
            .arg("--images")
            .arg(dir.join("images"))
            .arg("--labels")
            .arg(dir.join("labels"))
            .args(extra),
    );
    serde_json::from_slice(&out.stdout).expect("JSON report")
}

/// The largest difference over mAP50, mAP50-95 and every class's APs.
fn worst_difference(got: &Value, want: &Value) -> f64 {
    let num = |v: &Value| v.as_f64().expect("a number");
    let mut worst = 0.0_f64;
    for key in ["map50", "map50_95"] {
        worst = worst.max((num(&got[key]) - num(&want[key])).abs());
    }
    let (g, w) = (
        got["per_class"].as_array().expect("per_class"),
        want["per_class"].as_array().expect("per_class"),
    );
    assert_eq!(g.len(), w.len(), "classes: {got} vs {want}");
    for (g, w) in g.iter().zip(w) {
        assert_eq!(g["class"], w["class"]);
        for key in ["ap50", "ap50_95"] {
            worst = worst.max((num(&g[key]) - num(&w[key])).abs());
        }
    }
    worst
}

#[test]
fn multi_label_map_equals_ultralytics_validator() {
    let reference = reference();
    let got = eval(&["--multi-label"]);
    assert_eq!(got["decoding"], "multi-label");
    assert_eq!(got["state_aware"], false);
    let run = &reference["multi_label"];
    // Both validators agree on this data (the script checks it); asmc's
    // `yolo` convention is the YOLOv9 one.
    for validator in ["ultralytics_validator", "yolov9_validator"] {
        let diff = worst_difference(&got, &run[validator]);
        assert!(diff <= TOLERANCE, "{validator}: off by {diff:e}\n{got}");
    }
    let predictions: u64 = got["per_class"]
        .as_array()
        .expect("classes")
        .iter()
        .map(|c| c["predictions"].as_u64().expect("count"))
        .sum();
    // Every class of this fixture has labels: the counts cover every box.
    assert_eq!(Some(predictions), run["predictions"].as_u64());
}

#[test]
fn single_label_is_the_default_and_scores_lower_here() {
    let reference = reference();
    let got = eval(&[]);
    assert_eq!(got["decoding"], "single-label");
    let diff = worst_difference(&got, &reference["single_label"]["yolov9_validator"]);
    assert!(diff <= TOLERANCE, "off by {diff:e}\n{got}");
    let multi = reference["multi_label"]["yolov9_validator"]["map50"]
        .as_f64()
        .expect("map50");
    assert!(got["map50"].as_f64().expect("map50") < multi, "{got}");
}
