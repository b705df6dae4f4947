//! Source files and byte spans. Every AST node points back into one of these.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub struct FileId(pub u32);

/// A byte range in one source file.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Default)]
pub struct Span {
    pub file: FileId,
    pub start: usize,
    pub end: usize,
}

impl Span {
    pub fn new(file: FileId, start: usize, end: usize) -> Self {
        Span { file, start, end }
    }

    pub fn len(&self) -> usize {
        self.end - self.start
    }

    pub fn is_empty(&self) -> bool {
        self.start == self.end
    }

    /// The smallest span covering both.
    pub fn to(&self, other: Span) -> Span {
        Span::new(
            self.file,
            self.start.min(other.start),
            self.end.max(other.end),
        )
    }
}

#[derive(Debug, Clone)]
pub struct SourceFile {
    /// The path as the user should read it (relative where possible).
    pub name: String,
    pub path: PathBuf,
    pub text: String,
    /// The byte offset of each line's start, made once: a file with
    /// thousands of diagnostics must not be scanned from the top for each.
    line_starts: Vec<usize>,
}

impl SourceFile {
    fn new(name: String, path: &Path, text: String) -> SourceFile {
        let line_starts = std::iter::once(0)
            .chain(text.match_indices('\n').map(|(i, _)| i + 1))
            .collect();
        SourceFile {
            name,
            path: path.to_path_buf(),
            text,
            line_starts,
        }
    }

    /// The 0-based line holding a byte offset.
    pub fn line_index(&self, offset: usize) -> usize {
        self.line_starts.partition_point(|&s| s <= offset) - 1
    }

    /// The byte offset where 0-based line `line` starts (the end of the
    /// text past the last line).
    pub fn line_start(&self, line: usize) -> usize {
        self.line_starts
            .get(line)
            .copied()
            .unwrap_or(self.text.len())
    }

    /// 1-based line and column (in characters) of a byte offset.
    pub fn line_col(&self, offset: usize) -> (usize, usize) {
        let offset = floor_char_boundary(&self.text, offset.min(self.text.len()));
        let line = self.line_index(offset);
        let column = self.text[self.line_starts[line]..offset].chars().count() + 1;
        (line + 1, column)
    }
}

/// One path per file, however it was spelled: the canonical path, or the
/// path as given for a file that does not exist (yet).
pub fn identity(path: &Path) -> PathBuf {
    std::fs::canonicalize(path).unwrap_or_else(|_| path.to_path_buf())
}

fn floor_char_boundary(text: &str, mut offset: usize) -> usize {
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    offset
}

/// All files read during one compiler run.
#[derive(Debug, Default, Clone)]
pub struct Sources {
    files: Vec<SourceFile>,
    /// Text to read in place of a file on disk, by the file's canonical
    /// path: an editor's unsaved buffers (`asmc lsp`).
    overlay: BTreeMap<PathBuf, String>,
}

impl Sources {
    pub fn new() -> Self {
        Sources::default()
    }

    /// Sources that read `overlay`'s text for those paths instead of the
    /// files on disk; the keys are canonical paths where the file exists.
    pub fn with_overlay(overlay: BTreeMap<PathBuf, String>) -> Self {
        Sources {
            files: Vec::new(),
            overlay,
        }
    }

    /// The overlay's text for `path`, however the path is spelled.
    pub fn overlaid(&self, path: &Path) -> Option<&str> {
        if self.overlay.is_empty() {
            return None;
        }
        self.overlay.get(&identity(path)).map(String::as_str)
    }

    pub fn add(&mut self, name: String, path: &Path, text: String) -> FileId {
        let id = FileId(self.files.len() as u32);
        self.files.push(SourceFile::new(name, path, text));
        id
    }

    pub fn get(&self, id: FileId) -> &SourceFile {
        &self.files[id.0 as usize]
    }

    /// The file already read from `path`, if any.
    pub fn find(&self, path: &Path) -> Option<FileId> {
        self.files
            .iter()
            .position(|f| f.path == path)
            .map(|i| FileId(i as u32))
    }

    pub fn files(&self) -> impl Iterator<Item = &SourceFile> {
        self.files.iter()
    }

    pub fn text(&self, span: Span) -> &str {
        &self.get(span.file).text[span.start..span.end]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lines_and_columns_come_from_the_index() {
        let f = SourceFile::new("a".into(), Path::new("a"), "ab\nçd\n\nx".into());
        assert_eq!(f.line_col(0), (1, 1));
        assert_eq!(f.line_col(2), (1, 3));
        assert_eq!(f.line_col(3), (2, 1));
        // Columns count characters: `ç` is two bytes.
        assert_eq!(f.line_col(5), (2, 2));
        assert_eq!(f.line_col(7), (3, 1));
        assert_eq!(f.line_col(8), (4, 1));
        assert_eq!(f.line_col(100), (4, 2));
        assert_eq!(
            (f.line_index(7), f.line_start(3), f.line_start(9)),
            (2, 8, 9)
        );
    }
}
