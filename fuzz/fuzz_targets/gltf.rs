//! The glTF loader on any bytes, a `.gltf` or a `.glb` (told apart by the
//! content, as the loader does). External buffer files are refused, as a
//! missing file would be: the fuzzer reaches the `data:` URI and GLB
//! chunk readers, the accessors and the node selection. A mesh that loads
//! is valid (the loader validates it).
#![no_main]

use asmc::geometry::gltf::GltfFile;
use asmc::geometry::MeshError;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut no_files = |uri: &str| -> Result<Vec<u8>, MeshError> {
        Err(MeshError::NotFound { path: uri.into() })
    };
    let Ok(file) = GltfFile::parse(data, "fuzzed glTF", &mut no_files) else {
        return;
    };
    // The only mesh node, and a name the seeds use for a node.
    for node in [None, Some("body")] {
        if let Ok(mesh) = file.mesh(node) {
            mesh.validate().expect("a loaded mesh is valid");
        }
    }
});
