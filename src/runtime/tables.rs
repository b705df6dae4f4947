//! `runtime.json`: what `asmc build` hands to the runtime (docs/formats.md#runtimejson).
//!
//! The same structs are serialised by the emitter and deserialised here, so
//! the contract lives in one place. Every collection is a `Vec` in class or
//! part order so that serialisation is byte-for-byte deterministic.

use serde::{Deserialize, Serialize};
use std::fmt;
use std::path::{Path, PathBuf};

/// The `format` tag this runtime reads and the emitter writes.
pub const FORMAT: &str = "asmc-runtime/1";

/// Most classes the runtime follows. The tracker keeps a class-by-class
/// reachability table (268 MB at this size), and a detector head with
/// more classes than this is far beyond anything trained.
pub const MAX_CLASSES: usize = 16_384;
/// Longest vote window, in frames: five minutes at 30 fps.
pub const MAX_VOTE_WINDOW: usize = 10_000;
/// The largest `runtime.json` read: MAX_CLASSES classes of a few kB each.
pub const MAX_TABLES_BYTES: u64 = 256 << 20;

/// The whole `runtime.json` file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RuntimeTables {
    /// `"asmc-runtime/<version>"`; only version 1 is understood.
    pub format: String,
    /// Name of the assembly the tables were built from.
    pub assembly: String,
    /// The build's id (its manifest's `build_id`): a model trained on that
    /// build's dataset carries the same id (docs/formats.md#provenance).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub build_id: Option<String>,
    /// Part instances in declaration order; `present` vectors follow it.
    pub parts: Vec<String>,
    /// One entry per detector class, in class-index order: correct states
    /// first in graph order, then error states.
    pub classes: Vec<ClassEntry>,
    /// Class index of the state the assembly starts in; it is the first
    /// previous state fed to a state-aware model.
    pub start: usize,
    /// How the previous state is encoded for a state-aware model; only
    /// `"one_hot"` (a vector over all classes) exists today.
    pub prev_state_encoding: String,
    /// Defaults for temporal confirmation; the CLI may override them.
    pub vote: VoteConfig,
    /// The model's input size, from the `render` block.
    pub input: InputSize,
    /// The number of steps of the assembly, for a client's progress bar.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub steps_total: Option<usize>,
}

/// The first 12 hex digits of a build id, as messages show it (`build_id`).
pub fn short_id(id: &str) -> &str {
    id.get(..12).unwrap_or(id)
}

/// A step that can be done next from a correct state.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct NextStep {
    /// The step's id.
    pub step: String,
    /// The step's title, or its id when it has none.
    pub title: String,
    /// Class index of the state the step leads to.
    pub to: usize,
}

/// Sliding-window majority vote settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct VoteConfig {
    /// Number of recent frames the vote looks at.
    pub window: usize,
    /// Share of the window (0..=1] the winning class needs to be confirmed.
    pub min_agreement: f64,
}

/// Network input size in pixels.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct InputSize {
    /// Width of the letterboxed input.
    pub width: u32,
    /// Height of the letterboxed input.
    pub height: u32,
}

/// Whether a class is a state on the correct path or a known error.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClassKind {
    /// A state of the correct assembly graph.
    Correct,
    /// A procedurally generated error state.
    Error,
}

/// An external label of a state (e.g. IndustReal's class id), kept as the
/// build wrote it: a number or a string.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Label {
    /// A numeric label such as `7`.
    Number(u64),
    /// A textual label.
    Text(String),
}

impl fmt::Display for Label {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Label::Number(n) => write!(f, "{n}"),
            Label::Text(s) => f.write_str(s),
        }
    }
}

