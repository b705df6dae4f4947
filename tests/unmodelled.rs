//! Knowing when it does not know: a model with an embedding output and
//! statistics (tools/make_runtime_fixtures.py's colour_yolo_embedding.onnx,
//! whose embedding is the top-left quadrant's colour) turns an orange frame,
//! which the detector takes for the red start state, into an `unmodelled`
//! event, in `asmc run` and in `asmc eval --unmodelled`, on both backends.
//! The same frames through the model without the embedding are the known
//! state, as before.

use asmc::runtime::backend::find_onnxruntime;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/runtime")
}

fn expected_distance(colour: &str) -> f64 {
    let text = std::fs::read_to_string(fixtures().join("expected.json")).expect("expected.json");
    let v: Value = serde_json::from_str(&text).expect("json");
    v["unmodelled"][colour]["distance"]
        .as_f64()
        .expect("distance")
}

/// `asmc ARGS` on `backend`, or `None` when ONNX Runtime is wanted and
/// missing (a failure with ASMC_REQUIRE_ONNXRUNTIME=1).
fn asmc(backend: &str, args: &[&str]) -> Option<Output> {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_asmc"));
    if backend == "onnxruntime" {
        match find_onnxruntime() {
            Ok(lib) => {
                cmd.env("ORT_DYLIB_PATH", lib);
            }
            Err(e) if std::env::var("ASMC_REQUIRE_ONNXRUNTIME").as_deref() == Ok("1") => {
                panic!("ASMC_REQUIRE_ONNXRUNTIME=1 but {e}")
            }
            Err(e) => {
                eprintln!("SKIPPED onnxruntime test: {e}");
                return None;
            }
        }
    }
    cmd.args(args).args(["--backend", backend]);
    Some(cmd.output().expect("asmc runs"))
}

fn path(rel: &str) -> String {
    fixtures().join(rel).to_string_lossy().into_owned()
}

fn run_walk(model: &str, backend: &str) -> Option<Vec<Value>> {
    let out = asmc(
        backend,
        &[
            "run",
            "--model",
            &path(model),
            "--tables",
            &path("runtime.json"),
            &path("unmodelled/walk"),
        ],
    )?;
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    Some(
        String::from_utf8(out.stdout)
            .expect("utf-8")
            .lines()
            .map(|l| serde_json::from_str(l).expect("a JSON line"))
            .collect(),
    )
}

fn events(lines: &[Value]) -> Vec<(u64, &str)> {
    lines
        .iter()
        .filter_map(|l| Some((l["frame"].as_u64()?, l.get("event")?.as_str()?)))
        .collect()
}

fn check_walk_with_embedding(backend: &str) {
    let Some(lines) = run_walk("colour_yolo_embedding.onnx", backend) else {
        return;
    };
    // S0, three orange frames (the vote needs 2 of 3), S0 again, then S1.
    assert_eq!(
        events(&lines),
        vec![(4, "unmodelled"), (7, "repaired"), (10, "progress")]
    );
    let orange = expected_distance("orange");
    let d = &lines[3]["detected"];
    assert_eq!(d["state"], "S0", "the detector alone takes orange for red");
    assert_eq!(d["far"], true);
    assert!((d["distance"].as_f64().expect("distance") - orange).abs() < 1e-4);
    let e = &lines[4];
    assert_eq!(e["from"], "S0");
    assert_eq!(e["confirmed"], "S0", "no known state was reached");
    assert!(e.get("to").is_none());
    let near = e["looks_like"].as_array().expect("looks_like");
    assert_eq!(near.len(), 3, "the three nearest known states");
    assert_eq!(near[0]["state"], "S0");
    assert!((near[0]["distance"].as_f64().expect("distance") - orange).abs() < 1e-4);
    let message = e["message"].as_str().expect("message");
    assert!(
        message.starts_with("This looks like no state I know; the nearest known: start (S0)"),
        "{message}"
    );
    assert_eq!(
        (&lines[7]["from"], &lines[7]["to"]),
        (&"S0".into(), &"S0".into())
    );
    // A frame of a known state: near its class, so no `far` key.
    assert!(lines[0]["detected"]["distance"].as_f64().expect("distance") < 1e-4);
    assert!(lines[0]["detected"].get("far").is_none());
}

#[test]
fn an_orange_frame_is_unmodelled_on_tract() {
    check_walk_with_embedding("tract");
}

#[test]
fn an_orange_frame_is_unmodelled_on_onnxruntime() {
    check_walk_with_embedding("onnxruntime");
}

#[test]
fn without_the_embedding_output_the_frames_are_the_known_state() {
    let lines = run_walk("colour_yolo.onnx", "tract").expect("tract is built in");
    assert_eq!(events(&lines), vec![(10, "progress")]);
    assert!(lines[3]["detected"].get("distance").is_none());
}

fn eval_unmodelled(model: &str, backend: &str, format: &str) -> Option<Output> {
    asmc(
        backend,
        &[
            "eval",
            "--model",
            &path(model),
            "--tables",
            &path("runtime.json"),
            "--images",
            &path("unmodelled/known/images"),
            "--labels",
            &path("unmodelled/known/labels"),
            "--unmodelled",
            &path("unmodelled/novel"),
            "--format",
            format,
        ],
    )
}

fn check_eval(backend: &str) {
    let Some(out) = eval_unmodelled("colour_yolo_embedding.onnx", backend, "json") else {
        return;
    };
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let r: Value = serde_json::from_slice(&out.stdout).expect("JSON report");
    assert_eq!(r["format"], "asmc-unmodelled/1");
    assert_eq!(r["threshold"], 0.05);
    let k = &r["known"];
    assert_eq!(
        [
            &k["images"],
            &k["flagged"],
            &k["right"],
            &k["wrong"],
            &k["no_detection"]
        ],
        [5, 0, 5, 0, 0].map(Value::from).each_ref()
    );
    assert_eq!(k["false_alarm_rate"], 0.0);
    // Orange is flagged; dark red, 0.001 from red, is taken for it.
    let n = &r["novel"];
    assert_eq!(
        [
            &n["images"],
            &n["flagged"],
            &n["mistaken"],
            &n["no_detection"]
        ],
        [2, 1, 1, 0].map(Value::from).each_ref()
    );
    assert_eq!(n["flagged_rate"], 0.5);
    assert_eq!(n["mistaken_for"], serde_json::json!({"S0": 1}));
}

#[test]
fn eval_counts_flagged_and_mistaken_images_on_tract() {
    check_eval("tract");
}

#[test]
fn eval_counts_flagged_and_mistaken_images_on_onnxruntime() {
    check_eval("onnxruntime");
}

#[test]
fn the_eval_report_reads_for_a_person() {
    let out = eval_unmodelled("colour_yolo_embedding.onnx", "tract", "human").expect("tract");
    let text = String::from_utf8(out.stdout).expect("utf-8");
    assert!(
        text.contains("known states:  5 images, 0 with no detection; 0 flagged unmodelled (0.0% false alarms), 5 right, 0 taken for another state"),
        "{text}"
    );
    assert!(text.contains("novel states:  2 images, 0 with no detection; 1 flagged unmodelled (50.0%), 1 taken for a known state"), "{text}");
    assert!(text.contains("taken for S0 start: 1"), "{text}");
}

#[test]
fn eval_unmodelled_of_a_model_without_an_embedding_says_how_to_get_one() {
    let out = eval_unmodelled("colour_yolo.onnx", "tract", "json").expect("tract");
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("has no embedding output"), "{err}");
    assert!(err.contains("asmc-train --supcon W --embedding"), "{err}");
    assert!(out.stdout.is_empty());
}
