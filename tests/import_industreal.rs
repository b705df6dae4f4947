//! `asmc import industreal`: a small fixture in IndustReal's recordings
//! layout (SPLIT/RECORDING/rgb/*.jpg and OD_labels.json, the COCO file of
//! the assembly-state boxes) imported against the toy car's build, with
//! the exact mapping of IndustReal's state codes to the build's classes,
//! the labels written, the counts reported, and the refusals.

mod common;

use asmc::import::industreal::codes::CLASS_CODES as CODES;
use serde_json::{json, Value};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

fn asmc() -> Command {
    Command::new(env!("CARGO_BIN_EXE_asmc"))
}

/// The toy car's build (tables only), made once for all tests, in cargo's
/// scratch folder for integration tests (rebuilt on every run).
fn toy_car() -> &'static Path {
    static BUILD: OnceLock<PathBuf> = OnceLock::new();
    BUILD.get_or_init(|| {
        let out = Path::new(env!("CARGO_TARGET_TMPDIR")).join("import_industreal/toy_car");
        common::asmc_ok(
            asmc()
                .arg("build")
                .arg(common::root().join("examples/toy_car/toy_car.asm"))
                .arg("-o")
                .arg(&out)
                .args(["--samples", "1", "--no-pictures"]),
        );
        out
    })
}

fn read_json(path: &Path) -> Value {
    serde_json::from_slice(&std::fs::read(path).expect("read")).expect("json")
}

/// IndustReal's class table as its OD_labels.json categories: id 0 the
/// background, 1-22 the codes, 23 the error class. The assertions below
/// name the codes they expect literally, so a wrong entry of the table
/// shows.
fn categories(by_name: bool) -> Value {
    let mut cats = vec![json!({"id": 0, "name": "background"})];
    for (i, code) in CODES.iter().enumerate() {
        // Some files name a category by its class number only; the id
        // then says the code.
        let name = if by_name {
            code.to_string()
        } else {
            format!("{}", i + 1)
        };
        cats.push(json!({"id": i + 1, "name": name}));
    }
    cats.push(json!({"id": 23, "name": "error_state"}));
    Value::Array(cats)
}

/// One frame of a recording: its file, whether rgb/ holds it, and its
/// boxes as (category id, COCO `[x, y, w, h]` in pixels of 1280 x 720).
struct Frame {
    file: &'static str,
    on_disk: bool,
    boxes: Vec<(i64, [f64; 4])>,
}

fn frame(file: &'static str, boxes: Vec<(i64, [f64; 4])>) -> Frame {
    Frame {
        file,
        on_disk: true,
        boxes,
    }
}

fn recording(root: &Path, split: &str, name: &str, by_name: bool, frames: &[Frame]) {
    let dir = root.join(split).join(name);
    std::fs::create_dir_all(dir.join("rgb")).expect("mkdir");
    let mut images = Vec::new();
    let mut annotations = Vec::new();
    for (id, f) in frames.iter().enumerate() {
        if f.on_disk {
            let shade = u8::try_from(id * 40).expect("shade");
            image::RgbImage::from_pixel(16, 9, image::Rgb([shade, 90, 200]))
                .save(dir.join("rgb").join(f.file))
                .expect("frame");
        }
        images.push(json!({"id": id, "file_name": f.file, "width": 1280, "height": 720}));
        for (category, bbox) in &f.boxes {
            annotations.push(json!({
                "id": annotations.len(), "image_id": id, "category_id": category,
                "bbox": bbox, "area": bbox[2] * bbox[3], "iscrowd": 0,
            }));
        }
    }
    let coco =
        json!({"images": images, "annotations": annotations, "categories": categories(by_name)});
    std::fs::write(
        dir.join("OD_labels.json"),
        serde_json::to_string_pretty(&coco).expect("json"),
    )
    .expect("write");
}

const BOX: [f64; 4] = [320.0, 180.0, 640.0, 360.0];
const UNKNOWN_CATEGORY: i64 = 99;

