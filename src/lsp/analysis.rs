//! One open file checked as `asmc check` checks it (with the editor's
//! unsaved text in place of the files on disk), and the names in it.

use super::index::Index;
use crate::project::{self, Loaded};
use crate::resolve::LoadOptions;
use crate::source::{identity, FileId, SourceFile, Sources};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

pub struct Analysis {
    pub loaded: Loaded,
    pub index: Index,
    /// Each source's canonical path, to find a file however it was named.
    by_path: BTreeMap<PathBuf, FileId>,
}

impl Analysis {
    /// `root` and what it imports, reading `overlay` before the disk.
    pub fn new(root: &Path, overlay: BTreeMap<PathBuf, String>) -> Analysis {
        // The root is open in the editor, so the overlay holds its text
        // and reading it cannot fail; `load_text` is the same check on
        // that text should the paths disagree.
        let text = overlay.get(&identity(root)).cloned().unwrap_or_default();
        let loaded = project::load_overlaid(root, &LoadOptions::default(), overlay)
            .unwrap_or_else(|_| project::load_text(root, text));
        let index = Index::build(&loaded.sources);
        let by_path = loaded
            .sources
            .files()
            .enumerate()
            .map(|(i, f)| (identity(&f.path), FileId(i as u32)))
            .collect();
        Analysis {
            loaded,
            index,
            by_path,
        }
    }

    pub fn sources(&self) -> &Sources {
        &self.loaded.sources
    }

    pub fn file(&self, path: &Path) -> Option<FileId> {
        self.by_path.get(&identity(path)).copied()
    }

    pub fn source(&self, file: FileId) -> &SourceFile {
        self.loaded.sources.get(file)
    }
}

/// A path an editor can open: the compiled-in standard pack has none.
pub fn is_on_disk(file: &SourceFile) -> bool {
    file.path.is_absolute()
}
