//! `asmc export gltf`: the drawer's states as .glb files, read back here:
//! the container, the scenes, the marking of the newest and the wrong part,
//! the ghost of an error's correct pose, y-up poses, shared geometry.
//! (tools/check_gltf.sh runs the Khronos validator over them, and
//! render/tests/test_gltf_import.py imports them into Blender.)

mod common;

use serde_json::Value;
use std::path::Path;
use std::process::Command;

fn export(out: &Path, extra: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_asmc"))
        .args(["export", "gltf"])
        .arg(common::root().join("examples/drawer/drawer.asm"))
        .arg("-o")
        .arg(out)
        .args(extra)
        .output()
        .expect("asmc runs")
}

/// The JSON chunk and the length of the BIN chunk of a .glb.
fn read_glb(path: &Path) -> (Value, usize) {
    let b = std::fs::read(path).expect("glb");
    let word = |at: usize| u32::from_le_bytes(b[at..at + 4].try_into().expect("4 bytes")) as usize;
    assert_eq!(&b[0..4], b"glTF");
    assert_eq!(word(4), 2, "version 2");
    assert_eq!(word(8), b.len(), "the header's length is the file's");
    let json_len = word(12);
    assert_eq!(&b[16..20], b"JSON");
    assert_eq!(json_len % 4, 0);
    let doc = serde_json::from_slice(&b[20..20 + json_len]).expect("json chunk");
    let bin = 20 + json_len;
    assert_eq!(&b[bin + 4..bin + 8], b"BIN\0");
    (doc, word(bin))
}

/// A pose of graph.json (row-major, z-up) as glTF's column-major y-up matrix.
fn y_up(pose: &Value) -> Vec<f64> {
    let m: Vec<Vec<f64>> = pose
        .as_array()
        .expect("rows")
        .iter()
        .map(|r| {
            r.as_array()
                .expect("row")
                .iter()
                .map(|v| v.as_f64().expect("f"))
                .collect()
        })
        .collect();
    // C = (x, y, z) -> (x, z, -y); C * M * C^T.
    let c = [
        [1.0, 0.0, 0.0, 0.0],
        [0.0, 0.0, 1.0, 0.0],
        [0.0, -1.0, 0.0, 0.0],
        [0.0, 0.0, 0.0, 1.0],
    ];
    let mul = |a: &dyn Fn(usize, usize) -> f64, b: &dyn Fn(usize, usize) -> f64| {
        let mut r = [[0.0; 4]; 4];
        for (i, row) in r.iter_mut().enumerate() {
            for (j, v) in row.iter_mut().enumerate() {
                *v = (0..4).map(|k| a(i, k) * b(k, j)).sum();
            }
        }
        r
    };
    let cm = mul(&|i, k| c[i][k], &|k, j| m[k][j]);
    let r = mul(&|i, k| cm[i][k], &|k, j| c[j][k]);
    (0..16).map(|n| r[n % 4][n / 4]).collect()
}

fn node_matrix(node: &Value) -> Vec<f64> {
    match node.get("matrix") {
        Some(m) => m
            .as_array()
            .expect("matrix")
            .iter()
            .map(|v| v.as_f64().expect("f"))
            .collect(),
        None => (0..16)
            .map(|n| if n % 5 == 0 { 1.0 } else { 0.0 })
            .collect(),
    }
}

fn close(a: &[f64], b: &[f64]) -> bool {
    a.iter().zip(b).all(|(x, y)| (x - y).abs() < 1e-9)
}

