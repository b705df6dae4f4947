//! glTF meshes: the fixtures of tools/make_gltf_fixtures.py load to the
//! geometry that script wrote, turned into asmc's z-up frame; `node`
//! picks; an assembly of a .glb builds, its meshes/PART.stl is the glTF
//! geometry, and a changed .bin changes the build id.

mod common;

use asmc::geometry::gltf::load_gltf;
use asmc::geometry::{load_mesh, TriMesh};
use nalgebra::Point3;
use std::path::{Path, PathBuf};
use std::process::Command;

fn fixture(name: &str) -> PathBuf {
    common::root().join("tests/fixtures/gltf").join(name)
}

fn anywhere(dir: &Path, rel: &str) -> Option<PathBuf> {
    Some(dir.join(rel))
}

fn load(name: &str, node: Option<&str>) -> (TriMesh, Vec<PathBuf>) {
    load_gltf(&fixture(name), node, &anywhere).unwrap_or_else(|e| panic!("{name}: {e}"))
}

/// The fixture's numbers are f32 in the file: equal to what the script
/// wrote to f32 precision.
fn assert_near(got: Point3<f64>, want: [f64; 3]) {
    for k in 0..3 {
        assert!((got[k] - want[k]).abs() < 1e-7, "{got:?} != {want:?}");
    }
}

fn assert_bounds(mesh: &TriMesh, min: [f64; 3], max: [f64; 3]) {
    let b = mesh.bounds();
    assert_near(b.min, min);
    assert_near(b.max, max);
}

/// box.gltf: a 20 x 10 x 40 mm box (glTF x, y, z) under a root moved 10 mm
/// up glTF's +y. In asmc glTF (x, y, z) is (x, -z, y): 20 mm along x, 40
/// along y, 10 along z, lifted 10 mm up +z. The buffer is box.bin.
#[test]
fn gltf_with_a_bin_file_loads_z_up_with_its_parents_transform() {
    let (mesh, buffers) = load("box.gltf", None);
    assert_eq!(mesh.vertices.len(), 8);
    assert_eq!(mesh.triangles.len(), 12);
    assert_bounds(&mesh, [-0.01, -0.02, 0.005], [0.01, 0.02, 0.015]);
    // Winding kept (a rotation, not a mirror): a closed box of outward
    // faces has positive volume.
    let volume: f64 = (0..mesh.triangles.len())
        .map(|i| {
            let [a, b, c] = mesh.corners(i);
            a.coords.dot(&b.coords.cross(&c.coords)) / 6.0
        })
        .sum();
    assert!((volume - 0.02 * 0.01 * 0.04).abs() < 1e-12, "{volume}");
    assert_eq!(buffers, vec![fixture("box.bin")]);
    // By name too: the one mesh node, or its parent (whose subtree it is).
    for node in ["box", "root"] {
        assert_eq!(load("box.gltf", Some(node)).0.vertices, mesh.vertices);
    }
}

/// car.glb: root `car` at glTF (0.1, 0, 0) with `body` (100 x 20 x 40 mm)
/// and `wheel` (40 x 40 x 10 mm at glTF z = 30 mm).
#[test]
fn glb_nodes_pick_their_meshes() {
    let (body, buffers) = load("car.glb", Some("body"));
    assert!(buffers.is_empty(), "the buffer is the GLB's own chunk");
    assert_eq!(body.triangles.len(), 12);
    assert_bounds(&body, [0.05, -0.02, -0.01], [0.15, 0.02, 0.01]);
    let (wheel, _) = load("car.glb", Some("wheel"));
    assert_bounds(&wheel, [0.08, -0.035, -0.02], [0.12, -0.025, 0.02]);
    let (car, _) = load("car.glb", Some("car"));
    assert_eq!(car.triangles.len(), 24);
    assert_bounds(&car, [0.05, -0.035, -0.02], [0.15, 0.02, 0.02]);
    let e = load_gltf(&fixture("car.glb"), None, &anywhere).unwrap_err();
    assert!(e.to_string().contains("2 nodes with a mesh"), "{e}");
}

#[test]
fn a_data_uri_buffer_loads() {
    let (tri, buffers) = load("embedded.gltf", None);
    assert!(buffers.is_empty());
    assert_eq!(tri.triangles, vec![[0, 1, 2]]);
    assert_near(tri.vertices[1], [0.01, 0.0, 0.0]);
    // glTF +y is asmc +z.
    assert_near(tri.vertices[2], [0.0, 0.0, 0.01]);
}