/// Four recordings over the three splits. Imported: 6 frames (classes of
/// codes 1, 5, 13, 22, 10 and 13 again); left out: one frame without
/// boxes, one of the error class, one whose code matches no correct
/// state (both rear chassis at once), one of an unknown category, one
/// with two states; one OD_labels.json entry has no frame on disk.
fn fixture(root: &Path) {
    // Category names are the codes, as IndustReal's COCO files have them.
    recording(
        root,
        "train",
        "01_assy_0_1",
        true,
        &[
            frame("000000.jpg", vec![(1, BOX)]),
            frame("000001.jpg", vec![(5, BOX)]),
            frame("000002.jpg", vec![(23, BOX)]),
            frame("000003.jpg", vec![]),
            frame("000004.jpg", vec![(24, BOX)]),
            frame("000005.jpg", vec![(1, BOX), (5, [0.0, 0.0, 10.0, 10.0])]),
        ],
    );
    // Category names are class numbers: the id table says the code. The
    // first box reaches past the image's left edge and is clipped.
    recording(
        root,
        "train",
        "02_main_0_1",
        false,
        &[
            frame("000000.jpg", vec![(13, [-128.0, 72.0, 384.0, 288.0])]),
            frame("000001.png", vec![(UNKNOWN_CATEGORY, BOX)]),
            frame("000002.jpg", vec![(13, BOX)]),
        ],
    );
    recording(
        root,
        "val",
        "03_main_1_1",
        true,
        &[frame("000000.jpg", vec![(22, BOX)])],
    );
    recording(
        root,
        "test",
        "04_assy_2_1",
        true,
        &[
            frame("000000.jpg", vec![(10, BOX)]),
            Frame {
                file: "000001.jpg",
                on_disk: false,
                boxes: vec![(10, BOX)],
            },
        ],
    );
    // Category 24 is not in IndustReal's table: give it a code that no
    // correct state of the toy car has (the long and the short rear
    // chassis on the same holes).
    let path = root.join("train/01_assy_0_1/OD_labels.json");
    let mut coco = read_json(&path);
    coco["categories"]
        .as_array_mut()
        .expect("categories")
        .push(json!({"id": 24, "name": "11111111111"}));
    std::fs::write(&path, coco.to_string()).expect("write");
}

fn import(recordings: &Path, build: &Path, out: &Path) -> Output {
    asmc()
        .args(["import", "industreal"])
        .arg(recordings)
        .arg("--build")
        .arg(build)
        .arg("-o")
        .arg(out)
        .output()
        .expect("asmc runs")
}

fn stderr(out: &Output) -> String {
    String::from_utf8_lossy(&out.stderr).into_owned()
}

/// Every file under `dir` (relative path -> bytes).
fn tree(dir: &Path) -> BTreeMap<String, Vec<u8>> {
    let mut files = BTreeMap::new();
    let mut todo = vec![dir.to_path_buf()];
    while let Some(d) = todo.pop() {
        for entry in std::fs::read_dir(&d).expect("read_dir") {
            let path = entry.expect("entry").path();
            if path.is_dir() {
                todo.push(path);
            } else {
                let rel = path.strip_prefix(dir).expect("inside");
                files.insert(
                    rel.to_string_lossy().into_owned(),
                    std::fs::read(&path).expect("read"),
                );
            }
        }
    }
    files
}

/// The build's class of a code: the correct class whose presence vector
/// is the code, as the toy car's README tabulates.
fn class_of(tables: &Value, code: &str) -> (usize, String) {
    let hits: Vec<&Value> = tables["classes"]
        .as_array()
        .expect("classes")
        .iter()
        .filter(|c| c["kind"] == "correct")
        .filter(|c| {
            let bits: String = c["present"]
                .as_array()
                .expect("present")
                .iter()
                .map(|b| if b == 0 { '0' } else { '1' })
                .collect();
            bits == code
        })
        .collect();
    assert_eq!(hits.len(), 1, "one correct state has the parts of {code}");
    let c = hits[0];
    (
        usize::try_from(c["index"].as_u64().expect("index")).expect("index"),
        c["state"].as_str().expect("state").to_string(),
    )
}