/// One detector class = one state of the extended graph.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ClassEntry {
    /// The detector's class index; equals the entry's position in `classes`.
    pub index: usize,
    /// Stable state id from `graph.json` (`S3`, `E0`).
    pub state: String,
    /// Correct or error state.
    pub kind: ClassKind,
    /// Human-readable state name.
    pub name: String,
    /// Optional external label (e.g. a data set's class id).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub label: Option<Label>,
    /// 0/1 per entry of `parts`: whether the part is mounted in this state.
    pub present: Vec<u8>,
    /// Class indices of the valid successor states (correct states only).
    #[serde(default)]
    pub next: Vec<usize>,
    /// Class indices of the error states reachable from here.
    #[serde(default)]
    pub errors: Vec<usize>,
    /// Repair instructions, in order (error states); `null` otherwise.
    #[serde(default)]
    pub repair: Option<Vec<String>>,
    /// Error states: the class a repair returns to: a correct class, or
    /// for a chained error the (earlier) error class it was made on.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub return_to: Option<usize>,
    /// Error states: the correct class the erroneous step was meant to
    /// reach (for a chained error, where its whole chain done right is).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub then: Option<usize>,
    /// Error states: the rule application that produced the state.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub cause: Option<CauseEntry>,
    /// Steps completed in this state (an error state: in its `return_to`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub done: Option<usize>,
    /// Correct states: the steps that can be done next, with their titles.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub steps: Vec<NextStep>,
    /// A picture of the state, relative to the tables' directory, when the
    /// build drew one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub picture: Option<String>,
}

/// Why an error state exists: which rule made it, at which step, on what.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct CauseEntry {
    /// Qualified rule name, e.g. `std.wrong_location`.
    pub rule: String,
    /// Error category of the rule (e.g. `execution`, `planning`).
    pub category: String,
    /// The step the error was made in.
    pub step: String,
    /// The part instance involved.
    pub part: String,
    /// Where the part ended up, when the error is about a location.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub site: Option<String>,
    /// Where the part should have gone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub expected: Option<String>,
    /// One-sentence description for the user.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub message: Option<String>,
    /// One-sentence repair instruction.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub repair: Option<String>,
}

/// Why tables could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum TablesError {
    /// The file could not be read.
    #[error("cannot read runtime tables {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The file is not valid JSON for the structs above.
    #[error("{path} is not valid runtime tables: {source}")]
    Parse {
        path: PathBuf,
        source: serde_json::Error,
    },
    /// The file parsed but breaks an invariant the runtime relies on.
    #[error("{path}: {reason}")]
    Invalid { path: PathBuf, reason: String },
}

impl ClassEntry {
    /// True for error states.
    pub fn is_error(&self) -> bool {
        self.kind == ClassKind::Error
    }

    /// The user-facing description of an error state: the cause's message
    /// when the build wrote one, else one assembled from the cause.
    pub fn error_message(&self) -> String {
        match &self.cause {
            Some(CauseEntry {
                message: Some(m), ..
            }) => m.clone(),
            Some(c) => {
                let mut m = format!("{}: {} in step {}", c.rule, c.part, c.step);
                if let Some(site) = &c.site {
                    m.push_str(&format!(" at {site}"));
                }
                if let Some(exp) = &c.expected {
                    m.push_str(&format!(" (expected {exp})"));
                }
                m
            }
            None => self.name.clone(),
        }
    }

    /// Repair instructions: the class's list, else the cause's single one.
    pub fn repair_steps(&self) -> Vec<String> {
        if let Some(r) = &self.repair {
            if !r.is_empty() {
                return r.clone();
            }
        }
        self.cause
            .as_ref()
            .and_then(|c| c.repair.clone())
            .into_iter()
            .collect()
    }
}

impl RuntimeTables {
    /// Reads and validates `runtime.json`.
    pub fn load(path: &Path) -> Result<Self, TablesError> {
        let text = crate::input::read_text_capped(path, MAX_TABLES_BYTES).map_err(|source| {
            TablesError::Io {
                path: path.to_path_buf(),
                source,
            }
        })?;
        Self::from_json(&text).map_err(|e| match e {
            TablesError::Parse { source, .. } => TablesError::Parse {
                path: path.to_path_buf(),
                source,
            },
            TablesError::Invalid { reason, .. } => TablesError::Invalid {
                path: path.to_path_buf(),
                reason,
            },
            other => other,
        })
    }

