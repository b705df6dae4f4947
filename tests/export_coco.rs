//! `asmc export coco`: a labelled folder and predictions as COCO JSON that
//! pycocotools reads, with the mAP `asmc eval` gives on the same files.
//!
//! pycocotools comes from the Python that tools/test-all.sh installs it into
//! (`ASMC_TEST_PYTHON`); without it the comparison is skipped with a note,
//! and with `ASMC_REQUIRE_PYCOCOTOOLS=1` it fails instead.

mod common;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

fn asmc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_asmc"))
}

/// A dataset folder of random_small's labels, images of two sizes (so the
/// pixel boxes differ by axis), and a build's tables.
fn dataset(dir: &Path) -> (PathBuf, PathBuf) {
    let fixture = common::root().join("tests/fixtures/eval/random_small");
    let data = dir.join("build/dataset");
    for sub in ["images/test", "labels/test"] {
        std::fs::create_dir_all(data.join(sub)).expect("mkdir");
    }
    for (k, entry) in std::fs::read_dir(fixture.join("labels"))
        .expect("labels")
        .enumerate()
    {
        let path = entry.expect("entry").path();
        let stem = path
            .file_stem()
            .expect("stem")
            .to_string_lossy()
            .into_owned();
        std::fs::copy(&path, data.join(format!("labels/test/{stem}.txt"))).expect("copy");
        let (w, h) = if k % 2 == 0 { (64, 48) } else { (40, 40) };
        image::RgbImage::new(w, h)
            .save(data.join(format!("images/test/{stem}.png")))
            .expect("png");
    }
    // A background image: no label file, in the COCO images all the same.
    image::RgbImage::new(8, 8)
        .save(data.join("images/test/zz_background.png"))
        .expect("png");
    common::asmc_ok(
        asmc()
            .arg("build")
            .arg(common::root().join("examples/drawer/drawer.asm"))
            .arg("-o")
            .arg(dir.join("build-tables"))
            .args(["--samples", "1", "--no-pictures"]),
    );
    std::fs::copy(
        dir.join("build-tables/runtime.json"),
        dir.join("build/runtime.json"),
    )
    .expect("copy");
    (data, fixture.join("predictions"))
}

fn read(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).expect("read")).expect("json")
}

#[test]
fn the_export_is_coco_with_states_as_categories_and_pixel_boxes() {
    let dir = tempfile::tempdir().expect("tmp");
    let (data, predictions) = dataset(dir.path());
    let (ann, res) = (dir.path().join("ann.json"), dir.path().join("res.json"));
    let out = common::asmc_ok(
        asmc()
            .args(["export", "coco", "--dataset"])
            .arg(&data)
            .arg("-o")
            .arg(&ann)
            .arg("--predictions")
            .arg(&predictions)
            .arg("--results")
            .arg(&res),
    );
    let said = String::from_utf8_lossy(&out.stderr);
    assert!(said.contains("exported 41 images"), "{said}");
    let a = read(&ann);
    let images = a["images"].as_array().expect("images");
    assert_eq!(images.len(), 41);
    assert_eq!(
        images[0],
        serde_json::json!({"id": 1, "file_name": "images/test/img_00000.png", "width": 64, "height": 48})
    );
    assert_eq!(images[40]["file_name"], "images/test/zz_background.png");
    let cats = a["categories"].as_array().expect("categories");
    assert_eq!(cats.len(), 88);
    assert_eq!(
        cats[0],
        serde_json::json!({"id": 1, "name": "S0", "supercategory": "correct", "asmc_name": "start"})
    );
    assert_eq!(cats[42]["supercategory"], "error");
    // The first label of img_00000, `cls cx cy w h`, in pixels of 64 x 48.
    let first = std::fs::read_to_string(data.join("labels/test/img_00000.txt")).expect("label");
    let v: Vec<f64> = first
        .lines()
        .next()
        .expect("a label")
        .split_whitespace()
        .map(|t| t.parse().expect("number"))
        .collect();
    let got = &a["annotations"][0];
    assert_eq!(got["image_id"], 1);
    assert_eq!(got["category_id"].as_f64(), Some(v[0] + 1.0));
    let bbox: Vec<f64> = got["bbox"]
        .as_array()
        .expect("bbox")
        .iter()
        .map(|x| x.as_f64().expect("f"))
        .collect();
    let want = [
        (v[1] - v[3] / 2.0) * 64.0,
        (v[2] - v[4] / 2.0) * 48.0,
        v[3] * 64.0,
        v[4] * 48.0,
    ];
    for (g, w) in bbox.iter().zip(want) {
        assert!((g - w).abs() < 1e-9, "{bbox:?} vs {want:?}");
    }
    let r = read(&res);
    assert!(r
        .as_array()
        .expect("results")
        .iter()
        .all(|d| d["score"].is_number() && d["image_id"].as_u64() <= Some(40)));

    let again = dir.path().join("ann2.json");
    common::asmc_ok(
        asmc()
            .args(["export", "coco", "--dataset"])
            .arg(&data)
            .arg("-o")
            .arg(&again),
    );
    assert_eq!(
        std::fs::read(&ann).expect("a"),
        std::fs::read(&again).expect("b"),
        "deterministic"
    );

    compare_with_pycocotools(&data, &predictions, &ann, &res);
}

