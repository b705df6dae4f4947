//! The real-image layout (docs/formats.md, "Real images") as `asmc eval
//! --real` reads it: `data.yaml`'s `names` give each class number of the
//! label files a state id of the build; without them the numbers are the
//! build's class indices. A split's labels are checked and written with
//! the build's class indices into a folder of their own, so that the
//! detector run and the evaluation read them like any other label folder.
//! The rules are those `asmc-train --real` applies to the training split
//! (train/asmc_train/real.py): one state per image, a label file for every
//! image.

use std::collections::BTreeMap;
use std::fs;
use std::path::{Path, PathBuf};

use super::error::EvalError;
use super::yolo_files::{list_txt_files, read_label_file};
use crate::diagnostics::nearest;
use crate::runtime::frames::is_frame_file;
use crate::runtime::tables::RuntimeTables;

/// How many state ids an unknown name's error lists.
const NEAREST: usize = 3;

/// The split `asmc eval --real` scores; `train` is mixed into training and
/// `val` is left to the user, as the paper keeps both apart from its test.
pub const REAL_TEST_SPLIT: &str = "test";

/// One split of a real-image folder, its labels mapped to the build.
#[derive(Debug, Clone)]
pub struct RealSplit {
    /// `REAL/images/SPLIT`.
    pub images: PathBuf,
    /// The mapped label files (`dest` of [`map_split`]).
    pub labels: PathBuf,
}

/// What the class numbers of the label files mean.
enum ClassNumbers {
    /// The build's class indices (no `names` in data.yaml).
    Indices(usize),
    /// data.yaml's `names`: class number -> build class index.
    Named(BTreeMap<usize, usize>),
}

/// Reads `REAL/images/SPLIT` and `REAL/labels/SPLIT`, checks every label
/// line against the build, and writes each label file with the build's
/// class indices into `dest` (made if missing).
pub fn map_split(
    real_dir: &Path,
    split: &str,
    tables: &RuntimeTables,
    dest: &Path,
) -> Result<RealSplit, EvalError> {
    let images_dir = real_dir.join("images").join(split);
    let labels_dir = real_dir.join("labels").join(split);
    if !images_dir.is_dir() {
        return Err(EvalError::MissingFolder {
            what: "real images",
            path: images_dir,
        });
    }
    let numbers = class_numbers(real_dir, tables)?;
    let labels = list_txt_files(&labels_dir, "real labels")?;
    let images = image_stems(&images_dir)?;
    pair_up(&images, &labels, &images_dir)?;
    fs::create_dir_all(dest).map_err(|source| EvalError::Write {
        path: dest.to_path_buf(),
        source,
    })?;
    for (stem, path) in &labels {
        let text = mapped_labels(path, &numbers, tables)?;
        let out = dest.join(format!("{stem}.txt"));
        fs::write(&out, text).map_err(|source| EvalError::Write { path: out, source })?;
    }
    Ok(RealSplit {
        images: images_dir,
        labels: dest.to_path_buf(),
    })
}

/// The PNG and JPEG files of a folder by stem (what the detector run
/// reads); two files of one stem would share a label file.
fn image_stems(dir: &Path) -> Result<BTreeMap<String, PathBuf>, EvalError> {
    let io = |source| EvalError::Io {
        path: dir.to_path_buf(),
        source,
    };
    let mut out: BTreeMap<String, PathBuf> = BTreeMap::new();
    let mut paths = Vec::new();
    for entry in fs::read_dir(dir).map_err(io)? {
        paths.push(entry.map_err(io)?.path());
    }
    paths.sort();
    for path in paths.into_iter().filter(|p| is_frame_file(p)) {
        let stem = path
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        if let Some(first) = out.get(&stem) {
            return Err(EvalError::Layout {
                message: format!(
                    "`{}` has the same stem: one label file cannot serve two images; rename one",
                    first.display()
                ),
                path,
            });
        }
        out.insert(stem, path);
    }
    Ok(out)
}

