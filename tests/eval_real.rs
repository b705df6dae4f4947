//! `asmc eval --real REAL`: the real-image layout's test split
//! (docs/formats.md, "Real images") is scored with the model and reported
//! apart from the synthetic test set, its class numbers read through
//! data.yaml's state ids; what does not fit the build is an error that
//! says where.

mod common;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

/// The fixture model's boxes of a frame: one per quadrant.
const QUADRANTS: [&str; 4] = ["0.25 0.25", "0.75 0.25", "0.25 0.75", "0.75 0.75"];

fn fixtures() -> PathBuf {
    common::root().join("tests/fixtures/runtime")
}

/// The fixture frames and the class each shows (`None`: no box).
fn frames() -> Vec<(String, Option<u64>)> {
    let text = std::fs::read_to_string(fixtures().join("expected.json")).unwrap();
    let expected: Value = serde_json::from_str(&text).unwrap();
    expected["frames"]
        .as_array()
        .unwrap()
        .iter()
        .map(|f| {
            let stem = Path::new(f["file"].as_str().unwrap())
                .file_stem()
                .unwrap()
                .to_string_lossy()
                .into_owned();
            (stem, f["class"].as_u64())
        })
        .collect()
}

fn label_text(class: Option<u64>) -> String {
    class.map_or_else(String::new, |c| {
        QUADRANTS
            .iter()
            .map(|xy| format!("{c} {xy} 0.5 0.5\n"))
            .collect()
    })
}

/// Labels of every fixture frame in the build's class indices.
fn write_synthetic_labels(dir: &Path) {
    std::fs::create_dir_all(dir).unwrap();
    for (stem, class) in frames() {
        std::fs::write(dir.join(format!("{stem}.txt")), label_text(class)).unwrap();
    }
}

/// Build class index -> the number data.yaml gives it: `names: {0: E0, 1:
/// S0, 2: S1, 3: S2, 4: S3}`, so that no number means its index.
const DATA_YAML: &str =
    "# classes by state id\nnames:\n  0: E0\n  1: S0\n  2: S1\n  3: S2\n  4: S3\n";

fn number_of(index: u64) -> u64 {
    (index + 1) % 5
}

/// A real-image folder of the first `n` fixture frames, labelled through
/// [`DATA_YAML`]; the last frame's boxes are given the first frame's
/// state (for `n` = 4 or more, one the model disagrees with). Also returns
/// the same labels in the build's class indices.
fn write_real(root: &Path, n: usize) -> (PathBuf, PathBuf) {
    let real = root.join("real");
    let images = real.join("images/test");
    let labels = real.join("labels/test");
    let indexed = root.join("indexed-labels");
    for dir in [&images, &labels, &indexed] {
        std::fs::create_dir_all(dir).unwrap();
    }
    std::fs::write(real.join("data.yaml"), DATA_YAML).unwrap();
    let chosen: Vec<(String, Option<u64>)> = frames().into_iter().take(n).collect();
    for (k, (stem, class)) in chosen.iter().enumerate() {
        let class = if k + 1 == n { chosen[0].1 } else { *class };
        let png = format!("{stem}.png");
        std::fs::copy(fixtures().join("frames").join(&png), images.join(&png)).unwrap();
        let txt = format!("{stem}.txt");
        std::fs::write(labels.join(&txt), label_text(class.map(number_of))).unwrap();
        std::fs::write(indexed.join(&txt), label_text(class)).unwrap();
    }
    (real, indexed)
}

/// `asmc eval` of the fixture `model` with these folders (`("--images",
/// dir)`) and other flags.
fn asmc_eval(model: &str, folders: &[(&str, &Path)], flags: &[&str]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_asmc"));
    cmd.args(["eval", "--model"])
        .arg(fixtures().join(model))
        .arg("--tables")
        .arg(fixtures().join("runtime.json"));
    for (flag, dir) in folders {
        cmd.arg(flag).arg(dir);
    }
    cmd.args(flags).output().unwrap()
}

