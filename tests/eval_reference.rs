//! asmc eval against reference numbers from pycocotools and from a numpy
//! port of the YOLO validators' ap_per_class, on the datasets that
//! tools/eval_reference.py generated into tests/fixtures/eval/.

use std::fs;
use std::path::{Path, PathBuf};

use asmc::eval::{evaluate, Convention, EvalReport};
use serde_json::Value;

const TOLERANCE: f64 = 1e-6;

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/eval")
}

fn datasets() -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = fs::read_dir(fixtures())
        .expect("tests/fixtures/eval exists")
        .map(|e| e.expect("readable entry").path())
        .filter(|p| p.join("reference.json").is_file())
        .collect();
    dirs.sort();
    dirs
}

fn reference(dir: &Path) -> Value {
    let text = fs::read_to_string(dir.join("reference.json")).expect("reference.json");
    serde_json::from_str(&text).expect("reference.json is JSON")
}

fn num(v: &Value) -> f64 {
    v.as_f64().expect("a number")
}

/// Compares one report to its reference and returns the largest absolute
/// difference over every AP in it.
fn compare(name: &str, report: &EvalReport, expected: &Value, images: usize) -> f64 {
    let mut worst = 0.0_f64;
    let mut check = |what: String, got: f64, want: f64| {
        let diff = (got - want).abs();
        assert!(
            diff <= TOLERANCE,
            "{name} {}: {what} = {got}, reference {want} (diff {diff:e})",
            report.convention
        );
        worst = worst.max(diff);
    };
    check("map50".into(), report.map50, num(&expected["map50"]));
    check(
        "map50_95".into(),
        report.map50_95,
        num(&expected["map50_95"]),
    );
    let rows = expected["per_class"].as_array().expect("per_class");
    assert_eq!(
        report.per_class.iter().map(|c| c.class).collect::<Vec<_>>(),
        rows.iter()
            .map(|r| num(&r["class"]) as usize)
            .collect::<Vec<_>>(),
        "{name} {}: classes",
        report.convention
    );
    for (got, want) in report.per_class.iter().zip(rows) {
        check(
            format!("class {} ap50", got.class),
            got.ap50,
            num(&want["ap50"]),
        );
        check(
            format!("class {} ap50_95", got.class),
            got.ap50_95,
            num(&want["ap50_95"]),
        );
        assert_eq!(
            got.labels,
            num(&want["labels"]) as usize,
            "{name}: labels of {}",
            got.class
        );
        assert_eq!(
            got.predictions,
            num(&want["predictions"]) as usize,
            "{name}: predictions of {}",
            got.class
        );
    }
    assert_eq!(report.images, images, "{name}: images");
    worst
}

fn run(convention: Convention) -> f64 {
    let dirs = datasets();
    assert!(
        dirs.len() >= 4,
        "expected the generated fixture datasets, found {dirs:?}"
    );
    let mut worst = 0.0_f64;
    for dir in dirs {
        let name = dir
            .file_name()
            .expect("dir name")
            .to_string_lossy()
            .into_owned();
        let expected = reference(&dir);
        let report = evaluate(
            &dir.join("labels"),
            &dir.join("predictions"),
            convention,
            None,
        )
        .unwrap_or_else(|e| panic!("{name}: {e}"));
        let images = num(&expected["images"]) as usize;
        let diff = compare(&name, &report, &expected[convention.as_str()], images);
        eprintln!("{name} {convention}: worst |asmc - reference| = {diff:e}");
        worst = worst.max(diff);
    }
    eprintln!("{convention}: worst over all datasets = {worst:e}");
    worst
}

#[test]
fn coco_matches_pycocotools() {
    run(Convention::Coco);
}

#[test]
fn yolo_matches_ap_per_class() {
    run(Convention::Yolo);
}

#[test]
fn edge_cases_cover_what_issue_7_names() {
    let dir = fixtures().join("edge_cases");
    for stem in [
        "bg_empty_label_file",
        "duplicate_predictions",
        "duplicate_labels",
        "ties_1",
        "class_never_predicted",
        "more_than_max_dets",
    ] {
        assert!(
            dir.join("predictions")
                .join(format!("{stem}.txt"))
                .is_file(),
            "{stem}"
        );
    }
    assert!(
        fs::read_to_string(dir.join("labels/bg_empty_label_file.txt"))
            .expect("file")
            .trim()
            .is_empty()
    );
    // Class 3 has labels but no prediction; class 4 has predictions only and
    // so is absent from both conventions' per-class lists.
    let expected = reference(&dir);
    for conv in ["coco", "yolo"] {
        let rows = expected[conv]["per_class"].as_array().expect("rows");
        let c3 = rows
            .iter()
            .find(|r| r["class"] == 3)
            .expect("class 3 listed");
        assert_eq!(c3["predictions"], 0);
        assert_eq!(c3["ap50"], 0.0);
        assert!(rows.iter().all(|r| r["class"] != 4));
    }
}

#[test]
fn threshold_grids_equal_numpy() {
    let expected = reference(&fixtures().join("edge_cases"));
    let iou: Vec<f64> = expected["coco"]["iou_thresholds"]
        .as_array()
        .expect("iou thresholds")
        .iter()
        .map(num)
        .collect();
    let rec: Vec<f64> = expected["coco"]["recall_thresholds"]
        .as_array()
        .expect("recall thresholds")
        .iter()
        .map(num)
        .collect();
    assert_eq!(iou.len(), 10);
    assert_eq!(rec.len(), 101);
    // The grids are private; their effect shows in the reports above. Here
    // the reference grid is pinned to numpy's rounding.
    assert_eq!(iou[8], 0.8999999999999999);
    assert_eq!(rec[100], 1.0);
}

#[test]
fn names_and_class_range_come_from_the_class_list() {
    let dir = fixtures().join("random_small");
    let names: Vec<String> = (0..4).map(|i| format!("S{i}")).collect();
    let report = evaluate(
        &dir.join("labels"),
        &dir.join("predictions"),
        Convention::Coco,
        Some(&names),
    )
    .expect("4 classes");
    assert!(report
        .per_class
        .iter()
        .all(|c| c.name.as_deref() == Some(&*format!("S{}", c.class))));
    let err = evaluate(
        &dir.join("labels"),
        &dir.join("predictions"),
        Convention::Coco,
        Some(&names[..2]),
    )
    .expect_err("class 2 and 3 are out of range");
    assert!(err.to_string().contains("out of range"), "{err}");
}