/// Every image has its label file and every label file its image: a
/// missing one is more often a lost file than an image without boxes.
fn pair_up(
    images: &BTreeMap<String, PathBuf>,
    labels: &BTreeMap<String, PathBuf>,
    images_dir: &Path,
) -> Result<(), EvalError> {
    if let Some((stem, image)) = images.iter().find(|(s, _)| !labels.contains_key(*s)) {
        return Err(EvalError::Layout {
            path: image.clone(),
            message: format!(
                "no label file `{stem}.txt` beside it in the labels folder; \
                 an image without boxes needs an empty one"
            ),
        });
    }
    if let Some((stem, label)) = labels.iter().find(|(s, _)| !images.contains_key(*s)) {
        return Err(EvalError::Layout {
            path: label.clone(),
            message: format!(
                "no image `{stem}.png`, `.jpg` or `.jpeg` in `{}` (asmc eval reads PNG and JPEG)",
                images_dir.display()
            ),
        });
    }
    Ok(())
}

/// One label file with the build's class indices, all of one state.
fn mapped_labels(
    path: &Path,
    numbers: &ClassNumbers,
    tables: &RuntimeTables,
) -> Result<String, EvalError> {
    let bound = match numbers {
        ClassNumbers::Indices(n) => Some(*n),
        ClassNumbers::Named(_) => None,
    };
    let mut text = String::new();
    let mut first: Option<(usize, usize)> = None;
    for (line, label) in read_label_file(path, bound)? {
        let at = |message: String| EvalError::Parse {
            path: path.to_path_buf(),
            line,
            message,
        };
        let class = match numbers {
            ClassNumbers::Indices(_) => label.class,
            ClassNumbers::Named(map) => *map.get(&label.class).ok_or_else(|| {
                let named: Vec<String> = map.keys().map(usize::to_string).collect();
                at(format!(
                    "class {} is not in data.yaml's `names`, which name classes {}",
                    label.class,
                    named.join(", ")
                ))
            })?,
        };
        match first {
            Some((first_line, state)) if state != class => {
                let id = |i: usize| tables.classes[i].state.as_str();
                return Err(at(format!(
                    "a box of state {} here, of state {} on line {first_line}: an image shows \
                     one state, so label every box with that state's class",
                    id(class),
                    id(state)
                )));
            }
            Some(_) => {}
            None => first = Some((line, class)),
        }
        let b = &label.bbox;
        text.push_str(&format!("{class} {} {} {} {}\n", b.cx, b.cy, b.w, b.h));
    }
    Ok(text)
}

/// `REAL/data.yaml`'s `names` (a list, or a map from class number to
/// state id) as build class indices; the build's own indices without
/// data.yaml or without `names`.
fn class_numbers(real_dir: &Path, tables: &RuntimeTables) -> Result<ClassNumbers, EvalError> {
    let indices = ClassNumbers::Indices(tables.classes.len());
    let path = real_dir.join("data.yaml");
    if !path.is_file() {
        return Ok(indices);
    }
    let text = fs::read_to_string(&path).map_err(|source| EvalError::Io {
        path: path.clone(),
        source,
    })?;
    let at = |line: usize, message: String| EvalError::Parse {
        path: path.clone(),
        line,
        message,
    };
    let spec: serde_yaml::Value = serde_yaml::from_str(&text).map_err(|e| {
        let line = e.location().map_or(1, |l| l.line());
        at(line, format!("not valid YAML: {e}"))
    })?;
    let spec = match spec {
        serde_yaml::Value::Null => return Ok(indices),
        serde_yaml::Value::Mapping(map) => map,
        _ => {
            let fix = "not a mapping; write `names: [STATE_ID, ...]`, or leave data.yaml out";
            return Err(at(1, fix.into()));
        }
    };
    let names_line = line_of(&text, "names", 0);
    let shape = || {
        at(
            names_line,
            "`names` must be a list of state ids or a map {class number: state id}".into(),
        )
    };
    let names: Vec<(usize, String)> = match spec.get("names") {
        None | Some(serde_yaml::Value::Null) => return Ok(indices),
        Some(serde_yaml::Value::Sequence(list)) => list
            .iter()
            .enumerate()
            .map(|(i, v)| Some((i, scalar(v)?)))
            .collect::<Option<_>>()
            .ok_or_else(shape)?,
        Some(serde_yaml::Value::Mapping(map)) => map
            .iter()
            .map(|(k, v)| Some((usize::try_from(k.as_u64()?).ok()?, scalar(v)?)))
            .collect::<Option<_>>()
            .ok_or_else(shape)?,
        Some(_) => return Err(shape()),
    };
    let ids: Vec<String> = tables.classes.iter().map(|c| c.state.clone()).collect();
    let mut out = BTreeMap::new();
    for (number, name) in names {
        let Some(index) = ids.iter().position(|s| *s == name) else {
            let line = line_of(&text, &name, names_line);
            return Err(at(line, unknown_state(number, &name, tables, &ids)));
        };
        out.insert(number, index);
    }
    Ok(ClassNumbers::Named(out))
}

