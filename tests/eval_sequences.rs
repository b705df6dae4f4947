//! `asmc eval --sequences` on sequences whose detections are known: frames
//! filled with a class's colour, which the colour fixture model
//! (tests/fixtures/runtime, tools/make_runtime_fixtures.py) detects as that
//! class, so every event and its frame follow from the vote by hand.

mod common;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

const S0: [u8; 3] = [255, 0, 0];
const S1: [u8; 3] = [0, 255, 0];
const S2: [u8; 3] = [0, 0, 255];
const S3: [u8; 3] = [255, 255, 0];
const E0: [u8; 3] = [255, 0, 255];
/// Far from every class's colour: no detection.
const GREY: [u8; 3] = [128, 128, 128];

fn fixtures() -> PathBuf {
    common::root().join("tests/fixtures/runtime")
}

/// A sequence folder: truth.json from `segments` (state, class, frames) and
/// one 128x96 frame per colour in `frames`.
fn write_sequence(dir: &Path, name: &str, segments: &[(&str, usize, u64)], frames: &[[u8; 3]]) {
    let seq = dir.join(name);
    std::fs::create_dir_all(seq.join("frames")).expect("mkdir");
    let mut first = 0;
    let segs: Vec<Value> = segments
        .iter()
        .map(|&(state, class, n)| {
            let v =
                serde_json::json!({"state": state, "class": class, "first": first, "frames": n});
            first += n;
            v
        })
        .collect();
    assert_eq!(
        first,
        frames.len() as u64,
        "the test's frames fill its segments"
    );
    let truth = serde_json::json!({
        "format": "asmc-sequence-truth/1", "sequence": name, "fps": 30.0,
        "frames": first, "width": 128, "height": 96, "segments": segs,
    });
    std::fs::write(seq.join("truth.json"), truth.to_string()).expect("truth");
    for (n, c) in frames.iter().enumerate() {
        image::RgbImage::from_pixel(128, 96, image::Rgb(*c))
            .save(seq.join(format!("frames/{n:06}.png")))
            .expect("frame");
    }
}

fn colours(runs: &[([u8; 3], usize)]) -> Vec<[u8; 3]> {
    runs.iter()
        .flat_map(|&(c, n)| std::iter::repeat_n(c, n))
        .collect()
}

fn eval(dir: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_asmc"))
        .arg("eval")
        .arg("--sequences")
        .arg(dir)
        .arg("--model")
        .arg(fixtures().join("colour_yolo.onnx"))
        .arg("--tables")
        .arg(fixtures().join("runtime.json"))
        .args(extra)
        .output()
        .expect("asmc runs")
}

fn report(dir: &Path, extra: &[&str]) -> Value {
    let out = eval(dir, extra);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_slice(&out.stdout).expect("json report")
}

/// The start, the error made in it, its repair forward into S1, two steps
/// of progress; a stray error frame and a frame without detection on the
/// way, each too short to win the vote.
fn error_and_repair(dir: &Path) {
    let mut frames = colours(&[(S0, 6), (E0, 8), (S1, 8), (S2, 8), (S3, 8)]);
    frames[17] = GREY;
    frames[25] = E0;
    write_sequence(
        dir,
        "seq-0000",
        &[
            ("S0", 0, 6),
            ("E0", 4, 8),
            ("S1", 1, 8),
            ("S2", 2, 8),
            ("S3", 3, 8),
        ],
        &frames,
    );
}

#[test]
fn an_error_and_its_repair_are_reported_as_the_vote_allows() {
    let dir = tempfile::tempdir().expect("tmp");
    error_and_repair(dir.path());
    let r = report(dir.path(), &["--window", "3,9", "--format", "json"]);
    assert_eq!(r["format"], "asmc-sequence-eval/1");
    assert_eq!(
        (r["sequences"].as_u64(), r["frames"].as_u64()),
        (Some(1), Some(38))
    );
    // A window of 3 needs 2 votes: the error frame 6 is confirmed on frame
    // 7; one of 9 needs 6, frame 11. Either way every change is reported.
    for (w, delay) in [(0, 1.0), (1, 5.0)] {
        let win = &r["windows"][w];
        let e = &win["errors"];
        assert_eq!(
            (
                e["made"].as_u64(),
                e["detected"].as_u64(),
                e["missed"].as_u64()
            ),
            (Some(1), Some(1), Some(0)),
            "{win}"
        );
        assert_eq!(
            (e["right_state"].as_u64(), e["right_repair"].as_u64()),
            (Some(1), Some(1))
        );
        assert_eq!(
            e["frames_to_event"]["median"].as_f64(),
            Some(delay),
            "{win}"
        );
        assert_eq!(e["frames_to_event"]["p90"].as_f64(), Some(delay));
        assert_eq!(win["false_errors"], 0);
        assert_eq!(
            win["progress"],
            serde_json::json!({"expected": 2, "correct": 2})
        );
        assert_eq!(
            win["repairs"],
            serde_json::json!({"expected": 1, "detected": 1})
        );
        assert_eq!(win["other_events"], 0);
    }
    assert_eq!(r["windows"][0]["window"], 3);
    assert_eq!(r["windows"][1]["window"], 9);
}

