//! Frames → events through the whole runtime, on tract in this process and
//! on ONNX Runtime in a child process (`ort` loads one backend per
//! process). Fixtures: tools/make_runtime_fixtures.py.
//!
//! Without ONNX Runtime the ONNX Runtime test prints why it was skipped;
//! with ASMC_REQUIRE_ONNXRUNTIME=1 it fails instead.

use asmc::runtime::backend::{find_onnxruntime, Backend, BackendKind, Detector};
use asmc::runtime::decode::PostprocessConfig;
use asmc::runtime::frames::{expand_frames, load_frame};
use asmc::runtime::pipeline::FramePipeline;
use asmc::runtime::run::{run, RunError, RunOptions};
use asmc::runtime::tables::RuntimeTables;
use asmc::runtime::video::VideoError;
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

const MODELS: [&str; 3] = [
    "colour_yolo.onnx",
    "colour_yolo_anchors_first.onnx",
    "colour_stateyolo.onnx",
];

/// The walk of the fixture frames: (frame, event).
const EXPECTED_EVENTS: [(u64, &str); 6] = [
    (4, "error"),
    (7, "repaired"),
    (10, "skip"),
    (13, "back"),
    (17, "unknown"),
    (19, "progress"),
];

fn fixtures() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/runtime")
}

fn expected() -> Value {
    let text = std::fs::read_to_string(fixtures().join("expected.json")).expect("expected.json");
    serde_json::from_str(&text).expect("expected.json parses")
}

fn options(model: &str, backend: BackendKind) -> RunOptions {
    RunOptions {
        tables: fixtures().join("runtime.json"),
        model: fixtures().join(model),
        frames: vec![fixtures().join("frames")],
        backend,
        post: PostprocessConfig::default(),
        window: None,
        min_agreement: None,
        fps: None,
        strict: false,
    }
}

fn run_quiet(
    opts: &RunOptions,
    out: &mut Vec<u8>,
) -> Result<asmc::runtime::run::RunSummary, RunError> {
    run(opts, out, &mut |_| {})
}

fn run_lines(opts: &RunOptions) -> Vec<Value> {
    let mut out = Vec::new();
    run_quiet(opts, &mut out).unwrap_or_else(|e| panic!("run failed: {e}"));
    String::from_utf8(out)
        .expect("utf-8 output")
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("bad line {l}: {e}")))
        .collect()
}

fn events(lines: &[Value]) -> Vec<(u64, String)> {
    lines
        .iter()
        .filter_map(|l| {
            let e = l.get("event")?.as_str()?;
            Some((l["frame"].as_u64().expect("frame"), e.to_string()))
        })
        .collect()
}

fn check_walk(lines: &[Value]) {
    let want: Vec<(u64, String)> = EXPECTED_EVENTS
        .iter()
        .map(|(f, e)| (*f, e.to_string()))
        .collect();
    assert_eq!(events(lines), want);
    assert_eq!(lines.len(), 21);
    let error = &lines[4];
    assert_eq!(error["state"], "E0");
    assert_eq!(error["from"], "S0");
    assert_eq!(error["category"], "execution");
    assert_eq!(error["message"], "red mounted on base.b instead of base.a");
    assert_eq!(
        error["repair"],
        serde_json::json!(["take red off base.b and mount it on base.a"])
    );
    assert_eq!(lines[7]["from"], "E0");
    assert_eq!(lines[7]["to"], "S1");
    assert_eq!(lines[10]["to"], "S3");
    assert_eq!(lines[17]["confirmed"], "S2");
    assert_eq!(lines[20]["confirmed"], "S3");
    assert_eq!(lines[3]["t_ms"], 100.0);
    // Quiet frames carry only frame, t_ms, detected and confirmed.
    let keys: Vec<&str> = lines[5]
        .as_object()
        .expect("object")
        .keys()
        .map(String::as_str)
        .collect();
    assert_eq!(keys.len(), 4, "{keys:?}");
}

fn check_detections(lines: &[Value], tolerance: f64) {
    let exp = expected();
    for (i, (line, want)) in lines
        .iter()
        .zip(exp["frames"].as_array().expect("frames"))
        .enumerate()
    {
        let conf = want["conf"].as_f64().expect("conf");
        if conf <= 0.25 {
            assert!(line["detected"].is_null(), "frame {i}: {line}");
            continue;
        }
        assert_eq!(line["detected"]["class"], want["class"], "frame {i}");
        let got = line["detected"]["conf"].as_f64().expect("conf");
        assert!((got - conf).abs() < tolerance, "frame {i}: {got} vs {conf}");
    }
}