#[test]
fn industreal_codes_become_the_toy_cars_classes_with_the_split_kept() {
    let dir = tempfile::tempdir().expect("tmp");
    let recordings = dir.path().join("recordings");
    fixture(&recordings);
    let out = dir.path().join("real");
    let run = import(&recordings, toy_car(), &out);
    assert!(run.status.success(), "{}", stderr(&run));
    assert!(
        !stderr(&run).contains("are not the toy car's"),
        "{}",
        stderr(&run)
    );
    let tables = read_json(&toy_car().join("runtime.json"));
    let class = |n: usize| class_of(&tables, CODES[n - 1]);
    let (c1, c5, c10, c13, c22) = (class(1), class(5), class(10), class(13), class(22));
    assert_eq!(c1.0, tables["start"].as_u64().expect("start") as usize);

    let label = |rel: &str| std::fs::read_to_string(out.join(rel)).expect(rel);
    let centred = |c: usize| format!("{c} 0.500000 0.500000 0.500000 0.500000\n");
    assert_eq!(label("labels/train/01_assy_0_1_000000.txt"), centred(c1.0));
    assert_eq!(label("labels/train/01_assy_0_1_000001.txt"), centred(c5.0));
    // x from -128 clipped to 0: 0..256 of 1280, y 72..360 of 720.
    assert_eq!(
        label("labels/train/02_main_0_1_000000.txt"),
        format!("{} 0.100000 0.300000 0.200000 0.400000\n", c13.0)
    );
    assert_eq!(label("labels/train/02_main_0_1_000002.txt"), centred(c13.0));
    assert_eq!(label("labels/val/03_main_1_1_000000.txt"), centred(c22.0));
    assert_eq!(label("labels/test/04_assy_2_1_000000.txt"), centred(c10.0));

    let files = tree(&out);
    let images: Vec<&str> = files
        .keys()
        .filter(|f| f.starts_with("images/"))
        .map(String::as_str)
        .collect();
    assert_eq!(
        images,
        [
            "images/test/04_assy_2_1_000000.jpg",
            "images/train/01_assy_0_1_000000.jpg",
            "images/train/01_assy_0_1_000001.jpg",
            "images/train/02_main_0_1_000000.jpg",
            "images/train/02_main_0_1_000002.jpg",
            "images/val/03_main_1_1_000000.jpg",
        ]
    );
    assert_eq!(
        files["images/val/03_main_1_1_000000.jpg"],
        std::fs::read(recordings.join("val/03_main_1_1/rgb/000000.jpg")).expect("frame"),
        "the image is the recording's frame, unchanged"
    );
    assert_eq!(files.keys().filter(|f| f.starts_with("labels/")).count(), 6);

    // data.yaml names every class number's state, so that the numbers
    // stay tied to this build.
    let yaml = label("data.yaml");
    let classes = tables["classes"].as_array().expect("classes");
    assert!(yaml.contains("\nnames:\n"), "{yaml}");
    for c in classes {
        let line = format!("\n  {}: {}\n", c["index"], c["state"].as_str().expect("id"));
        assert!(yaml.contains(&line), "{line:?} in {yaml}");
    }

    let text = stderr(&run);
    let expect = [
        "imported 6 frames (train 4, val 1, test 1)".to_string(),
        format!("  class {:<3} {:<6} 1 frames", c1.0, c1.1),
        format!("  class {:<3} {:<6} 2 frames", c13.0, c13.1),
        format!("  10000000000      2 boxes -> {} (class {})", c1.1, c1.0),
        format!("  11100000000      2 boxes -> {} (class {})", c5.1, c5.0),
        format!("  11110111111      2 boxes -> {} (class {})", c13.1, c13.0),
        "  11111111111      1 boxes -> no correct state with these parts: not imported".to_string(),
        "  error_state      1 boxes -> IndustReal's error class: no state, not imported".to_string(),
        format!("  category {UNKNOWN_CATEGORY}   1 boxes -> neither a state code nor the error class: not imported"),
        "skipped 5 frames".to_string(),
        "       1  no annotation".to_string(),
        "       1  IndustReal's error class (error_state)".to_string(),
        "       1  code matches no correct state of the build".to_string(),
        "       1  category is neither a state code nor the error class".to_string(),
        "       1  boxes of two different states in one frame".to_string(),
        "warning: 1 entries of OD_labels.json have no frame in rgb/ (not imported)".to_string(),
    ];
    for line in expect {
        assert!(
            text.lines().any(|l| l.starts_with(&line)),
            "{line:?} in\n{text}"
        );
    }

    let record = read_json(&out.join("import.json"));
    assert_eq!(record["format"], "asmc-import/1");
    assert_eq!(record["source"], "industreal");
    assert_eq!(record["assembly"], "toy_car");
    let summary = &record["summary"];
    assert_eq!(summary["frames"], json!({"test": 1, "train": 4, "val": 1}));
    assert_eq!(
        summary["skipped"],
        json!({"no_annotation": 1, "error_state": 1, "no_state": 1,
               "unknown_category": 1, "mixed_states": 1})
    );
    assert_eq!(summary["missing_frames"], 1);
    let codes: Vec<(String, Value, usize)> = summary["codes"]
        .as_array()
        .expect("codes")
        .iter()
        .map(|c| {
            (
                c["code"].as_str().expect("code").to_string(),
                c["class"].clone(),
                c["boxes"].as_u64().expect("boxes") as usize,
            )
        })
        .collect();
    assert_eq!(
        codes,
        [
            ("10000000000".to_string(), json!(c1.0), 2),
            ("11100000000".to_string(), json!(c5.0), 2),
            ("11101111111".to_string(), json!(c22.0), 1),
            ("11110111110".to_string(), json!(c10.0), 1),
            ("11110111111".to_string(), json!(c13.0), 2),
            ("11111111111".to_string(), Value::Null, 1),
            ("error_state".to_string(), Value::Null, 1),
        ]
    );
}

