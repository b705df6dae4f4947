//! `asmc build` artifacts are consistent with each other and with
//! docs/formats.md, for every example.

mod common;

use asmc::runtime::tables::{ClassKind, RuntimeTables};
use serde_json::Value;
use std::collections::BTreeMap;
use std::path::Path;
use std::process::Command;

fn build(example: &str, out: &Path, extra: &[&str]) {
    let status = Command::new(env!("CARGO_BIN_EXE_asmc"))
        .current_dir(common::root())
        .args([
            "build",
            example,
            "-o",
            out.to_str().unwrap(),
            "--samples",
            "3",
        ])
        .args(extra)
        .status()
        .unwrap();
    assert!(status.success(), "build of {example} failed");
}

/// The files of a build (besides the meshes).
const BUILD_FILES: [&str; 6] = [
    "graph.json",
    "graph.dot",
    "runtime.json",
    "dataset.yaml",
    "render/jobs.jsonl",
    "manifest.json",
];

fn read_json(path: &Path) -> Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

/// The images of a build's jobs file, each as its record with the fields
/// of its state's scene added, after checking the header names the
/// manifest's build and every image follows the scene of its own state.
fn jobs(dir: &Path) -> Vec<Value> {
    let text = std::fs::read_to_string(dir.join("render/jobs.jsonl")).unwrap();
    let mut lines = text
        .lines()
        .map(|l| (l, serde_json::from_str::<Value>(l).unwrap()));
    let (_, header) = lines.next().expect("a header line");
    assert_eq!(header["format"], "asmc-render-job/2");
    assert_eq!(
        header["build_id"],
        read_json(&dir.join("manifest.json"))["build_id"]
    );
    let mut scene: Option<Value> = None;
    let mut images = Vec::new();
    for (text, line) in lines {
        if let Some(s) = line.get("scene") {
            // The renderer tells scene lines by this start, unparsed.
            assert!(text.starts_with("{\"scene\":{"), "{text}");
            scene = Some(s.clone());
            continue;
        }
        let scene = scene.as_ref().expect("a scene before the first image");
        assert_eq!(line["state"], scene["state"], "{line} after another scene");
        let mut image = scene.clone();
        image
            .as_object_mut()
            .unwrap()
            .extend(line.as_object().unwrap().clone());
        images.push(image);
    }
    images
}

#[test]
fn artifacts_agree_for_every_example() {
    for example in common::files("examples", &["asm"]) {
        let dir = tempfile::tempdir().unwrap();
        build(&example, dir.path(), &[]);
        let graph = read_json(&dir.path().join("graph.json"));
        assert_eq!(graph["format"], "asmc-graph/1");
        let states = graph["states"].as_array().unwrap();
        let text = std::fs::read_to_string(dir.path().join("runtime.json")).unwrap();
        let tables: RuntimeTables = serde_json::from_str(&text).unwrap();
        assert_eq!(tables.format, "asmc-runtime/1");
        // One class per state, in graph order, correct states first.
        assert_eq!(tables.classes.len(), states.len(), "{example}");
        let mut seen_error = false;
        for (c, s) in tables.classes.iter().zip(states) {
            assert_eq!(c.state, s["id"].as_str().unwrap());
            assert_eq!(c.index, s["index"].as_u64().unwrap() as usize);
            assert_eq!(c.present.len(), tables.parts.len());
            seen_error |= c.kind == ClassKind::Error;
            assert!(
                !(seen_error && c.kind == ClassKind::Correct),
                "{example}: correct after error"
            );
            if c.kind == ClassKind::Error {
                let repair = c.repair.as_ref().expect("errors have repairs");
                assert!(
                    !repair.is_empty() && c.cause.is_some(),
                    "{example} {}",
                    c.state
                );
                let back = c.return_to.expect("return class");
                assert_eq!(tables.classes[back].kind, ClassKind::Correct);
                assert_eq!(tables.classes[c.then.unwrap()].kind, ClassKind::Correct);
            }
            for &n in &c.next {
                assert_eq!(tables.classes[n].kind, ClassKind::Correct);
            }
        }
        // Every state has its jobs; each job names its class and a split.
        let jobs = jobs(dir.path());
        let mut per_state: BTreeMap<String, usize> = BTreeMap::new();
        for j in &jobs {
            let state = j["state"].as_str().unwrap().to_string();
            let class = j["class"].as_u64().unwrap() as usize;
            assert_eq!(tables.classes[class].state, state);
            assert!(["train", "val", "test"].contains(&j["split"].as_str().unwrap()));
            for o in j["objects"].as_array().unwrap() {
                let mesh = o["mesh"].as_str().unwrap();
                assert!(dir.path().join(mesh).is_file(), "{mesh} missing");
            }
            *per_state.entry(state).or_default() += 1;
        }
        assert_eq!(per_state.len(), states.len());
        assert!(per_state.values().all(|&n| n == 3));
        // dataset.yaml: nc and one name per class.
        let yaml: serde_yaml::Value = serde_yaml::from_str(
            &std::fs::read_to_string(dir.path().join("dataset.yaml")).unwrap(),
        )
        .unwrap();
        assert_eq!(yaml["nc"].as_u64().unwrap() as usize, states.len());
        assert_eq!(yaml["names"].as_mapping().unwrap().len(), states.len());
        // No `path`: ultralytics roots the splits at this file's folder, so
        // they are found from any working directory.
        assert!(yaml.get("path").is_none());
        for key in ["train", "val", "test"] {
            assert_eq!(yaml[key].as_str().unwrap(), format!("dataset/images/{key}"));
        }
    }
}

