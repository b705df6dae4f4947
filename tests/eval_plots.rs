//! `asmc eval --plots DIR`: the confusion matrix and the PR curves, as
//! PNG, SVG and CSV, agree with the report and come out the same twice.

mod common;

use serde_json::Value;
use std::path::Path;
use std::process::{Command, Output};

const FILES: [&str; 6] = [
    "confusion.png",
    "confusion.svg",
    "confusion.csv",
    "pr.png",
    "pr.svg",
    "pr.csv",
];

fn asmc(args: &[&str], extra: &[&Path]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_asmc"))
        .arg("eval")
        .args(args)
        .args(extra)
        .output()
        .unwrap()
}

fn ok(out: &Output) -> Value {
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).unwrap()
}

/// The random_small fixture evaluated in the YOLO convention, plots into `dir`.
fn random_small(dir: &Path) -> Value {
    let fixture = common::root().join("tests/fixtures/eval/random_small");
    let out = Command::new(env!("CARGO_BIN_EXE_asmc"))
        .args(["eval", "--convention", "yolo", "--format", "json"])
        .arg("--labels")
        .arg(fixture.join("labels"))
        .arg("--predictions")
        .arg(fixture.join("predictions"))
        .arg("--plots")
        .arg(dir)
        .output()
        .unwrap();
    ok(&out)
}

fn trapezoid(points: &[(f64, f64)]) -> f64 {
    points
        .windows(2)
        .map(|w| (w[1].0 - w[0].0) * (w[1].1 + w[0].1) / 2.0)
        .sum()
}

#[test]
fn the_files_exist_decode_and_the_pr_curves_integrate_to_the_reported_ap50() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("plots");
    let report = random_small(&dir);
    for f in FILES {
        assert!(dir.join(f).is_file(), "{f} missing");
    }
    let confusion = image::open(dir.join("confusion.png")).unwrap();
    assert_eq!((confusion.width(), confusion.height()), (1000, 1000));
    let pr = image::open(dir.join("pr.png")).unwrap();
    assert_eq!((pr.width(), pr.height()), (1000, 800));
    let svg = std::fs::read_to_string(dir.join("pr.svg")).unwrap();
    assert!(
        svg.starts_with("<svg") && svg.contains("mAP50"),
        "{svg:.200}"
    );

    let csv = std::fs::read_to_string(dir.join("pr.csv")).unwrap();
    let mut lines = csv.lines();
    assert_eq!(lines.next(), Some("class,state,name,recall,precision"));
    let mut curves: std::collections::BTreeMap<String, Vec<(f64, f64)>> = Default::default();
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let point = (f[3].parse().unwrap(), f[4].parse().unwrap());
        curves.entry(f[0].to_string()).or_default().push(point);
    }
    let per_class = report["per_class"].as_array().unwrap();
    assert_eq!(
        curves.len(),
        per_class.len() + 1,
        "one curve per class and the mean"
    );
    for c in per_class {
        let curve = &curves[&c["class"].to_string()];
        assert_eq!(curve.len(), 101);
        let ap50 = c["ap50"].as_f64().unwrap();
        assert!(
            (trapezoid(curve) - ap50).abs() < 1e-9,
            "class {}",
            c["class"]
        );
    }
    let map50 = report["map50"].as_f64().unwrap();
    assert!((trapezoid(&curves["all"]) - map50).abs() < 1e-9);
}

#[test]
fn the_same_input_gives_the_same_bytes() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (tmp.path().join("a"), tmp.path().join("b"));
    random_small(&a);
    random_small(&b);
    for f in FILES {
        let (x, y) = (
            std::fs::read(a.join(f)).unwrap(),
            std::fs::read(b.join(f)).unwrap(),
        );
        assert!(x == y, "{f} differs between two runs");
    }
}

#[test]
fn plots_into_a_file_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let file = tmp.path().join("file");
    std::fs::write(&file, "").unwrap();
    let fixture = common::root().join("tests/fixtures/eval/random_small");
    let out = asmc(
        &["--labels"],
        &[
            &fixture.join("labels"),
            Path::new("--predictions"),
            &fixture.join("predictions"),
            Path::new("--plots"),
            &file,
        ],
    );
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("is a file"), "{err}");
}