#[test]
fn an_import_is_byte_identical_when_repeated_and_replaces_its_previous_self() {
    let dir = tempfile::tempdir().expect("tmp");
    let recordings = dir.path().join("recordings");
    fixture(&recordings);
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    for out in [&a, &b, &a] {
        let run = import(&recordings, toy_car(), out);
        assert!(run.status.success(), "{}", stderr(&run));
    }
    assert_eq!(tree(&a), tree(&b));
    // A recording gone from the source is gone from the next import.
    std::fs::remove_dir_all(recordings.join("val")).expect("rm");
    let run = import(&recordings, toy_car(), &a);
    assert!(run.status.success(), "{}", stderr(&run));
    assert!(!a.join("images/val/03_main_1_1_000000.jpg").exists());
    assert!(!a.join("labels/val/03_main_1_1_000000.txt").exists());
    assert!(a.join("images/test/04_assy_2_1_000000.jpg").exists());
}

fn refused(recordings: &Path, build: &Path, out: &Path, code: i32, message: &str) -> String {
    let run = import(recordings, build, out);
    let text = stderr(&run);
    assert_eq!(run.status.code(), Some(code), "{text}");
    assert!(text.contains(message), "{message:?} in\n{text}");
    assert!(!out.join("import.json").exists(), "nothing written: {text}");
    text
}