#[test]
fn builds_are_byte_identical_and_shards_partition_the_jobs() {
    let (a, b) = (tempfile::tempdir().unwrap(), tempfile::tempdir().unwrap());
    let example = "examples/drawer/drawer.asm";
    build(example, a.path(), &[]);
    build(example, b.path(), &[]);
    for f in BUILD_FILES {
        assert_eq!(
            std::fs::read(a.path().join(f)).unwrap(),
            std::fs::read(b.path().join(f)).unwrap(),
            "{f} differs between two builds"
        );
    }
    // Each image whole (its record and its scene), so that a shard must
    // give it the same split, seed and objects as the full file.
    let all: Vec<String> = jobs(a.path()).iter().map(Value::to_string).collect();
    let mut sharded = Vec::new();
    for i in 0..3 {
        let dir = tempfile::tempdir().unwrap();
        build(example, dir.path(), &["--shard", &format!("{i}/3")]);
        let images = jobs(dir.path());
        // Image k of the full list is in shard k mod 3.
        let expected: Vec<&String> = all.iter().skip(i).step_by(3).collect();
        let got: Vec<String> = images.iter().map(Value::to_string).collect();
        assert_eq!(got.iter().collect::<Vec<_>>(), expected, "shard {i}/3");
        sharded.extend(got);
        assert_eq!(
            read_json(&dir.path().join("manifest.json"))["shard"],
            format!("{i}/3")
        );
        // A part of the same build: the shards' images fill one dataset.
        assert_eq!(
            read_json(&dir.path().join("manifest.json"))["build_id"],
            read_json(&a.path().join("manifest.json"))["build_id"]
        );
    }
    sharded.sort();
    let mut all_sorted = all.clone();
    all_sorted.sort();
    assert_eq!(sharded, all_sorted);
}

/// Every state has a picture the tables name and the manifest lists; the
/// pictures are byte-identical between builds; `--no-pictures` leaves them
/// out, says so in the manifest (another build id) and the tables name none.
#[test]
fn state_pictures_are_named_by_the_tables_and_can_be_left_out() {
    let (a, b, c) = (
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
        tempfile::tempdir().unwrap(),
    );
    let example = "examples/drawer/drawer.asm";
    build(example, a.path(), &[]);
    build(example, b.path(), &[]);
    let tables = RuntimeTables::load(&a.path().join("runtime.json")).unwrap();
    let manifest = read_json(&a.path().join("manifest.json")).to_string();
    for class in &tables.classes {
        let picture = class.picture.as_deref().expect("every state has a picture");
        assert_eq!(picture, format!("pictures/{}.png", class.state));
        let bytes = std::fs::read(a.path().join(picture)).unwrap();
        assert!(bytes.starts_with(b"\x89PNG"), "{picture} is a PNG");
        assert_eq!(
            bytes,
            std::fs::read(b.path().join(picture)).unwrap(),
            "{picture} differs"
        );
        assert!(manifest.contains(picture), "the manifest lists {picture}");
    }
    let correct = tables
        .classes
        .iter()
        .filter(|c| c.kind == ClassKind::Correct);
    assert!(correct.clone().all(|c| c.done.is_some()));
    assert_eq!(tables.steps_total, Some(10));
    assert!(tables.classes[tables.start]
        .steps
        .iter()
        .all(|s| !s.title.is_empty()));

    build(example, c.path(), &["--no-pictures"]);
    assert!(!c.path().join("pictures").exists());
    let bare = RuntimeTables::load(&c.path().join("runtime.json")).unwrap();
    assert!(bare.classes.iter().all(|c| c.picture.is_none()));
    // The same states, classes and images: the same build (its dataset is
    // not another build's), though the manifests list other outputs.
    let id = |d: &Path| read_json(&d.join("manifest.json"))["build_id"].clone();
    assert_eq!(id(a.path()), id(c.path()));
    assert_ne!(
        read_json(&a.path().join("manifest.json"))["outputs"],
        read_json(&c.path().join("manifest.json"))["outputs"]
    );
    // Built again with pictures into the same folder, they are back.
    build(example, c.path(), &[]);
    assert_eq!(id(a.path()), id(c.path()));
}