#[test]
fn tract_walks_progress_error_repair_skip_back_unknown() {
    for model in MODELS {
        let lines = run_lines(&options(model, BackendKind::Tract));
        check_walk(&lines);
        // The state-aware model adds its prior to plausible classes, so only
        // the plain models match the prior-free reference scores.
        if model != "colour_stateyolo.onnx" {
            check_detections(&lines, 1e-5);
        }
    }
}

/// `asmc run` reads ahead on a second thread; a broken frame must still
/// stop the run right there, after the lines of the frames before it.
#[test]
fn a_broken_frame_stops_the_run_after_the_frames_before_it() {
    let dir = tempfile::tempdir().expect("tempdir");
    let bad = dir.path().join("broken.png");
    std::fs::write(&bad, b"\x89PNG\r\n\x1a\n not really").expect("write");
    let good = |n: &str| fixtures().join("frames").join(n);
    let mut opts = options(MODELS[0], BackendKind::Tract);
    opts.frames = vec![
        good("000.png"),
        good("001.png"),
        bad.clone(),
        good("002.png"),
    ];
    let mut out = Vec::new();
    let err = run_quiet(&opts, &mut out).expect_err("the broken frame fails");
    assert!(
        matches!(&err, RunError::Frame { path, .. } if path == &bad),
        "{err}"
    );
    let text = String::from_utf8(out).expect("utf-8");
    let frames: Vec<u64> = text
        .lines()
        .map(|l| {
            serde_json::from_str::<Value>(l).expect("json")["frame"]
                .as_u64()
                .expect("frame")
        })
        .collect();
    assert_eq!(frames, vec![0, 1]);
}

#[test]
fn boxes_come_back_in_frame_pixels() {
    let backend = Backend::init(BackendKind::Tract).expect("tract");
    let tables = RuntimeTables::load(&fixtures().join("runtime.json")).expect("tables");
    let mut det =
        Detector::load(backend, &fixtures().join("colour_yolo.onnx"), &tables).expect("model");
    let mut pipe = FramePipeline::new(tables.num_classes(), PostprocessConfig::default());
    let frame = load_frame(&fixtures().join("frames/000.png")).expect("frame");
    let dets = pipe.detect(&mut det, &frame, &[]).expect("detects");
    // Four quadrant anchors, no overlap: all survive NMS.
    let mut boxes: Vec<_> = dets
        .iter()
        .map(|d| (d.bbox.x1, d.bbox.y1, d.bbox.x2, d.bbox.y2))
        .collect();
    boxes.sort_by(|a, b| a.partial_cmp(b).expect("finite"));
    // Input quadrants of 32 px, less the 8 px bars, scaled by 2.
    assert_eq!(
        boxes,
        vec![
            (0.0, 0.0, 64.0, 48.0),
            (0.0, 48.0, 64.0, 96.0),
            (64.0, 0.0, 128.0, 48.0),
            (64.0, 48.0, 128.0, 96.0),
        ]
    );
    assert!(
        dets.windows(2).all(|w| w[0].conf >= w[1].conf),
        "strongest first"
    );
}

#[test]
fn the_previous_state_input_is_fed() {
    let backend = Backend::init(BackendKind::Tract).expect("tract");
    let tables = RuntimeTables::load(&fixtures().join("runtime.json")).expect("tables");
    let exp = expected();
    let frame = load_frame(&fixtures().join("ambiguous.png")).expect("frame");
    let mut pipe = FramePipeline::new(tables.num_classes(), PostprocessConfig::default());
    let mut aware = Detector::load(backend, &fixtures().join("colour_stateyolo.onnx"), &tables)
        .expect("state-aware model");
    assert!(aware.is_state_aware());
    for (label, prev) in [("prev_S0", 0usize), ("prev_S2", 2)] {
        let mut one_hot = vec![0.0; tables.num_classes()];
        one_hot[prev] = 1.0;
        let d = pipe.detect(&mut aware, &frame, &one_hot).expect("detects");
        assert_eq!(
            d[0].class as u64,
            exp["ambiguous"][label]["class"].as_u64().expect("class")
        );
        let conf = exp["ambiguous"][label]["conf"].as_f64().expect("conf");
        assert!((d[0].conf as f64 - conf).abs() < 1e-5, "{label}");
    }
    let wrong = aware.infer(&vec![0.0; 3 * 64 * 64], &[1.0]).unwrap_err();
    assert!(wrong.to_string().contains("previous state"), "{wrong}");
}