/// The error of `asmc eval --real REAL` alone, which must exit with `code`.
fn real_error(real: &Path, code: i32) -> String {
    failure(
        &asmc_eval("colour_yolo.onnx", &[("--real", real)], &[]),
        code,
    )
}

fn json_of(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

fn failure(out: &Output, code: i32) -> String {
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(code), "{stderr}");
    assert!(out.stdout.is_empty(), "no report on an error");
    stderr
}

#[test]
fn the_real_test_set_is_scored_apart_from_the_synthetic_one() {
    let dir = tempfile::tempdir().unwrap();
    let synthetic = dir.path().join("labels");
    write_synthetic_labels(&synthetic);
    let (real, indexed) = write_real(dir.path(), 6);
    let frames_dir = fixtures().join("frames");
    let json = ["--format", "json"];
    let folders = [
        ("--images", frames_dir.as_path()),
        ("--labels", &synthetic),
        ("--real", &real),
    ];
    let both = json_of(&asmc_eval("colour_yolo.onnx", &folders, &json));
    // Each set's figures are those of an evaluation of that set alone:
    // the real labels read through data.yaml's state ids score as the
    // same labels written in class indices.
    let alone = |images_dir: &Path, labels_dir: &Path| {
        let folders = [("--images", images_dir), ("--labels", labels_dir)];
        json_of(&asmc_eval("colour_yolo.onnx", &folders, &json))
    };
    assert_eq!(both["synthetic"], alone(&frames_dir, &synthetic));
    assert_eq!(both["real"], alone(&real.join("images/test"), &indexed));
    assert_eq!(both["synthetic"]["images"], frames().len());
    assert_eq!(both["real"]["images"], 6);
    assert_eq!(both["synthetic"]["map50"], 1.0);
    let real_map = both["real"]["map50"].as_f64().unwrap();
    assert!(real_map < 1.0, "the mislabelled frame counts: {real_map}");
    let names: Vec<&str> = both["real"]["per_class"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| c["name"].as_str().unwrap())
        .collect();
    assert_eq!(names, ["start", "wrong_location(red)"]);

    // The table: a section per set, the synthetic one first.
    let out = asmc_eval("colour_yolo.onnx", &folders, &[]);
    assert!(out.status.success());
    let table = String::from_utf8(out.stdout).unwrap();
    let syn_at = table
        .find(&format!("synthetic test set: {}", frames_dir.display()))
        .unwrap();
    let real_at = table
        .find(&format!(
            "real test set: {}",
            real.join("images/test").display()
        ))
        .unwrap();
    assert!(syn_at < real_at, "{table}");
    assert!(table[syn_at..real_at].contains("over 21 images"), "{table}");
    assert!(table[real_at..].contains("over 6 images"), "{table}");
}

#[test]
fn without_images_only_the_real_set_is_scored_and_files_go_to_real() {
    let dir = tempfile::tempdir().unwrap();
    let (real, _) = write_real(dir.path(), 4);
    let predictions = dir.path().join("predictions");
    let plots = dir.path().join("plots");
    let report = json_of(&asmc_eval(
        "colour_stateyolo.onnx",
        &[
            ("--real", real.as_path()),
            ("--predictions", &predictions),
            ("--plots", &plots),
        ],
        &["--prev-state", "all", "--format", "json"],
    ));
    assert!(report["synthetic"].is_null(), "{report}");
    let protocols: Vec<&str> = report["real"]["protocols"]
        .as_array()
        .unwrap()
        .iter()
        .map(|p| p["prev_state"].as_str().unwrap())
        .collect();
    assert_eq!(protocols, ["self", "predecessor", "none"]);
    assert!(predictions.join("real/none/003.txt").is_file());
    assert!(plots.join("real/self/confusion.csv").is_file());
    assert!(!predictions.join("synthetic").exists());
}