#[test]
fn toy_car_has_the_industreal_state_codes() {
    let dir = tempfile::tempdir().unwrap();
    build("examples/toy_car/toy_car.asm", dir.path(), &[]);
    let tables: RuntimeTables =
        serde_json::from_str(&std::fs::read_to_string(dir.path().join("runtime.json")).unwrap())
            .unwrap();
    assert_eq!(tables.parts.len(), 11);
    let codes: Vec<String> = tables
        .classes
        .iter()
        .filter(|c| c.kind == ClassKind::Correct)
        .map(|c| c.present.iter().map(|p| p.to_string()).collect())
        .collect();
    // Every IndustReal class (issue 4), as the importer reads them.
    for code in asmc::import::industreal::codes::CLASS_CODES {
        assert!(
            codes.iter().any(|c| c == code),
            "code {code} is not a correct state"
        );
    }
}

#[test]
fn check_visibility_warns_about_a_hidden_newest_part() {
    // A small cube mounted inside a hollow-looking stack of big blocks is
    // hidden; the big block itself is not.
    let dir = tempfile::tempdir().unwrap();
    let asm = dir.path().join("hidden.asm");
    std::fs::write(
        &asm,
        "assembly hidden {
  connector peg fits hole
  part base { shape box(100, 100, 10)  mount a: hole at (0, 0, 5) facing +z  mount b: hole at (0, 0, -5) facing -z }
  part tiny { shape box(2, 2, 2)  mount m: peg at (0, 0, 1) facing +z }
  part big { shape box(60, 60, 60)  mount m: peg at (0, 0, -30) facing -z }
  start base
  step big { mount big.m on base.a }
  step tiny { mount tiny.m on base.b }
  render { image 128 x 128  min_visible 50 px }
}
",
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_asmc"))
        .args([
            "build",
            asm.to_str().unwrap(),
            "-o",
            dir.path().join("b").to_str().unwrap(),
            "--samples",
            "1",
            "--check-visibility",
        ])
        .output()
        .unwrap();
    assert!(out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("the newest part tiny shows"), "{stderr}");
    assert!(!stderr.contains("newest part big shows"), "{stderr}");
}

#[test]
fn a_split_that_rounds_to_no_image_is_a_warning_with_the_numbers() {
    let dir = tempfile::tempdir().unwrap();
    let run = |samples: &str| {
        let out = Command::new(env!("CARGO_BIN_EXE_asmc"))
            .args([
                "build",
                "examples/drawer/drawer.asm",
                "--no-pictures",
                "--samples",
                samples,
                "-o",
            ])
            .arg(dir.path().join(samples))
            .output()
            .unwrap();
        assert!(out.status.success());
        String::from_utf8(out.stderr).unwrap()
    };
    // The drawer's split is 70/10/20: of 4 images 3 train, 0 val, 1 test;
    // of 5, 4, 1, 0; of 6, 4, 1, 1.
    let stderr = run("4");
    assert!(
        stderr.contains(
            "warning: the val split gets no images: 10% of 4 image(s) per state rounds to 0 \
             (3 train, 0 val, 1 test per state); build with --samples 6 or more"
        ),
        "{stderr}"
    );
    assert!(!stderr.contains("the test split"), "{stderr}");
    assert!(run("5").contains("the test split gets no images"));
    assert!(!run("6").contains("split gets no images"));
}

#[test]
fn builds_do_not_depend_on_the_number_of_threads() {
    let src = tempfile::tempdir().unwrap();
    let file = src.path().join("row.asm");
    // More correct edges and states than one batch of the parallel
    // generation and emission holds.
    let text = common::pegs(80, common::PegOrder::OneAfterAnother, 0, true);
    std::fs::write(&file, text).unwrap();
    let build_with = |threads: &str| {
        let out = tempfile::tempdir().unwrap();
        let status = Command::new(env!("CARGO_BIN_EXE_asmc"))
            .env("RAYON_NUM_THREADS", threads)
            .args(["build", file.to_str().unwrap(), "-o"])
            .arg(out.path())
            .args(["--samples", "2"])
            .status()
            .unwrap();
        assert!(status.success());
        out
    };
    let (one, four) = (build_with("1"), build_with("4"));
    let graph = read_json(&one.path().join("graph.json"));
    let states = graph["states"].as_array().unwrap();
    assert!(
        states.len() > 200 && states.iter().any(|s| s["kind"] == "error"),
        "{} states: several batches of each stage",
        states.len()
    );
    for f in BUILD_FILES {
        assert!(
            std::fs::read(one.path().join(f)).unwrap()
                == std::fs::read(four.path().join(f)).unwrap(),
            "{f} differs between one thread and four"
        );
    }
}
