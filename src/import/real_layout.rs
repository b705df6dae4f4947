//! Writing the real-data layout (docs/formats.md#real-images): images and
//! YOLO labels per split, `data.yaml` naming each class number's state,
//! and `import.json`, the record of what the import wrote. The folder is
//! staged and swapped in whole ([`crate::atomic::StagedDir`]), so it holds
//! one complete import, never a mix of two.

use crate::atomic::{Owned, StagedDir};
use crate::import::ImportError;
use crate::runtime::tables::RuntimeTables;
use serde::Serialize;
use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The record of an import, and what tells a previous import from a
/// folder of someone else's files.
pub const RECORD: &str = "import.json";
const FORMAT: &str = "asmc-import/1";
const MAX_RECORD_BYTES: u64 = 256 << 20;

const OWNED: Owned = Owned {
    list: previous_outputs,
    record: Some(RECORD),
};

/// One YOLO box: the build's class index and the box normalised to [0, 1].
#[derive(Debug, Clone, PartialEq)]
pub struct LabelBox {
    pub class: usize,
    pub cx: f64,
    pub cy: f64,
    pub w: f64,
    pub h: f64,
}

/// An image of the output: `images/SPLIT/NAME`, with its labels in
/// `labels/SPLIT/STEM.txt`.
pub struct RealImage {
    pub split: &'static str,
    /// The output file name, extension included; unique within the split.
    pub name: String,
    pub source: PathBuf,
    pub labels: Vec<LabelBox>,
}

/// How the images got into the output.
#[derive(Debug, Default, PartialEq, Eq)]
pub struct Written {
    pub linked: usize,
    pub copied: usize,
}

#[derive(Serialize)]
struct Record<'a, S: Serialize> {
    format: &'static str,
    source: &'a str,
    assembly: &'a str,
    #[serde(skip_serializing_if = "Option::is_none")]
    build_id: Option<&'a str>,
    summary: &'a S,
    files: &'a BTreeSet<String>,
}

/// Label file text: one `class cx cy w h` line per box.
fn label_text(labels: &[LabelBox]) -> String {
    let mut text = String::new();
    for b in labels {
        let _ = writeln!(
            text,
            "{} {:.6} {:.6} {:.6} {:.6}",
            b.class, b.cx, b.cy, b.w, b.h
        );
    }
    text
}

/// `names:` as a map from every class number to its state id, so that the
/// folder says which build its numbers belong to.
fn data_yaml(tables: &RuntimeTables, source: &str) -> String {
    let mut text = format!(
        "# asmc import {source}: real images of assembly \"{}\"; label numbers are this build's class indices\n",
        tables.assembly
    );
    if let Some(id) = &tables.build_id {
        let _ = writeln!(text, "# build_id: {id}");
    }
    text.push_str("names:\n");
    for c in &tables.classes {
        let _ = writeln!(text, "  {}: {}", c.index, c.state);
    }
    text
}

/// Writes `images` into `out` as the real-data layout. `out` must be new,
/// empty, or a previous import (it holds `import.json`).
pub fn write<S: Serialize>(
    out: &Path,
    images: &[RealImage],
    tables: &RuntimeTables,
    source: &str,
    summary: &S,
) -> Result<Written, ImportError> {
    let failed = |path: &Path| {
        let path = path.to_path_buf();
        move |source| ImportError::Io { path, source }
    };
    refuse_foreign(out)?;
    distinct_stems(images)?;
    let mut dir = StagedDir::create(out, OWNED).map_err(failed(out))?;
    let mut files = BTreeSet::new();
    let mut written = Written::default();
    for im in images {
        let rel = format!("images/{}/{}", im.split, im.name);
        if dir
            .link_or_copy(&rel, &im.source)
            .map_err(failed(&im.source))?
        {
            written.linked += 1;
        } else {
            written.copied += 1;
        }
        let stem = Path::new(&im.name).with_extension("");
        let label = format!("labels/{}/{}.txt", im.split, stem.to_string_lossy());
        dir.write(&label, label_text(&im.labels).as_bytes())
            .map_err(failed(&out.join(&label)))?;
        files.insert(rel);
        files.insert(label);
    }
    dir.write("data.yaml", data_yaml(tables, source).as_bytes())
        .map_err(failed(&out.join("data.yaml")))?;
    files.insert("data.yaml".into());
    let record = Record {
        format: FORMAT,
        source,
        assembly: &tables.assembly,
        build_id: tables.build_id.as_deref(),
        summary,
        files: &files,
    };
    let mut json =
        serde_json::to_string_pretty(&record).map_err(|e| ImportError::Build(e.to_string()))?;
    json.push('\n');
    dir.write(RECORD, json.as_bytes())
        .map_err(failed(&out.join(RECORD)))?;
    dir.commit().map_err(failed(out))?;
    Ok(written)
}

/// Labels are matched to images by stem, so two images of a split must
/// not share one (`a_b` + `c.jpg` and `a` + `b_c.jpg`, or `x.jpg` and
/// `x.png`).
fn distinct_stems(images: &[RealImage]) -> Result<(), ImportError> {
    let mut seen: BTreeMap<(&str, String), &Path> = BTreeMap::new();
    for im in images {
        let stem = Path::new(&im.name).with_extension("");
        let key = (im.split, stem.to_string_lossy().into_owned());
        if let Some(first) = seen.insert(key, &im.source) {
            return Err(ImportError::Malformed {
                path: im.source.clone(),
                message: format!(
                    "would be images/{}/{} beside `{}`, whose label file has the same name; \
                     rename one of the two recordings or frames",
                    im.split,
                    im.name,
                    first.display()
                ),
            });
        }
    }
    Ok(())
}

/// A folder with files in it that no import wrote is someone else's.
fn refuse_foreign(out: &Path) -> Result<(), ImportError> {
    let Ok(mut entries) = std::fs::read_dir(out) else {
        return Ok(());
    };
    if entries.next().is_none() || out.join(RECORD).is_file() {
        return Ok(());
    }
    Err(ImportError::Io {
        path: out.to_path_buf(),
        source: std::io::Error::new(
            std::io::ErrorKind::AlreadyExists,
            format!(
                "not empty and not a previous import (it has no {RECORD}); \
                 name a new or empty folder, or remove this one"
            ),
        ),
    })
}

/// What a previous import in `dir` wrote, from its record.
fn previous_outputs(dir: &Path) -> BTreeSet<String> {
    let path = dir.join(RECORD);
    let Ok(text) = crate::input::read_text_capped(&path, MAX_RECORD_BYTES) else {
        return BTreeSet::new();
    };
    let Ok(doc) = serde_json::from_str::<serde_json::Value>(&text) else {
        return BTreeSet::new();
    };
    if doc["format"] != FORMAT {
        return BTreeSet::new();
    }
    doc["files"]
        .as_array()
        .into_iter()
        .flatten()
        .filter_map(|f| f.as_str())
        .map(str::to_string)
        .chain([RECORD.to_string()])
        .collect()
}