#[test]
fn an_unknown_state_id_lists_the_nearest_with_its_line() {
    let dir = tempfile::tempdir().unwrap();
    let (real, _) = write_real(dir.path(), 2);
    for (yaml, expected) in [
        (
            "names:\n  - S0\n  - E1\n",
            "data.yaml:3: class 1 names `E1`, which is no state of the build's runtime.json; \
             nearest state ids: E0, S1, S0",
        ),
        (
            "names: [S0, 'done']\n",
            "data.yaml:1: class 1 names `done`, the name of state S3: `names` holds state ids; \
             write S3",
        ),
        (
            "names: {S0: 1}\n",
            "data.yaml:1: `names` must be a list of state ids or a map {class number: state id}",
        ),
        ("names: [S0\n", "data.yaml:2: not valid YAML"),
    ] {
        std::fs::write(real.join("data.yaml"), yaml).unwrap();
        let stderr = real_error(&real, 1);
        assert!(stderr.contains(expected), "{yaml}: {stderr}");
    }
}

#[test]
fn bad_label_files_are_named_with_their_line() {
    let dir = tempfile::tempdir().unwrap();
    let (real, _) = write_real(dir.path(), 2);
    let label = real.join("labels/test/001.txt");
    for (names, text, expected) in [
        (
            DATA_YAML,
            "1 0.5 0.5 0.2 0.2\n7 0.5 0.5 0.2 0.2\n",
            "001.txt:2: class 7 is not in data.yaml's `names`, which name classes 0, 1, 2, 3, 4",
        ),
        (
            "",
            "0 0.5 0.5 0.2 0.2\n5 0.5 0.5 0.2 0.2\n",
            "001.txt:2: class index 5 is out of range: the dataset has 5 classes (0..=4)",
        ),
        (
            DATA_YAML,
            "1 0.5 0.5 0.2 0.2\n1 0.5 x 0.2 0.2\n",
            "001.txt:2: `x` is not a number (cy)",
        ),
        (
            DATA_YAML,
            "1 0.5 0.5 0.2 0.2\n\n0 0.5 0.5 0.2 0.2\n",
            "001.txt:3: a box of state E0 here, of state S0 on line 1: an image shows one state",
        ),
    ] {
        std::fs::write(real.join("data.yaml"), names).unwrap();
        std::fs::write(&label, text).unwrap();
        let stderr = real_error(&real, 1);
        assert!(stderr.contains(expected), "{text}: {stderr}");
    }
}

#[test]
fn every_real_image_needs_its_label_file_and_every_label_its_image() {
    let dir = tempfile::tempdir().unwrap();
    let (real, _) = write_real(dir.path(), 3);
    let label = real.join("labels/test/002.txt");
    std::fs::rename(&label, dir.path().join("002.txt")).unwrap();
    let stderr = real_error(&real, 1);
    assert!(
        stderr.contains("002.png: no label file `002.txt` beside it in the labels folder"),
        "{stderr}"
    );
    std::fs::rename(dir.path().join("002.txt"), &label).unwrap();
    std::fs::rename(
        real.join("images/test/002.png"),
        real.join("images/test/002.bmp"),
    )
    .unwrap();
    let stderr = real_error(&real, 1);
    assert!(
        stderr.contains("002.txt: no image `002.png`, `.jpg` or `.jpeg`"),
        "{stderr}"
    );
}

#[test]
fn a_missing_split_or_half_a_synthetic_set_is_a_usage_error() {
    let dir = tempfile::tempdir().unwrap();
    let (real, _) = write_real(dir.path(), 2);
    std::fs::remove_dir_all(real.join("images/test")).unwrap();
    let stderr = real_error(&real, 2);
    assert!(
        stderr.contains("real images folder") && stderr.contains("images/test"),
        "{stderr}"
    );
    let frames_dir = fixtures().join("frames");
    let out = asmc_eval(
        "colour_yolo.onnx",
        &[("--real", real.as_path()), ("--images", &frames_dir)],
        &[],
    );
    let stderr = failure(&out, 2);
    assert!(
        stderr.contains("with --real, --images and --labels name the synthetic test set"),
        "{stderr}"
    );
    // --real scores a model: without one there is nothing to run.
    let out = Command::new(env!("CARGO_BIN_EXE_asmc"))
        .args(["eval", "--predictions", "p", "--real"])
        .arg(&real)
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
}
