//! Parts' `material` blocks (docs/language.md#materials): what checking makes of them, how `asmc fmt`
//! writes them, and what a build hands the renderer (docs/formats.md#render-jobs).

mod common;

use asmc::model::Material;
use asmc::resolve::Checked;
use serde_json::Value;
use std::path::Path;
use std::process::Command;

const FIXTURE: &str = "tests/fixtures/language/material.asm";

fn materials() -> Vec<(String, Material)> {
    let (checked, diags, text) = common::check(FIXTURE);
    assert!(diags.items.is_empty(), "{text}");
    let Some(Checked::Assembly(model)) = checked else {
        panic!("{FIXTURE} is an assembly")
    };
    model
        .parts
        .iter()
        .map(|p| (p.name.clone(), p.material.clone()))
        .collect()
}

#[test]
fn fields_are_read_and_defaults_stay_unset() {
    let m = materials();
    // Relative to the working directory, as a mesh path is.
    let image = Some(Path::new("tests/fixtures/language/textures/checker.png").to_path_buf());
    let [(_, board), (_, peg), (_, cap), (_, wedge)] = &m[..] else {
        panic!("four parts: {m:?}")
    };
    assert_eq!(
        *board,
        Material {
            colour: None,
            roughness: Some(0.6),
            texture: image.clone(),
            normal_map: image.clone(),
        }
    );
    // `color` is `colour`; hex digits in either case.
    assert_eq!(peg.colour, Some([0xc9, 0xa4, 0x6e]));
    assert_eq!(peg.roughness, Some(1.0));
    assert_eq!(
        (cap.colour, &cap.texture),
        (Some([0x10, 0x20, 0x30]), &image)
    );
    assert_eq!(*wedge, Material::default());
}

#[test]
fn fmt_writes_a_material_on_one_line() {
    let text = "assembly a {\n  part p {\n    shape box(1, 1, 1)\n    material {\n      color   #AABBCC\n      roughness 0.25\n    }\n  }\n  start p\n}\n";
    let out = asmc::fmt::format_source(text).unwrap();
    assert!(
        out.contains("    material { color #AABBCC roughness 0.25 }\n"),
        "{out}"
    );
    assert_eq!(asmc::fmt::format_source(&out).unwrap(), out);
}

#[test]
fn the_jobs_carry_the_material_and_the_build_its_images() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("build");
    let status = Command::new(env!("CARGO_BIN_EXE_asmc"))
        .current_dir(common::root())
        .args([
            "build",
            FIXTURE,
            "-o",
            out.to_str().unwrap(),
            "--samples",
            "1",
        ])
        .output()
        .unwrap();
    assert!(
        status.status.success(),
        "{}",
        String::from_utf8_lossy(&status.stderr)
    );
    let jobs = std::fs::read_to_string(out.join("render/jobs.jsonl")).unwrap();
    let scene: Value = serde_json::from_str(jobs.lines().nth(1).unwrap()).unwrap();
    let material = |instance: &str| {
        let objects = scene["scene"]["objects"].as_array().unwrap();
        let o = objects.iter().find(|o| o["instance"] == instance).unwrap();
        o.get("material").cloned()
    };
    // One image, named by two parts and as a texture and a normal map, is copied once.
    let copy = "textures/board.png";
    assert_eq!(
        material("board"),
        Some(serde_json::json!({"roughness": 0.6, "texture": copy, "normal_map": copy}))
    );
    assert_eq!(
        material("peg"),
        Some(serde_json::json!({"colour": "#c9a46e", "roughness": 1}))
    );
    assert_eq!(
        material("cap"),
        Some(serde_json::json!({"colour": "#102030", "texture": copy}))
    );
    assert_eq!(material("wedge"), None, "no material: the renderer chooses");
    let source = common::root().join("tests/fixtures/language/textures/checker.png");
    assert_eq!(
        std::fs::read(out.join(copy)).unwrap(),
        std::fs::read(source).unwrap()
    );
    let copies: Vec<_> = std::fs::read_dir(out.join("textures")).unwrap().collect();
    assert_eq!(copies.len(), 1);
    let manifest = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    assert!(manifest.contains(copy), "the manifest lists the copy");
    assert!(
        Path::new(&out).join("meshes/board.stl").is_file(),
        "meshes are written as before"
    );
}

#[test]
fn a_jpeg_is_taken_by_its_name_in_any_case_and_its_first_bytes() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("scan.JPEG"),
        b"\xff\xd8\xff\xe0 rest of a JPEG",
    )
    .unwrap();
    std::fs::write(dir.path().join("fake.jpg"), b"GIF89a").unwrap();
    let asm = dir.path().join("a.asm");
    let source = |texture: &str| {
        format!("assembly a {{\n  part p {{\n    shape box(1, 1, 1)\n    material {{ texture \"{texture}\" }}\n  }}\n  start p\n}}\n")
    };
    let codes = |texture: &str| -> Vec<String> {
        std::fs::write(&asm, source(texture)).unwrap();
        let loaded = asmc::project::load(&asm, &asmc::resolve::LoadOptions::default()).unwrap();
        loaded
            .diagnostics
            .items
            .iter()
            .map(|d| d.code.to_string())
            .collect()
    };
    assert_eq!(codes("scan.JPEG"), Vec::<String>::new());
    assert_eq!(codes("fake.jpg"), ["asm::texture-unsupported"]);
}