#[test]
fn an_error_state_marks_the_wrong_part_and_ghosts_its_correct_pose() {
    let dir = tempfile::tempdir().expect("tmp");
    common::asmc_ok(
        Command::new(env!("CARGO_BIN_EXE_asmc"))
            .arg("build")
            .arg(common::root().join("examples/drawer/drawer.asm"))
            .arg("-o")
            .arg(dir.path().join("build"))
            .args(["--samples", "1", "--no-pictures"]),
    );
    let graph: Value =
        serde_json::from_slice(&std::fs::read(dir.path().join("build/graph.json")).expect("graph"))
            .expect("json");
    let state = |id: &str| {
        graph["states"]
            .as_array()
            .expect("states")
            .iter()
            .find(|s| s["id"] == id)
            .expect("state")
            .clone()
    };
    let out = export(&dir.path().join("glb"), &["--state", "E4,S2"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // E4: side[0] mounted on back.l1 turned by 180 degrees, made in S1 on the way to S2.
    let (doc, bin) = read_glb(&dir.path().join("glb/E4.glb"));
    assert_eq!(doc["asset"]["version"], "2.0");
    assert_eq!(doc["buffers"][0]["byteLength"].as_u64(), Some(bin as u64));
    let scene = &doc["scenes"][0];
    assert_eq!(scene["name"], "E4");
    assert_eq!(scene["extras"]["asmc_kind"], "error");
    let nodes: Vec<&Value> = scene["nodes"]
        .as_array()
        .expect("roots")
        .iter()
        .map(|n| &doc["nodes"][n.as_u64().expect("i") as usize])
        .collect();
    let e4 = state("E4");
    let placed = e4["parts"].as_array().expect("parts");
    assert_eq!(
        nodes.len(),
        placed.len() + 1,
        "the placed parts and one ghost"
    );
    for p in placed {
        let node = nodes
            .iter()
            .find(|n| n["name"] == p["instance"])
            .expect("a node per placed part");
        assert!(
            close(&node_matrix(node), &y_up(&p["pose"])),
            "{node} vs {p}"
        );
        let role = if p["instance"] == "side[0]" {
            "wrong"
        } else {
            "assembly"
        };
        assert_eq!(node["extras"]["asmc_role"], role, "{node}");
    }
    let ghost = nodes
        .iter()
        .find(|n| n["extras"]["asmc_role"] == "ghost")
        .expect("ghost");
    assert_eq!(ghost["name"], "side[0] (correct pose)");
    let s2 = state("S2");
    let correct = s2["parts"]
        .as_array()
        .expect("parts")
        .iter()
        .find(|p| p["instance"] == "side[0]")
        .expect("side in S2");
    assert!(close(&node_matrix(ghost), &y_up(&correct["pose"])));
    let material = |n: &Value| {
        let mesh = &doc["meshes"][n["mesh"].as_u64().expect("mesh") as usize];
        doc["materials"][mesh["primitives"][0]["material"].as_u64().expect("m") as usize].clone()
    };
    assert_eq!(material(ghost)["alphaMode"], "BLEND");
    let wrong = nodes.iter().find(|n| n["name"] == "side[0]").expect("side");
    assert_eq!(material(wrong)["name"], "wrong");
    // The wrong side and its ghost share the side's geometry.
    let position = |n: &Value| {
        doc["meshes"][n["mesh"].as_u64().expect("mesh") as usize]["primitives"][0]["attributes"]
            ["POSITION"]
            .clone()
    };
    assert_eq!(position(ghost), position(wrong));
    assert_eq!(
        doc["accessors"].as_array().expect("accessors").len(),
        2 * 3,
        "one position and one index accessor per part type"
    );

    let (s2doc, _) = read_glb(&dir.path().join("glb/S2.glb"));
    let roles: Vec<(String, String)> = s2doc["nodes"]
        .as_array()
        .expect("nodes")
        .iter()
        .map(|n| {
            (
                n["name"].as_str().expect("n").to_string(),
                n["extras"]["asmc_role"].as_str().expect("r").to_string(),
            )
        })
        .collect();
    assert!(
        roles.contains(&("side[0]".into(), "newest".into())),
        "{roles:?}"
    );
    assert!(!roles.iter().any(|r| r.1 == "ghost" || r.1 == "wrong"));
}

#[test]
fn one_file_holds_a_scene_per_state_and_exports_are_deterministic() {
    let dir = tempfile::tempdir().expect("tmp");
    for sub in ["a", "b"] {
        let out = export(&dir.path().join(sub), &["--single"]);
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
    }
    let a = std::fs::read(dir.path().join("a/drawer.glb")).expect("a");
    assert_eq!(
        a,
        std::fs::read(dir.path().join("b/drawer.glb")).expect("b")
    );
    let (doc, _) = read_glb(&dir.path().join("a/drawer.glb"));
    let scenes = doc["scenes"].as_array().expect("scenes");
    assert_eq!(scenes.len(), 88);
    assert_eq!(
        (scenes[0]["name"].as_str(), doc["scene"].as_u64()),
        (Some("S0"), Some(0))
    );
    // Every part type's geometry once, however many states use it.
    assert_eq!(doc["accessors"].as_array().expect("a").len(), 2 * 7);
}

#[test]
fn an_unknown_state_is_a_usage_error_with_a_suggestion() {
    let dir = tempfile::tempdir().expect("tmp");
    let out = export(dir.path(), &["--state", "S99"]);
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("drawer has no state S99; did you mean `S19`?"),
        "{err}"
    );
}