/// Ultralytics exports at 640 px whatever the renders were: a model whose
/// fixed input differs from the tables' is letterboxed to its own size.
#[test]
fn a_model_of_another_input_size_is_letterboxed_to_its_own() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = std::fs::read_to_string(fixtures().join("runtime.json")).expect("tables");
    let mut t: Value = serde_json::from_str(&text).expect("json");
    t["input"]["width"] = 32.into();
    let p = dir.path().join("small.json");
    std::fs::write(&p, t.to_string()).expect("write");
    let mut opts = options("colour_yolo.onnx", BackendKind::Tract);
    let mut same = Vec::new();
    run_quiet(&opts, &mut same).expect("the tables' size");
    opts.tables = p;
    let mut other = Vec::new();
    let mut warnings = Vec::new();
    run(&opts, &mut other, &mut |w| warnings.push(w.to_string())).expect("the model's own size");
    assert_eq!(
        warnings,
        ["the model takes 64 x 64 pixels and the tables say 32 x 64; frames are letterboxed to 64 x 64"]
    );
    assert_eq!(
        String::from_utf8_lossy(&other),
        String::from_utf8_lossy(&same)
    );
}

#[test]
fn a_model_that_does_not_fit_the_tables_is_refused() {
    let dir = tempfile::tempdir().expect("tempdir");
    let text = std::fs::read_to_string(fixtures().join("runtime.json")).expect("tables");
    let mut opts = options("colour_yolo.onnx", BackendKind::Tract);

    // One class fewer than the model's output: the decode check says so.
    let mut t: Value = serde_json::from_str(&text).expect("json");
    t["classes"].as_array_mut().expect("classes").pop();
    t["classes"][0]["errors"] = serde_json::json!([]);
    let p = dir.path().join("four.json");
    std::fs::write(&p, t.to_string()).expect("write");
    opts.tables = p;
    let err = run_quiet(&opts, &mut Vec::new()).unwrap_err();
    assert!(matches!(err, RunError::Pipeline { .. }), "{err}");
    assert!(
        err.to_string().contains("trained for these runtime tables"),
        "{err}"
    );

    opts.tables = dir.path().join("missing.json");
    let err = run_quiet(&opts, &mut Vec::new()).unwrap_err();
    assert!(matches!(err, RunError::Tables(_)), "{err}");
    let mut opts = options("colour_yolo.onnx", BackendKind::Tract);
    opts.frames = vec![dir.path().to_path_buf()];
    let err = run_quiet(&opts, &mut Vec::new()).unwrap_err();
    assert!(matches!(err, RunError::Frames(_)), "{err}");
    assert!(err.to_string().contains("no .png"), "{err}");
}

#[test]
fn one_backend_per_process() {
    Backend::init(BackendKind::Tract).expect("tract");
    let err = Backend::init(BackendKind::OnnxRuntime).unwrap_err();
    assert!(
        err.to_string().contains("already uses the tract backend"),
        "{err}"
    );
}

// ---- ONNX Runtime, each in a child process ----

const CHILD_ENV: &str = "ASMC_E2E_CHILD_OUT";

