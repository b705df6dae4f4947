//! Reading IndustReal's recordings folder, in the layout its ASD script
//! `create_dataset_real.py` reads (github.com/TimSchoonbeek/IndustReal):
//! `SPLIT/RECORDING/rgb/*.jpg` frames and `SPLIT/RECORDING/OD_labels.json`,
//! the recording's assembly-state boxes as a COCO detection file.

use crate::import::ImportError;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// IndustReal's splits, in the order they are read.
pub const SPLITS: [&str; 3] = ["train", "val", "test"];

/// The annotation file of a recording.
pub const LABELS_FILE: &str = "OD_labels.json";

/// A recording's COCO file is a few MB; anything far larger is not one.
const MAX_LABELS_BYTES: u64 = 512 << 20;

const FRAME_EXTENSIONS: [&str; 3] = ["jpg", "jpeg", "png"];

/// One recording: its frames and its annotations.
pub struct Recording {
    pub split: &'static str,
    pub name: String,
    /// `rgb/` (or `RGB/`, as IndustReal's PSR scripts spell it), sorted.
    pub frames: Vec<PathBuf>,
    pub labels_path: PathBuf,
    pub labels: CocoFile,
}

#[derive(Deserialize)]
pub struct CocoFile {
    #[serde(default)]
    pub images: Vec<CocoImage>,
    #[serde(default)]
    pub annotations: Vec<CocoAnnotation>,
    #[serde(default)]
    pub categories: Vec<CocoCategory>,
}

#[derive(Deserialize)]
pub struct CocoImage {
    pub id: i64,
    pub file_name: String,
    #[serde(default)]
    pub width: Option<f64>,
    #[serde(default)]
    pub height: Option<f64>,
}

#[derive(Deserialize)]
pub struct CocoAnnotation {
    pub image_id: i64,
    pub category_id: i64,
    /// `[x, y, width, height]` in pixels, top-left corner.
    pub bbox: Vec<f64>,
}

#[derive(Deserialize)]
pub struct CocoCategory {
    pub id: i64,
    #[serde(default)]
    pub name: String,
}

fn io(path: &Path) -> impl FnOnce(std::io::Error) -> ImportError + '_ {
    move |source| ImportError::Io {
        path: path.to_path_buf(),
        source,
    }
}

/// Every recording under `root`, split by split, by name within a split.
pub fn read_recordings(root: &Path) -> Result<Vec<Recording>, ImportError> {
    if !root.is_dir() {
        return Err(ImportError::Io {
            path: root.to_path_buf(),
            source: std::io::Error::new(
                std::io::ErrorKind::NotFound,
                "no such directory (give IndustReal's recordings folder, the one holding train/, val/ and test/)",
            ),
        });
    }
    let mut out = Vec::new();
    for split in SPLITS {
        let dir = root.join(split);
        if !dir.is_dir() {
            continue;
        }
        let mut names = Vec::new();
        for entry in std::fs::read_dir(&dir).map_err(io(&dir))? {
            let entry = entry.map_err(io(&dir))?;
            if !entry.file_type().map_err(io(&dir))?.is_dir() {
                continue;
            }
            let name = entry.file_name().into_string().map_err(|n| ImportError::Malformed {
                path: dir.join(&n),
                message: "a recording's name must be UTF-8 text: it prefixes the output images' names"
                    .into(),
            })?;
            names.push(name);
        }
        names.sort();
        for name in names {
            out.push(read_recording(split, &dir.join(&name), name)?);
        }
    }
    if out.is_empty() {
        return Err(ImportError::Malformed {
            path: root.to_path_buf(),
            message: format!(
                "holds no recordings: expected {} with one folder per recording (e.g. train/03_assy_0_1/)",
                SPLITS.map(|s| format!("{s}/")).join(", ")
            ),
        });
    }
    Ok(out)
}

fn read_recording(split: &'static str, dir: &Path, name: String) -> Result<Recording, ImportError> {
    let rgb = ["rgb", "RGB"]
        .map(|f| dir.join(f))
        .into_iter()
        .find(|d| d.is_dir())
        .ok_or_else(|| ImportError::Malformed {
            path: dir.to_path_buf(),
            message: "has no rgb/ folder of frames".into(),
        })?;
    let mut frames = Vec::new();
    for entry in std::fs::read_dir(&rgb).map_err(io(&rgb))? {
        let path = entry.map_err(io(&rgb))?.path();
        let is_frame = path
            .extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| FRAME_EXTENSIONS.contains(&e.to_ascii_lowercase().as_str()));
        if is_frame && path.is_file() {
            frames.push(path);
        }
    }
    frames.sort();
    let labels_path = dir.join(LABELS_FILE);
    let text =
        crate::input::read_text_capped(&labels_path, MAX_LABELS_BYTES).map_err(|source| {
            if source.kind() == std::io::ErrorKind::NotFound {
                ImportError::Malformed {
                    path: labels_path.clone(),
                    message:
                        "missing: every recording holds its assembly-state boxes in OD_labels.json"
                            .into(),
                }
            } else {
                ImportError::Io {
                    path: labels_path.clone(),
                    source,
                }
            }
        })?;
    let labels: CocoFile = serde_json::from_str(&text).map_err(|e| ImportError::Syntax {
        path: labels_path.clone(),
        line: e.line(),
        column: e.column(),
        message: format!(
            "not a COCO detection file ({}); OD_labels.json holds `images`, `annotations` \
             and `categories`, as IndustReal ships it",
            without_position(&e)
        ),
    })?;
    Ok(Recording {
        split,
        name,
        frames,
        labels_path,
        labels,
    })
}

/// serde_json's message without its own " at line L column C" suffix,
/// which the error's `path:line:column` prefix already says.
fn without_position(e: &serde_json::Error) -> String {
    let text = e.to_string();
    let suffix = format!(" at line {} column {}", e.line(), e.column());
    text.strip_suffix(&suffix).unwrap_or(&text).to_string()
}