#[test]
fn bad_recordings_are_refused_with_the_file_and_what_is_wrong() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = dir.path().join("out");
    let build = toy_car();

    let missing = dir.path().join("no-such-folder");
    refused(&missing, build, &out, 2, "no such directory");

    let empty = dir.path().join("empty");
    std::fs::create_dir_all(&empty).expect("mkdir");
    refused(
        &empty,
        build,
        &out,
        1,
        "holds no recordings: expected train/, val/, test/",
    );

    let garbled = dir.path().join("garbled");
    fixture(&garbled);
    let labels = garbled.join("val/03_main_1_1/OD_labels.json");
    std::fs::write(&labels, "{\n  \"images\": [\n    {\"id\": 0,, }\n").expect("write");
    refused(
        &garbled,
        build,
        &out,
        1,
        &format!(
            "{}:3:14: not a COCO detection file (key must be a string)",
            labels.display()
        ),
    );

    let no_labels = dir.path().join("no-labels");
    fixture(&no_labels);
    let labels = no_labels.join("test/04_assy_2_1/OD_labels.json");
    std::fs::remove_file(&labels).expect("rm");
    refused(&no_labels, build, &out, 1, "OD_labels.json`: missing");

    let no_rgb = dir.path().join("no-rgb");
    fixture(&no_rgb);
    std::fs::remove_dir_all(no_rgb.join("val/03_main_1_1/rgb")).expect("rm");
    refused(&no_rgb, build, &out, 1, "03_main_1_1`: has no rgb/ folder");

    // `01_assy` + `0_1_000000.jpg` is the output name of `01_assy_0_1` +
    // `000000.jpg`.
    let clash = dir.path().join("clash");
    fixture(&clash);
    recording(
        &clash,
        "train",
        "01_assy",
        true,
        &[frame("0_1_000000.jpg", vec![(1, BOX)])],
    );
    refused(
        &clash,
        build,
        &out,
        1,
        "would be images/train/01_assy_0_1_000000.jpg beside",
    );

    let dangling = dir.path().join("dangling");
    fixture(&dangling);
    let labels = dangling.join("val/03_main_1_1/OD_labels.json");
    let mut coco = read_json(&labels);
    coco["annotations"][0]["image_id"] = json!(7);
    std::fs::write(&labels, coco.to_string()).expect("write");
    refused(
        &dangling,
        build,
        &out,
        1,
        "annotation 0 names image_id 7, which `images` does not list",
    );
}

#[test]
fn a_build_or_output_that_does_not_fit_is_refused() {
    let dir = tempfile::tempdir().expect("tmp");
    let recordings = dir.path().join("recordings");
    fixture(&recordings);
    let out = dir.path().join("out");

    let text = refused(
        &recordings,
        &dir.path().join("recordings"),
        &out,
        2,
        "runtime.json",
    );
    assert!(text.contains("help: --build names the folder"), "{text}");

    let drawer = dir.path().join("drawer");
    common::asmc_ok(
        asmc()
            .arg("build")
            .arg(common::root().join("tests/fixtures/language/drawer.asm"))
            .arg("-o")
            .arg(&drawer)
            .args(["--samples", "1", "--no-pictures"]),
    );
    refused(
        &recordings,
        &drawer,
        &out,
        1,
        "has 5 part instances; IndustReal's state codes have one bit for each of its 11 components",
    );

    let foreign = dir.path().join("mine");
    std::fs::create_dir_all(&foreign).expect("mkdir");
    std::fs::write(foreign.join("notes.txt"), "my own file").expect("write");
    refused(
        &recordings,
        toy_car(),
        &foreign,
        2,
        "not empty and not a previous import",
    );
    assert_eq!(
        std::fs::read_to_string(foreign.join("notes.txt")).expect("kept"),
        "my own file"
    );
}

/// Any 11-part build fits the codes' width; one whose parts are not the toy
/// car's (the drawer has 11 too) is imported with a warning that says so.
#[test]
fn another_eleven_part_build_is_imported_with_a_warning() {
    let dir = tempfile::tempdir().expect("tmp");
    let recordings = dir.path().join("recordings");
    fixture(&recordings);
    let drawer = dir.path().join("drawer");
    common::asmc_ok(
        asmc()
            .arg("build")
            .arg(common::root().join("examples/drawer/drawer.asm"))
            .arg("-o")
            .arg(&drawer)
            .args(["--samples", "1", "--no-pictures"]),
    );
    let run = import(&recordings, &drawer, &dir.path().join("out"));
    assert!(run.status.success(), "{}", stderr(&run));
    let text = stderr(&run);
    assert!(
        text.contains("warning: the parts of `drawer` are not the toy car's in IndustReal's order (bit 1 is `"),
        "{text}"
    );
    assert!(text.contains("examples/toy_car/toy_car.asm"), "{text}");
}