/// Runs the ignored test `name` of this binary in a fresh process.
fn run_child(name: &str, envs: &[(&str, &str)]) -> std::process::Output {
    let exe = std::env::current_exe().expect("test binary");
    let mut cmd = Command::new(exe);
    cmd.args([
        "--ignored",
        "--exact",
        name,
        "--nocapture",
        "--test-threads=1",
    ]);
    for (k, v) in envs {
        cmd.env(k, v);
    }
    let out = cmd.output().expect("child runs");
    assert!(
        out.status.success(),
        "child {name} failed:\n{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

fn onnxruntime_or_skip() -> Option<PathBuf> {
    match find_onnxruntime() {
        Ok(p) => Some(p),
        Err(e) if std::env::var("ASMC_REQUIRE_ONNXRUNTIME").as_deref() == Ok("1") => {
            panic!("ASMC_REQUIRE_ONNXRUNTIME=1 but {e}")
        }
        Err(e) => {
            eprintln!("SKIPPED onnxruntime test: {e}");
            None
        }
    }
}

/// Each model's lines over the fixture frames, as JSON.
fn all_runs(backend: BackendKind) -> Value {
    let mut runs = serde_json::Map::new();
    for model in MODELS {
        let lines = run_lines(&options(model, backend));
        runs.insert(model.to_string(), Value::Array(lines));
    }
    // Raw detections of every frame with every box, for the comparison.
    let b = Backend::init(backend).expect("backend");
    let tables = RuntimeTables::load(&fixtures().join("runtime.json")).expect("tables");
    let mut det =
        Detector::load(b, &fixtures().join("colour_stateyolo.onnx"), &tables).expect("model");
    let mut pipe = FramePipeline::new(tables.num_classes(), PostprocessConfig::default());
    let mut frames = expand_frames(&[fixtures().join("frames")]).expect("frames");
    frames.push(fixtures().join("ambiguous.png"));
    let mut raw = Vec::new();
    for (i, f) in frames.iter().enumerate() {
        let mut prev = vec![0.0; tables.num_classes()];
        prev[i % tables.num_classes()] = 1.0;
        let d = pipe
            .detect(&mut det, &load_frame(f).expect("frame"), &prev)
            .expect("detects");
        raw.push(serde_json::to_value(d).expect("json"));
    }
    runs.insert("raw".into(), Value::Array(raw));
    Value::Object(runs)
}

#[test]
#[ignore = "run by onnxruntime_matches_tract in its own process"]
fn onnxruntime_child() {
    let out = std::env::var(CHILD_ENV).expect("child output path");
    let runs = all_runs(BackendKind::OnnxRuntime);
    let b = Backend::current().expect("a backend was initialised");
    assert_eq!(b.kind(), BackendKind::OnnxRuntime);
    assert!(b.library().is_some());
    std::fs::write(out, runs.to_string()).expect("write child output");
}

fn assert_close(a: &Value, b: &Value, path: &str) {
    match (a, b) {
        (Value::Number(x), Value::Number(y)) => {
            let (x, y) = (x.as_f64().expect("f64"), y.as_f64().expect("f64"));
            assert!(
                (x - y).abs() <= 1e-4 * (1.0 + x.abs()),
                "{path}: {x} vs {y}"
            );
        }
        (Value::Array(x), Value::Array(y)) => {
            assert_eq!(x.len(), y.len(), "{path}: lengths");
            for (i, (p, q)) in x.iter().zip(y).enumerate() {
                assert_close(p, q, &format!("{path}[{i}]"));
            }
        }
        (Value::Object(x), Value::Object(y)) => {
            let kx: Vec<_> = x.keys().collect();
            let ky: Vec<_> = y.keys().collect();
            assert_eq!(kx, ky, "{path}: keys");
            for (k, v) in x {
                assert_close(v, &y[k], &format!("{path}.{k}"));
            }
        }
        _ => assert_eq!(a, b, "{path}"),
    }
}

#[test]
fn onnxruntime_matches_tract() {
    let Some(lib) = onnxruntime_or_skip() else {
        return;
    };
    let dir = tempfile::tempdir().expect("tempdir");
    let out = dir.path().join("onnxruntime.json");
    let lib = lib.to_string_lossy().into_owned();
    let out_s = out.to_string_lossy().into_owned();
    run_child(
        "onnxruntime_child",
        &[("ORT_DYLIB_PATH", &lib), (CHILD_ENV, &out_s)],
    );
    let ort: Value =
        serde_json::from_str(&std::fs::read_to_string(&out).expect("child output")).expect("json");
    for model in MODELS {
        check_walk(ort[model].as_array().expect("lines"));
    }
    let tract = all_runs(BackendKind::Tract);
    assert_close(&tract, &ort, "runs");
}

#[test]
#[ignore = "run by a_missing_onnxruntime_says_how_to_install_it in its own process"]
fn onnxruntime_missing_child() {
    let err = Backend::init(BackendKind::OnnxRuntime)
        .unwrap_err()
        .to_string();
    assert!(err.contains("pip install onnxruntime==1.31.1"), "{err}");
    println!("ERROR MESSAGE: {err}");
}

#[test]
fn a_missing_onnxruntime_says_how_to_install_it() {
    let out = run_child(
        "onnxruntime_missing_child",
        &[("ORT_DYLIB_PATH", "/nonexistent/libonnxruntime.so.1.31.1")],
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("no such file exists"), "{text}");
    // A file that is not a library at all.
    let not_a_lib = fixtures().join("runtime.json");
    let out = run_child(
        "onnxruntime_missing_child",
        &[("ORT_DYLIB_PATH", &not_a_lib.to_string_lossy())],
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(text.contains("loading"), "{text}");
}

/// One flipped byte of a model once aborted the process (exit 134): tract
/// panicked inside ort's C API. The model is built first where a panic
/// can be caught, and refused with a reason.
#[test]
fn a_corrupted_model_is_an_error_not_an_abort() {
    let out = Command::new(env!("CARGO_BIN_EXE_asmc"))
        .args(["run", "--tables"])
        .arg(fixtures().join("runtime.json"))
        .arg("--model")
        .arg(fixtures().join("colour_yolo_one_byte_flipped.onnx"))
        .arg(fixtures().join("frames"))
        .output()
        .expect("asmc runs");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("not a valid ONNX model"), "{stderr}");
    assert!(!stderr.contains("panicked"), "{stderr}");
}

/// Writes the fixture frames as a lossless H.264 MP4 with its index first
/// (so that a cut-off copy still opens); `None` without ffmpeg, which CI
/// installs (there its absence fails the test).
fn fixture_video(dir: &Path) -> Option<PathBuf> {
    let clip = dir.join("walk.mp4");
    let made = std::process::Command::new("ffmpeg")
        .args([
            "-hide_banner",
            "-loglevel",
            "error",
            "-y",
            "-framerate",
            "30",
            "-i",
        ])
        .arg(fixtures().join("frames/%03d.png"))
        .args([
            "-c:v",
            "libx264rgb",
            "-qp",
            "0",
            "-pix_fmt",
            "rgb24",
            "-movflags",
            "+faststart",
        ])
        .arg(&clip)
        .status();
    match made {
        Ok(s) if s.success() => Some(clip),
        other => {
            assert!(
                std::env::var_os("CI").is_none(),
                "ffmpeg is needed under CI: {other:?}"
            );
            eprintln!("skipped: ffmpeg cannot make the fixture video ({other:?})");
            None
        }
    }
}

fn events_of(lines: &str) -> Vec<Value> {
    lines
        .lines()
        .map(|l| {
            let mut v: Value = serde_json::from_str(l).expect("json line");
            v.as_object_mut().expect("object").remove("t_ms");
            v
        })
        .collect()
}

/// A video of the frames gives the events of the frames; its events carry
/// the video's own times.
#[test]
fn a_video_gives_the_events_of_its_frames() {
    let dir = tempfile::tempdir().expect("tempdir");
    let Some(clip) = fixture_video(dir.path()) else {
        return;
    };
    let mut from_folder = Vec::new();
    run_quiet(
        &options("colour_stateyolo.onnx", BackendKind::Tract),
        &mut from_folder,
    )
    .expect("folder");
    let mut opts = options("colour_stateyolo.onnx", BackendKind::Tract);
    opts.frames = vec![clip.clone()];
    let mut from_video = Vec::new();
    let summary = run_quiet(&opts, &mut from_video).expect("video");
    let (folder, video) = (
        String::from_utf8(from_folder).expect("utf-8"),
        String::from_utf8(from_video).expect("utf-8"),
    );
    assert_eq!(events_of(&video), events_of(&folder));
    assert_eq!(summary.frames as usize, folder.lines().count());
    let times: Vec<f64> = video
        .lines()
        .map(|l| {
            serde_json::from_str::<Value>(l).expect("json")["t_ms"]
                .as_f64()
                .expect("t_ms")
        })
        .collect();
    assert_eq!(&times[..3], &[0.0, 33.3, 66.7]);

    // Every other frame at 15 fps.
    opts.fps = Some(15.0);
    let mut half = Vec::new();
    run_quiet(&opts, &mut half).expect("subsampled");
    let half = String::from_utf8(half).expect("utf-8");
    assert_eq!(
        half.lines().count(),
        folder.lines().count().div_ceil(2),
        "{half}"
    );
}

/// A video cut off in the middle: the events of the frames before the
/// cut, then an error that says where the video broke.
#[test]
fn a_truncated_video_reports_its_error_after_the_good_frames() {
    let dir = tempfile::tempdir().expect("tempdir");
    let Some(clip) = fixture_video(dir.path()) else {
        return;
    };
    let bytes = std::fs::read(&clip).expect("read");
    let cut = dir.path().join("cut.mp4");
    std::fs::write(&cut, &bytes[..bytes.len() * 2 / 3]).expect("write");
    let mut opts = options("colour_stateyolo.onnx", BackendKind::Tract);
    opts.frames = vec![cut];
    let mut out = Vec::new();
    let err = run_quiet(&opts, &mut out).expect_err("the cut video fails");
    let lines = String::from_utf8(out).expect("utf-8");
    let good = lines.lines().count();
    assert!(good > 0, "frames before the cut are processed");
    match &err {
        RunError::Video(VideoError::Decode { frames, .. }) => assert_eq!(*frames as usize, good),
        other => panic!("expected a video error, got {other}"),
    }
    assert!(err.to_string().contains("cut.mp4"), "{err}");

    opts.frames = vec![dir.path().join("missing.mp4")];
    std::fs::write(dir.path().join("missing.mp4"), b"not a video").expect("write");
    let err = run_quiet(&opts, &mut Vec::new()).expect_err("not a video");
    assert!(
        matches!(err, RunError::Video(VideoError::Decode { frames: 0, .. })),
        "{err}"
    );
}