fn python() -> Option<PathBuf> {
    let p = std::env::var_os("ASMC_TEST_PYTHON")
        .map(PathBuf::from)
        .unwrap_or_else(|| common::root().join(".venv-test/bin/python"));
    let ok = Command::new(&p)
        .args(["-c", "import pycocotools"])
        .output()
        .is_ok_and(|o| o.status.success());
    ok.then_some(p)
}

/// pycocotools' COCOeval on the exported files gives the mAP of
/// `asmc eval --convention coco` on the YOLO files.
fn compare_with_pycocotools(data: &Path, predictions: &Path, ann: &Path, res: &Path) {
    let Some(python) = python() else {
        assert!(
            std::env::var_os("ASMC_REQUIRE_PYCOCOTOOLS").is_none(),
            "ASMC_REQUIRE_PYCOCOTOOLS is set but no Python with pycocotools was found"
        );
        eprintln!("note: no Python with pycocotools (ASMC_TEST_PYTHON): the COCOeval comparison is skipped");
        return;
    };
    let script = r#"
import contextlib, io, json, sys
from pycocotools.coco import COCO
from pycocotools.cocoeval import COCOeval
with contextlib.redirect_stdout(io.StringIO()):
    gt = COCO(sys.argv[1])
    dt = gt.loadRes(sys.argv[2])
    e = COCOeval(gt, dt, "bbox")
    e.evaluate(); e.accumulate(); e.summarize()
print(json.dumps({"map50_95": e.stats[0], "map50": e.stats[1]}))
"#;
    let out = Command::new(python)
        .arg("-c")
        .arg(script)
        .arg(ann)
        .arg(res)
        .output()
        .expect("python");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let theirs: Value = serde_json::from_slice(&out.stdout).expect("json");
    let ours = common::asmc_ok(
        asmc()
            .arg("eval")
            .arg("--labels")
            .arg(data.join("labels/test"))
            .arg("--predictions")
            .arg(predictions)
            .args(["--format", "json"]),
    );
    let ours: Value = serde_json::from_slice(&ours.stdout).expect("json");
    for key in ["map50_95", "map50"] {
        let (a, b) = (
            ours[key].as_f64().expect("ours"),
            theirs[key].as_f64().expect("theirs"),
        );
        assert!(
            (a - b).abs() < 1e-4,
            "{key}: asmc eval {a}, pycocotools on the export {b}"
        );
    }
}

#[test]
fn labels_without_their_image_and_a_missing_dataset_are_refused() {
    let dir = tempfile::tempdir().expect("tmp");
    let (data, _) = dataset(dir.path());
    std::fs::remove_file(data.join("images/test/img_00003.png")).expect("rm");
    let export = |dataset: &Path, out: &Path| {
        asmc()
            .args(["export", "coco", "--dataset"])
            .arg(dataset)
            .arg("-o")
            .arg(out)
            .output()
            .expect("runs")
    };
    let out = export(&data, &dir.path().join("a.json"));
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("img_00003.txt") && err.contains("no image img_00003.png"),
        "{err}"
    );
    assert!(!dir.path().join("a.json").exists(), "nothing half written");

    let out = export(
        &dir.path().join("nowhere/dataset"),
        &dir.path().join("b.json"),
    );
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--tables"), "{err}");
}