    /// Parses and validates tables from a JSON string.
    pub fn from_json(text: &str) -> Result<Self, TablesError> {
        let no_path = PathBuf::from("<runtime tables>");
        // The version is checked before the structs so that a future format
        // gets a version message rather than a confusing missing-field one.
        let raw: serde_json::Value =
            serde_json::from_str(text).map_err(|source| TablesError::Parse {
                path: no_path.clone(),
                source,
            })?;
        let invalid = |reason: String| TablesError::Invalid {
            path: no_path.clone(),
            reason,
        };
        match raw.get("format").and_then(|f| f.as_str()) {
            Some(FORMAT) => {}
            Some(other) => {
                return Err(invalid(format!(
                    "format is `{other}` but this asmc reads `{FORMAT}`; rebuild the tables with this asmc"
                )))
            }
            None => return Err(invalid(format!("missing `format` (expected `{FORMAT}`)"))),
        }
        let tables: RuntimeTables =
            serde_json::from_value(raw).map_err(|source| TablesError::Parse {
                path: no_path.clone(),
                source,
            })?;
        tables.validate().map_err(invalid)?;
        Ok(tables)
    }

    /// Serialises deterministically (pretty, trailing newline).
    pub fn to_json(&self) -> String {
        let mut s = serde_json::to_string_pretty(self)
            .unwrap_or_else(|e| unreachable!("runtime tables always serialise: {e}"));
        s.push('\n');
        s
    }

    /// Number of detector classes.
    pub fn num_classes(&self) -> usize {
        self.classes.len()
    }

    /// The class entry with this index, if any.
    pub fn class(&self, index: usize) -> Option<&ClassEntry> {
        self.classes.get(index)
    }

    /// Every invariant the runtime relies on, checked in one place (a list
    /// of independent checks, hence the length): a file that passes can be
    /// indexed without bounds failures anywhere in the tracker.
    fn validate(&self) -> Result<(), String> {
        let n = self.classes.len();
        if n == 0 {
            return Err("no classes".into());
        }
        if n > MAX_CLASSES {
            return Err(format!(
                "{n} classes; the runtime follows at most {MAX_CLASSES}"
            ));
        }
        for (i, c) in self.classes.iter().enumerate() {
            if c.index != i {
                return Err(format!(
                    "class {} ({}) is at position {i}; classes must be listed in index order",
                    c.index, c.state
                ));
            }
            if c.present.len() != self.parts.len() {
                return Err(format!(
                    "class {i} ({}) has {} presence flags for {} parts",
                    c.state,
                    c.present.len(),
                    self.parts.len()
                ));
            }
            let refs = c
                .next
                .iter()
                .chain(&c.errors)
                .chain(c.return_to.iter())
                .chain(c.then.iter());
            for &r in refs {
                if r >= n {
                    return Err(format!(
                        "class {i} ({}) refers to class {r}, but there are only {n} classes",
                        c.state
                    ));
                }
            }
            for &e in &c.errors {
                if !self.classes[e].is_error() {
                    return Err(format!(
                        "class {i} ({}) lists {e} ({}) as an error, but it is a correct state",
                        c.state, self.classes[e].state
                    ));
                }
            }
            for step in &c.steps {
                if step.to >= n || self.classes[step.to].is_error() {
                    return Err(format!(
                        "class {i} ({}): step `{}` leads to class {}, which is not a correct state",
                        c.state, step.step, step.to
                    ));
                }
            }
            if let Some(picture) = &c.picture {
                if !is_picture_path(picture) {
                    return Err(format!(
                        "class {i} ({}): picture `{picture}` must be `pictures/NAME.png`, NAME of letters, digits, `-`, `_` and `.`",
                        c.state
                    ));
                }
            }
            if c.is_error() && c.return_to.is_none() {
                return Err(format!("error class {i} ({}) has no `return_to`", c.state));
            }
            // A chained error returns to the error it was made on, which
            // comes before it: the tracker follows these back to a correct
            // class.
            if let Some(back) = c.return_to.filter(|&r| self.classes[r].is_error()) {
                if back >= i {
                    return Err(format!(
                        "error class {i} ({}) returns to error class {back}, which does not come before it",
                        c.state
                    ));
                }
            }
        }
        if self.start >= n {
            return Err(format!(
                "start class {} out of range ({n} classes)",
                self.start
            ));
        }
        if self.prev_state_encoding != "one_hot" {
            return Err(format!(
                "prev_state_encoding `{}` is not supported (only `one_hot`)",
                self.prev_state_encoding
            ));
        }
        if !(1..=MAX_VOTE_WINDOW).contains(&self.vote.window) {
            return Err(format!(
                "vote.window is {}; it must be 1 to {MAX_VOTE_WINDOW} frames",
                self.vote.window
            ));
        }
        if !(self.vote.min_agreement > 0.0 && self.vote.min_agreement <= 1.0) {
            return Err(format!(
                "vote.min_agreement {} must lie in (0, 1]",
                self.vote.min_agreement
            ));
        }
        let side = super::frames::MAX_SIDE;
        if !(1..=side).contains(&self.input.width) || !(1..=side).contains(&self.input.height) {
            return Err(format!(
                "input is {} x {} pixels; each side must be 1 to {side}",
                self.input.width, self.input.height
            ));
        }
        Ok(())
    }
}