/// A truncated .glb, and buffers outside the project or on the network.
#[test]
fn bad_files_are_errors() {
    let dir = tempfile::tempdir().unwrap();
    let glb = std::fs::read(fixture("car.glb")).unwrap();
    let cut = dir.path().join("cut.glb");
    std::fs::write(&cut, &glb[..glb.len() - 10]).unwrap();
    let e = load_gltf(&cut, Some("body"), &anywhere).unwrap_err();
    assert!(e.to_string().contains("truncated"), "{e}");
    let text = std::fs::read_to_string(fixture("box.gltf")).unwrap();
    for (uri, says) in [
        ("../box.bin", "leaves the project"),
        ("http://example.com/box.bin", "relative paths only"),
    ] {
        let p = dir.path().join("b.gltf");
        std::fs::write(&p, text.replace("\"box.bin\"", &format!("\"{uri}\""))).unwrap();
        let inside = |d: &Path, rel: &str| (!rel.contains("..")).then(|| d.join(rel));
        let e = load_gltf(&p, None, &inside).unwrap_err();
        assert!(e.to_string().contains(says), "{uri}: {e}");
    }
}

fn build(asm: &Path, out: &Path) {
    common::asmc_ok(Command::new(env!("CARGO_BIN_EXE_asmc")).args([
        "build",
        asm.to_str().unwrap(),
        "-o",
        out.to_str().unwrap(),
        "--samples",
        "1",
    ]));
}

fn build_id(out: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    serde_json::from_str::<serde_json::Value>(&text).unwrap()["build_id"].clone()
}

/// An assembly of the car's body and wheel (in mm: glTF stays metres)
/// and the box: it builds, each meshes/PART.stl is its node's geometry, the
/// .bin is an input, and a changed .bin changes the build id.
#[test]
fn an_assembly_of_gltf_meshes_builds_end_to_end() {
    let dir = tempfile::tempdir().unwrap();
    for f in ["car.glb", "box.gltf", "box.bin"] {
        std::fs::copy(fixture(f), dir.path().join(f)).unwrap();
    }
    let asm = dir.path().join("car.asm");
    std::fs::write(
        &asm,
        r#"assembly car {
  units mm
  connector axle fits hub
  part body {
    mesh "car.glb" node "body"
    mount hub: hub at (100, 20, 0) facing +y
    mount top: hub at (100, 0, 10) facing +z
  }
  part wheel {
    mesh "car.glb" node "wheel"
    mount axle: axle at (100, -35, 0) facing -y
  }
  part crate {
    mesh "box.gltf"
    mount foot: axle at (0, 0, 5) facing -z
  }
  start body
  step put_wheel "Put the wheel on" { mount wheel.axle on body.hub }
  step put_crate "Put the crate on" { mount crate.foot on body.top }
}
"#,
    )
    .unwrap();
    let out = dir.path().join("out");
    build(&asm, &out);
    for (part, file, node) in [
        ("body", "car.glb", Some("body")),
        ("wheel", "car.glb", Some("wheel")),
        ("crate", "box.gltf", None),
    ] {
        let stl = load_mesh(&out.join(format!("meshes/{part}.stl")), 1.0).unwrap();
        let (gltf, _) = load_gltf(&dir.path().join(file), node, &anywhere).unwrap();
        assert_eq!(stl.triangles.len(), gltf.triangles.len(), "{part}");
        // Binary STL holds f32, as the glTF did: the same corners.
        let (a, b) = (stl.bounds(), gltf.bounds());
        assert!((a.min - b.min).norm() < 1e-7 && (a.max - b.max).norm() < 1e-7);
        assert!(
            (stl.area() - gltf.area()).abs() < 1e-6 * gltf.area(),
            "{part}"
        );
    }
    let manifest = std::fs::read_to_string(out.join("manifest.json")).unwrap();
    assert!(manifest.contains("box.bin"), "the .bin is an input");
    let first = build_id(&out);
    let mut bin = std::fs::read(dir.path().join("box.bin")).unwrap();
    // The last index (a u16, little-endian): the last triangle's corner 3
    // becomes corner 2, a different but valid mesh.
    let last = bin.len() - 1;
    bin[last - 1] ^= 1;
    std::fs::write(dir.path().join("box.bin"), bin).unwrap();
    let again = dir.path().join("again");
    build(&asm, &again);
    assert_ne!(
        build_id(&again),
        first,
        "a changed .bin changes the build id"
    );
}
