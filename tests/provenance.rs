//! Provenance end to end (docs/formats.md#provenance): a build's id in its
//! runtime.json and dataset.yaml, `asmc build` warning about a dataset of
//! another build, and `asmc run`, `serve` and `eval --model` warning
//! about (or, with `--strict`, refusing) a model whose build id is not the
//! tables', on both backends.

mod common;

use asmc::runtime::backend::find_onnxruntime;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn fixtures() -> PathBuf {
    common::root().join("tests/fixtures/runtime")
}

/// Appends a `metadata_props` entry (ModelProto field 14) to `model`: a
/// protobuf message may end with more fields, so the result is the same
/// model with the entry, as `onnx.helper.set_model_props` writes it.
fn with_build_id(model: &Path, build_id: &str, out: &Path) {
    fn field(tag: u8, bytes: &[u8]) -> Vec<u8> {
        let mut v = vec![tag];
        let mut n = bytes.len();
        loop {
            let b = (n & 0x7f) as u8;
            n >>= 7;
            if n == 0 {
                v.push(b);
                break;
            }
            v.push(b | 0x80);
        }
        v.extend_from_slice(bytes);
        v
    }
    let entry = [
        field(0x0a, asmc::runtime::provenance::METADATA_KEY.as_bytes()),
        field(0x12, build_id.as_bytes()),
    ]
    .concat();
    let mut bytes = std::fs::read(model).unwrap();
    bytes.extend(field((14 << 3) | 2, &entry));
    std::fs::write(out, bytes).unwrap();
}

/// The fixture tables with `build_id` set.
fn tables_of(build_id: &str, out: &Path) {
    let text = std::fs::read_to_string(fixtures().join("runtime.json")).unwrap();
    let mut doc: serde_json::Value = serde_json::from_str(&text).unwrap();
    doc["build_id"] = build_id.into();
    std::fs::write(out, serde_json::to_string(&doc).unwrap()).unwrap();
}

