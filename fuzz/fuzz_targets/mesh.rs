//! The mesh loaders on any bytes: the first byte picks STL, OBJ or PLY,
//! the rest is the file. A mesh that loads is valid (the loader validates
//! it) and survives a round trip through binary STL with its triangles.
#![no_main]

use asmc::geometry::load::{parse_mesh, MeshFormat};
use asmc::geometry::write_binary_stl;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Some((&selector, file)) = data.split_first() else {
        return;
    };
    let format = match selector % 3 {
        0 => MeshFormat::Stl,
        1 => MeshFormat::Obj,
        _ => MeshFormat::Ply,
    };
    let Ok(mesh) = parse_mesh(file, format, 0.001, "fuzzed mesh") else {
        return;
    };
    mesh.validate().expect("a loaded mesh is valid");
    let mut stl = Vec::new();
    write_binary_stl(&mesh, &mut stl).expect("write to memory");
    // f64 → f32 may make tiny triangles degenerate; only a loaded copy is
    // compared.
    if let Ok(back) = parse_mesh(&stl, MeshFormat::Stl, 1.0, "round trip") {
        assert_eq!(
            back.triangles.len(),
            mesh.triangles.len(),
            "triangles lost in the round trip"
        );
    }
});