/// A picture path the service may serve: one file, directly in
/// `pictures/`, that cannot name anything outside it.
pub fn is_picture_path(path: &str) -> bool {
    path.strip_prefix(PICTURES_DIR)
        .and_then(|p| p.strip_prefix('/'))
        .and_then(|name| name.strip_suffix(".png"))
        .is_some_and(|stem| {
            !stem.is_empty()
                && !stem.starts_with('.')
                && stem
                    .bytes()
                    .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'-' | b'_' | b'.'))
        })
}

/// The folder of the state pictures, beside `runtime.json`.
pub const PICTURES_DIR: &str = "pictures";

#[cfg(test)]
mod tests {
    use super::*;

    pub(crate) const EXAMPLE: &str = r#"{
      "format": "asmc-runtime/1",
      "assembly": "drawer",
      "parts": ["back", "side[0]", "side[1]", "screw[0]", "screw[1]"],
      "classes": [
        { "index": 0, "state": "S0", "kind": "correct", "name": "start",
          "present": [1,0,0,0,0], "next": [1], "errors": [2], "repair": null },
        { "index": 1, "state": "S1", "kind": "correct", "name": "left", "label": 7,
          "present": [1,1,0,0,0], "next": [], "errors": [], "repair": null },
        { "index": 2, "state": "E0", "kind": "error", "name": "wrong_location(left)",
          "present": [1,1,0,0,0], "return_to": 0, "then": 1,
          "cause": { "rule": "std.wrong_location", "category": "execution", "step": "left",
                     "part": "side[0]", "site": "back.l2", "expected": "back.l1" },
          "repair": ["take side[0] off back.l2 and mount it on back.l1"] }
      ],
      "start": 0,
      "prev_state_encoding": "one_hot",
      "vote": { "window": 15, "min_agreement": 0.6 },
      "input": { "width": 512, "height": 512 }
    }"#;

    #[test]
    fn parses_the_formats_example_and_round_trips() {
        let t = RuntimeTables::from_json(EXAMPLE).expect("example parses");
        assert_eq!(t.num_classes(), 3);
        assert_eq!(t.classes[1].label, Some(Label::Number(7)));
        assert!(t.classes[2].is_error());
        assert_eq!(
            t.classes[2].error_message(),
            "std.wrong_location: side[0] in step left at back.l2 (expected back.l1)"
        );
        let again = RuntimeTables::from_json(&t.to_json()).expect("round trip");
        assert_eq!(again, t);
        assert_eq!(again.to_json(), t.to_json());
    }

    #[test]
    fn refuses_other_format_versions() {
        let text = EXAMPLE.replace("asmc-runtime/1", "asmc-runtime/2");
        let err = RuntimeTables::from_json(&text).unwrap_err().to_string();
        assert!(err.contains("asmc-runtime/2"), "{err}");
        assert!(err.contains("asmc-runtime/1"), "{err}");
    }

    #[test]
    fn refuses_dangling_references_and_bad_order() {
        let text = EXAMPLE.replace("\"next\": [1]", "\"next\": [9]");
        let err = RuntimeTables::from_json(&text).unwrap_err().to_string();
        assert!(err.contains("refers to class 9"), "{err}");
        let text = EXAMPLE.replace("\"index\": 1,", "\"index\": 5,");
        let err = RuntimeTables::from_json(&text).unwrap_err().to_string();
        assert!(err.contains("index order"), "{err}");
    }

    #[test]
    fn steps_must_lead_to_correct_states_and_pictures_stay_in_their_folder() {
        let step = |to: usize| {
            EXAMPLE.replace(
                "\"next\": [1],",
                &format!("\"next\": [1], \"steps\": [{{\"step\": \"left\", \"title\": \"Left\", \"to\": {to}}}],"),
            )
        };
        let tables = RuntimeTables::from_json(&step(1)).expect("a step to S1");
        assert_eq!(tables.classes[0].steps[0].title, "Left");
        let err = RuntimeTables::from_json(&step(2)).unwrap_err().to_string();
        assert!(err.contains("not a correct state"), "{err}");
        let picture = |p: &str| {
            EXAMPLE.replace(
                "\"next\": [1],",
                &format!("\"next\": [1], \"picture\": \"{p}\","),
            )
        };
        assert!(RuntimeTables::from_json(&picture("pictures/S0.png")).is_ok());
        for bad in [
            "../S0.png",
            "pictures/../x.png",
            "/etc/S0.png",
            "pictures/a/b.png",
            "pictures/.png",
            "pictures/S0.svg",
        ] {
            let err = RuntimeTables::from_json(&picture(bad))
                .unwrap_err()
                .to_string();
            assert!(err.contains("must be `pictures/NAME.png`"), "{bad}: {err}");
        }
    }

    #[test]
    fn refuses_tables_beyond_the_limits() {
        let huge_window = EXAMPLE.replace("\"window\": 15", "\"window\": 1000000000000");
        let err = RuntimeTables::from_json(&huge_window)
            .unwrap_err()
            .to_string();
        assert!(err.contains("1 to 10000 frames"), "{err}");
        let huge_input = EXAMPLE.replace("\"width\": 512", "\"width\": 4000000000");
        let err = RuntimeTables::from_json(&huge_input)
            .unwrap_err()
            .to_string();
        assert!(err.contains("1 to 16384"), "{err}");
        let mut many: serde_json::Value = serde_json::from_str(EXAMPLE).expect("example");
        let first = many["classes"][0].clone();
        many["classes"] = serde_json::Value::Array(vec![first; MAX_CLASSES + 1]);
        let err = RuntimeTables::from_json(&many.to_string())
            .unwrap_err()
            .to_string();
        assert!(err.contains("at most 16384"), "{err}");
    }

    #[test]
    fn load_names_the_file() {
        let dir = tempfile::tempdir().expect("tempdir");
        let p = dir.path().join("runtime.json");
        std::fs::write(&p, "{ not json").expect("write");
        let err = RuntimeTables::load(&p).unwrap_err().to_string();
        assert!(err.contains("runtime.json"), "{err}");
        let err = RuntimeTables::load(&dir.path().join("missing.json"))
            .unwrap_err()
            .to_string();
        assert!(err.contains("missing.json"), "{err}");
    }
}