fn asmc(args: &[&str], envs: &[(&str, &Path)]) -> Output {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_asmc"));
    cmd.args(args);
    for (k, v) in envs {
        cmd.env(k, v);
    }
    cmd.output().unwrap()
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `asmc run` on the fixture frames with a model of build `model_id`
/// and tables of build `tables_id`.
fn run(
    backend: &str,
    model_id: &str,
    tables_id: &str,
    strict: bool,
    envs: &[(&str, &Path)],
) -> Output {
    let dir = tempfile::tempdir().unwrap();
    let (model, tables) = (dir.path().join("m.onnx"), dir.path().join("runtime.json"));
    with_build_id(&fixtures().join("colour_yolo.onnx"), model_id, &model);
    tables_of(tables_id, &tables);
    let frames = fixtures().join("frames");
    let mut args = vec![
        "run",
        "--backend",
        backend,
        "--tables",
        tables.to_str().unwrap(),
        "--model",
        model.to_str().unwrap(),
        frames.to_str().unwrap(),
    ];
    if strict {
        args.push("--strict");
    }
    asmc(&args, envs)
}

fn check_backend(backend: &str, envs: &[(&str, &Path)]) {
    let same = run(backend, "ab12cd34ef56aa", "ab12cd34ef56aa", true, envs);
    assert!(same.status.success(), "{backend}: {}", stderr(&same));
    assert!(
        !stderr(&same).contains("warning"),
        "{backend}: {}",
        stderr(&same)
    );

    let other = run(backend, "ffff00001111bb", "ab12cd34ef56aa", false, envs);
    assert!(other.status.success(), "{backend}: {}", stderr(&other));
    assert!(
        stderr(&other).contains("warning: model")
            && stderr(&other)
                .contains("trained on build ffff00001111 but the tables are of build ab12cd34ef56"),
        "{backend}: {}",
        stderr(&other)
    );
    assert!(!other.stdout.is_empty(), "a warning still runs the frames");

    let refused = run(backend, "ffff00001111bb", "ab12cd34ef56aa", true, envs);
    assert_eq!(
        refused.status.code(),
        Some(1),
        "{backend}: {}",
        stderr(&refused)
    );
    assert!(
        stderr(&refused).contains("--strict"),
        "{}",
        stderr(&refused)
    );
    assert!(refused.stdout.is_empty(), "nothing runs after a refusal");
}

#[test]
fn run_warns_or_refuses_a_model_of_another_build_on_tract() {
    check_backend("tract", &[]);
}

#[test]
fn run_warns_or_refuses_a_model_of_another_build_on_onnxruntime() {
    match find_onnxruntime() {
        Ok(lib) => check_backend("onnxruntime", &[("ORT_DYLIB_PATH", &lib)]),
        Err(e) if std::env::var("ASMC_REQUIRE_ONNXRUNTIME").as_deref() == Ok("1") => {
            panic!("ASMC_REQUIRE_ONNXRUNTIME=1 but {e}")
        }
        Err(e) => eprintln!("SKIPPED onnxruntime test: {e}"),
    }
}

#[test]
fn a_model_without_a_build_id_runs_but_strict_refuses_it() {
    let dir = tempfile::tempdir().unwrap();
    let tables = dir.path().join("runtime.json");
    tables_of("ab12cd34ef56aa", &tables);
    let model = fixtures().join("colour_yolo.onnx");
    let args = |strict: bool| {
        let mut a = vec![
            "run".to_string(),
            "--tables".into(),
            tables.display().to_string(),
            "--model".into(),
            model.display().to_string(),
            fixtures().join("frames").display().to_string(),
        ];
        if strict {
            a.push("--strict".into());
        }
        a
    };
    let plain = Command::new(env!("CARGO_BIN_EXE_asmc"))
        .args(args(false))
        .output()
        .unwrap();
    assert!(
        plain.status.success() && !stderr(&plain).contains("warning"),
        "{}",
        stderr(&plain)
    );
    let strict = Command::new(env!("CARGO_BIN_EXE_asmc"))
        .args(args(true))
        .output()
        .unwrap();
    assert_eq!(strict.status.code(), Some(1));
    assert!(
        stderr(&strict).contains("carries no build id"),
        "{}",
        stderr(&strict)
    );
}

#[test]
fn serve_and_eval_refuse_with_strict() {
    let dir = tempfile::tempdir().unwrap();
    let (model, tables) = (dir.path().join("m.onnx"), dir.path().join("runtime.json"));
    with_build_id(
        &fixtures().join("colour_yolo.onnx"),
        "ffff00001111bb",
        &model,
    );
    tables_of("ab12cd34ef56aa", &tables);
    let (m, t) = (model.to_str().unwrap(), tables.to_str().unwrap());
    // Refused before it listens: the command ends by itself.
    let serve = asmc(
        &[
            "serve",
            "--tables",
            t,
            "--model",
            m,
            "--listen",
            "127.0.0.1:0",
            "--strict",
        ],
        &[],
    );
    assert_eq!(serve.status.code(), Some(1), "{}", stderr(&serve));
    assert!(
        stderr(&serve).contains("another build"),
        "{}",
        stderr(&serve)
    );

    let labels = dir.path().join("labels");
    std::fs::create_dir(&labels).unwrap();
    let frames = fixtures().join("frames");
    let eval = |strict: bool| {
        let mut a = vec![
            "eval",
            "--labels",
            labels.to_str().unwrap(),
            "--images",
            frames.to_str().unwrap(),
            "--model",
            m,
            "--tables",
            t,
        ];
        if strict {
            a.push("--strict");
        }
        asmc(&a, &[])
    };
    let warned = eval(false);
    assert!(
        stderr(&warned).contains("warning: model")
            && stderr(&warned).contains("trained on build ffff00001111"),
        "{}",
        stderr(&warned)
    );
    let refused = eval(true);
    assert_eq!(refused.status.code(), Some(1), "{}", stderr(&refused));
    assert!(
        stderr(&refused).contains("--strict"),
        "{}",
        stderr(&refused)
    );
}

#[test]
fn a_build_carries_its_id_and_warns_about_a_dataset_of_another_build() {
    let out = tempfile::tempdir().unwrap();
    let drawer = common::root().join("examples/drawer/drawer.asm");
    let build = |samples: &str| {
        common::asmc_ok(
            Command::new(env!("CARGO_BIN_EXE_asmc"))
                .args(["build", drawer.to_str().unwrap(), "-o"])
                .arg(out.path())
                .args(["--samples", samples, "--no-pictures"]),
        )
    };
    build("6");
    let manifest: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("manifest.json")).unwrap())
            .unwrap();
    let id = manifest["build_id"].as_str().unwrap().to_string();
    let tables: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.path().join("runtime.json")).unwrap())
            .unwrap();
    assert_eq!(tables["build_id"], id.as_str());
    let yaml = std::fs::read_to_string(out.path().join("dataset.yaml")).unwrap();
    assert!(yaml.contains(&format!("build_id: \"{id}\"\n")), "{yaml}");

    // The renderer's stamp of this build: a rebuild with the same inputs is quiet.
    let stamp = out
        .path()
        .join("dataset")
        .join(asmc::project::dataset_stamp::PATH);
    std::fs::create_dir_all(stamp.parent().unwrap()).unwrap();
    std::fs::write(
        &stamp,
        format!("{{\"format\": \"asmc-dataset-stamp/1\", \"build_id\": \"{id}\"}}"),
    )
    .unwrap();
    let again = build("6");
    assert!(
        !stderr(&again).contains("another build"),
        "{}",
        stderr(&again)
    );
    // Other options, another build: the kept dataset is named.
    let other = build("7");
    let text = stderr(&other);
    assert!(
        text.contains("holds images rendered from another build") && text.contains(&id[..12]),
        "{text}"
    );
}