#[test]
fn a_missed_error_and_a_false_alarm_are_counted_as_such() {
    let dir = tempfile::tempdir().expect("tmp");
    // E0 shows for one frame: too short for a vote of 2 out of 3. Later,
    // while S1 stands, two frames look like E0: an error event for an
    // error nobody made.
    let frames = colours(&[(S0, 10), (E0, 1), (S1, 4), (E0, 2), (S1, 4)]);
    write_sequence(
        dir.path(),
        "seq-0000",
        &[("S0", 0, 10), ("E0", 4, 1), ("S1", 1, 10)],
        &frames,
    );
    let r = report(dir.path(), &["--format", "json"]);
    let win = &r["windows"][0];
    assert_eq!(win["window"], 3, "the tables' window by default");
    let e = &win["errors"];
    assert_eq!(
        (
            e["made"].as_u64(),
            e["detected"].as_u64(),
            e["missed"].as_u64()
        ),
        (Some(1), Some(0), Some(1))
    );
    assert_eq!(e["frames_to_event"]["median"], Value::Null);
    assert_eq!(win["false_errors"], 1);
    assert_eq!(win["false_errors_per_1000_frames"].as_f64(), Some(47.62));
    assert_eq!(
        win["missed_errors"],
        serde_json::json!([{"sequence": "seq-0000", "state": "E0", "frame": 10}])
    );
    // S0 -> S1 straight away is progress where the truth has a repair.
    assert_eq!(
        win["progress"],
        serde_json::json!({"expected": 0, "correct": 0})
    );
    assert_eq!(win["other_events"], 1);
    let text = eval(dir.path(), &[]);
    let table = String::from_utf8_lossy(&text.stdout);
    assert!(table.contains("0/1 (0%)"), "{table}");
    assert!(
        table.contains("window 3: missed E0 in seq-0000 at frame 10"),
        "{table}"
    );
}

#[test]
fn a_folder_of_sequences_is_read_in_name_order_and_summed() {
    let dir = tempfile::tempdir().expect("tmp");
    error_and_repair(dir.path());
    let frames = colours(&[(S0, 5), (S1, 5)]);
    write_sequence(
        dir.path(),
        "seq-0001",
        &[("S0", 0, 5), ("S1", 1, 5)],
        &frames,
    );
    let r = report(dir.path(), &["--format", "json"]);
    assert_eq!(
        (r["sequences"].as_u64(), r["frames"].as_u64()),
        (Some(2), Some(48))
    );
    let per: Vec<&str> = r["windows"][0]["per_sequence"]
        .as_array()
        .expect("per sequence")
        .iter()
        .map(|s| s["sequence"].as_str().expect("id"))
        .collect();
    assert_eq!(per, ["seq-0000", "seq-0001"]);
    assert_eq!(
        r["windows"][0]["progress"],
        serde_json::json!({"expected": 3, "correct": 3})
    );
}

#[test]
fn broken_sequences_are_refused_with_what_to_do() {
    let dir = tempfile::tempdir().expect("tmp");
    error_and_repair(dir.path());
    std::fs::remove_file(dir.path().join("seq-0000/frames/000020.png")).expect("rm");
    let out = eval(dir.path(), &[]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("000020.png` is missing") && err.contains("38 frames"),
        "{err}"
    );

    let other = tempfile::tempdir().expect("tmp");
    write_sequence(
        other.path(),
        "seq-0000",
        &[("S7", 2, 2)],
        &colours(&[(S2, 2)]),
    );
    let out = eval(other.path(), &[]);
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("state S7 is class 2, which the tables know as S2"),
        "{err}"
    );

    let empty = tempfile::tempdir().expect("tmp");
    let out = eval(empty.path(), &[]);
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("asmc-render --sequences"));
}
