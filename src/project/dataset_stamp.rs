//! The stamp the renderer leaves in a dataset's `labels/` folder
//! (docs/formats.md#provenance): which build's jobs the images and labels
//! were rendered from. A build kept beside an older dataset compares it
//! with its own id, because the old labels' class numbers may now mean
//! other states.

use std::path::Path;

/// Where the stamp lies, relative to the dataset folder.
pub const PATH: &str = "labels/asmc-build.json";

/// A stamp is a few hundred bytes; anything larger is not one.
const MAX_BYTES: u64 = 64 << 10;

/// The build id the dataset in `dataset_dir` was rendered from; `None`
/// when it has no readable stamp.
pub fn build_id(dataset_dir: &Path) -> Option<String> {
    let text = crate::input::read_text_capped(&dataset_dir.join(PATH), MAX_BYTES).ok()?;
    let doc: serde_json::Value = serde_json::from_str(&text).ok()?;
    doc["build_id"].as_str().map(str::to_string)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_build_id_and_nothing_from_a_broken_stamp() {
        let dir = tempfile::tempdir().unwrap();
        assert_eq!(build_id(dir.path()), None);
        std::fs::create_dir_all(dir.path().join("labels")).unwrap();
        std::fs::write(dir.path().join(PATH), "{\"build_id\": \"ab12\"}").unwrap();
        assert_eq!(build_id(dir.path()).as_deref(), Some("ab12"));
        std::fs::write(dir.path().join(PATH), "not json").unwrap();
        assert_eq!(build_id(dir.path()), None);
    }
}