/// The message for a name that is no state id of the build.
fn unknown_state(number: usize, name: &str, tables: &RuntimeTables, ids: &[String]) -> String {
    let named = tables.classes.iter().find(|c| c.name == name);
    match named {
        Some(c) => format!(
            "class {number} names `{name}`, the name of state {}: `names` holds state ids; write {}",
            c.state, c.state
        ),
        None => format!(
            "class {number} names `{name}`, which is no state of the build's runtime.json; \
             nearest state ids: {}",
            nearest(name, ids, NEAREST).join(", ")
        ),
    }
}

/// A state id as YAML may write it: a string, or a bare number.
fn scalar(v: &serde_yaml::Value) -> Option<String> {
    match v {
        serde_yaml::Value::String(s) => Some(s.clone()),
        serde_yaml::Value::Number(n) => Some(n.to_string()),
        _ => None,
    }
}

/// The 1-based line, at `from` or after it, where `word` first stands as a
/// whole word; `from` itself (1 at least) when none does. serde_yaml's
/// values carry no positions, and a message without its line would leave
/// the user searching.
fn line_of(text: &str, word: &str, from: usize) -> usize {
    let stands_alone = |line: &str| {
        line.match_indices(word).any(|(i, _)| {
            let before = line[..i].chars().next_back();
            let after = line[i + word.len()..].chars().next();
            let apart = |c: Option<char>| c.is_none_or(|c| !c.is_alphanumeric() && c != '_');
            apart(before) && apart(after)
        })
    };
    text.lines()
        .enumerate()
        .skip(from.saturating_sub(1))
        .find(|(_, l)| stands_alone(l))
        .map_or(from.max(1), |(i, _)| i + 1)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tables() -> RuntimeTables {
        let path =
            Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/fixtures/runtime/runtime.json");
        RuntimeTables::load(&path).expect("fixture tables")
    }

    #[test]
    fn a_word_is_found_on_its_own_line_only() {
        let text = "path: x\nnames:\n  0: S10\n  1: S1\n";
        assert_eq!(line_of(text, "names", 0), 2);
        assert_eq!(line_of(text, "S1", 2), 4);
        assert_eq!(line_of(text, "E7", 2), 2);
    }

    #[test]
    fn names_as_a_map_with_gaps_keep_their_numbers() {
        let dir = tempfile::tempdir().expect("tempdir");
        fs::write(dir.path().join("data.yaml"), "names: {0: E0, 7: 'S1'}\n").expect("write");
        let ClassNumbers::Named(map) = class_numbers(dir.path(), &tables()).expect("reads") else {
            panic!("names are read");
        };
        assert_eq!(map.into_iter().collect::<Vec<_>>(), [(0, 4), (7, 1)]);
    }

    #[test]
    fn a_state_name_for_an_id_is_told_which_id() {
        let dir = tempfile::tempdir().expect("tempdir");
        fs::write(dir.path().join("data.yaml"), "names:\n  - S0\n  - done\n").expect("write");
        let err = class_numbers(dir.path(), &tables()).err().expect("refused");
        let text = err.to_string();
        assert!(text.contains("data.yaml:3: class 1 names `done`"), "{text}");
        assert!(text.ends_with("the name of state S3: `names` holds state ids; write S3"));
    }
}