/// runtime.json of the fixture rebuilt with five classes in index order
/// S0, E0, S1, E1, S2: E0 made in S1, E1 in S0.
fn interleaved_tables(path: &Path) {
    let fixture = common::root().join("tests/fixtures/runtime/runtime.json");
    let mut tables: Value =
        serde_json::from_str(&std::fs::read_to_string(fixture).unwrap()).unwrap();
    let correct = tables["classes"][0].clone();
    let error = tables["classes"][4].clone();
    let class =
        |template: &Value, index: usize, state: &str, errors: &[usize], back: Option<usize>| {
            let mut c = template.clone();
            let o = c.as_object_mut().unwrap();
            o.insert("index".into(), index.into());
            o.insert("state".into(), state.into());
            o.insert("name".into(), format!("name, {state}").into());
            o.insert("next".into(), Value::Array(vec![]));
            o.insert(
                "errors".into(),
                errors.iter().map(|&e| Value::from(e)).collect(),
            );
            o.insert("steps".into(), Value::Array(vec![]));
            o.remove("picture");
            match back {
                Some(b) => o.insert("return_to".into(), b.into()),
                None => o.remove("return_to"),
            };
            c
        };
    tables["classes"] = Value::Array(vec![
        class(&correct, 0, "S0", &[3], None),
        class(&error, 1, "E0", &[], Some(2)),
        class(&correct, 2, "S1", &[1], None),
        class(&error, 3, "E1", &[], Some(0)),
        class(&correct, 4, "S2", &[], None),
    ]);
    std::fs::write(path, tables.to_string()).unwrap();
}

#[test]
fn the_confusion_matrix_orders_correct_states_first_and_counts_the_matches() {
    let tmp = tempfile::tempdir().unwrap();
    let (labels, preds) = (tmp.path().join("labels"), tmp.path().join("preds"));
    std::fs::create_dir_all(&labels).unwrap();
    std::fs::create_dir_all(&preds).unwrap();
    // Image i: one box of class i, found. Image 0 also a box of class 2
    // taken for class 4; image 1 a detection under --plots-conf (ignored)
    // and one where nothing is (a false alarm of class 3).
    for i in 0..5 {
        let mut l = format!("{i} 0.3 0.3 0.2 0.2\n");
        let mut p = format!("{i} 0.3 0.3 0.2 0.2 0.9\n");
        if i == 0 {
            l.push_str("2 0.7 0.7 0.2 0.2\n");
            p.push_str("4 0.7 0.7 0.2 0.2 0.8\n");
        }
        if i == 1 {
            p.push_str("3 0.7 0.7 0.2 0.2 0.1\n3 0.5 0.9 0.1 0.1 0.5\n");
        }
        std::fs::write(labels.join(format!("{i}.txt")), l).unwrap();
        std::fs::write(preds.join(format!("{i}.txt")), p).unwrap();
    }
    let tables = tmp.path().join("runtime.json");
    interleaved_tables(&tables);
    let dir = tmp.path().join("plots");
    let out = asmc(
        &["--format", "json", "--labels"],
        &[
            &labels,
            Path::new("--predictions"),
            &preds,
            Path::new("--tables"),
            &tables,
            Path::new("--plots"),
            &dir,
        ],
    );
    ok(&out);
    let csv = std::fs::read_to_string(dir.join("confusion.csv")).unwrap();
    // Class 2's second box went to class 4 (S2): row S1, column S2.
    let expected = "\
true_class,true_state,true_name,kind,made_in,S0,S1,S2,E1,E0,background
0,S0,\"name, S0\",correct,,1,0,0,0,0,0
2,S1,\"name, S1\",correct,,0,1,1,0,0,0
4,S2,\"name, S2\",correct,,0,0,1,0,0,0
3,E1,\"name, E1\",error,S0,0,0,0,1,0,0
1,E0,\"name, E0\",error,S1,0,0,0,0,1,0
,background,,background,,0,0,0,1,0,0
";
    assert_eq!(csv, expected);
}
