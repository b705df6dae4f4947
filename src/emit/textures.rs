//! The image files of the parts' materials, copied under `textures/` so
//! that a renderer needs nothing but the build directory, as for meshes.

use crate::model::Model;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// Where each part's images lie in the build directory. An image several
/// parts name is copied once, named after the first of them:
/// `textures/PART.png`, or `textures/PART-normal.png` for a normal map
/// (the source's extension, lower case).
pub struct Textures {
    /// Per part: its texture and its normal map, relative to the build directory.
    pub parts: Vec<[Option<String>; 2]>,
    /// (source, copy) of every image.
    copies: Vec<(PathBuf, String)>,
}

impl Textures {
    pub fn of(model: &Model) -> Textures {
        let mut named: BTreeMap<PathBuf, String> = BTreeMap::new();
        let mut copies = Vec::new();
        let parts = model
            .parts
            .iter()
            .map(|part| {
                let m = &part.material;
                [(&m.texture, ""), (&m.normal_map, "-normal")].map(|(source, suffix)| {
                    let source = source.as_ref()?;
                    let key = crate::source::identity(source);
                    let copy = named.entry(key).or_insert_with(|| {
                        let copy = format!("textures/{}{suffix}.{}", part.name, extension(source));
                        copies.push((source.clone(), copy.clone()));
                        copy
                    });
                    Some(copy.clone())
                })
            })
            .collect();
        Textures { parts, copies }
    }

    /// (relative path, bytes) of every image.
    pub fn emit(&self) -> std::io::Result<Vec<(String, Vec<u8>)>> {
        self.copies
            .iter()
            .map(|(source, copy)| {
                let bytes = std::fs::read(source).map_err(|e| {
                    std::io::Error::new(
                        e.kind(),
                        format!("cannot read `{}`: {e}", source.display()),
                    )
                })?;
                Ok((copy.clone(), bytes))
            })
            .collect()
    }
}

/// Checking made it `png`, `jpg` or `jpeg`, in any case.
fn extension(source: &Path) -> String {
    source
        .extension()
        .map(|e| e.to_string_lossy().to_ascii_lowercase())
        .unwrap_or_default()
}
