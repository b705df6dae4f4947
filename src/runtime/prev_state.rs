//! Which previous state `asmc eval --model` feeds a state-aware model for
//! each image: the protocols of `--prev-state` (docs/design.md#evaluation).
//!
//! * `self`: the image's own labelled state (the class of its first label
//!   line), what the runtime sees in the middle of a step.
//! * `predecessor`: what it sees right after the user's action. For a
//!   correct state, a correct state whose `next` lists it; for an error
//!   state, a correct state whose `errors` list it (the state the error
//!   was made in). Of several, the image's file stem picks one:
//!   candidate `fnv1a64(stem) mod n` of the candidates in class order, so
//!   the images of a state cycle through all of them, the same way in
//!   every run. A state without any (the start) is fed itself, as the
//!   runtime starts from it.
//! * `none`: the all-zeros vector, no previous state at all.
//! * `labels:FILE`: a given sequence, one `STEM STATE` per line.
//!
//! An image without labels (a background image) is fed what the image
//! before it (in file-name order) was fed, the tables' `start` for the
//! first: the runtime keeps its confirmed state when it sees nothing.

use super::tables::RuntimeTables;
use std::collections::BTreeMap;
use std::fmt;
use std::path::{Path, PathBuf};
use std::str::FromStr;

/// One previous-state protocol of `--prev-state`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PrevStateProtocol {
    /// The image's own labelled state.
    Own,
    /// A predecessor of the labelled state on the graph.
    Predecessor,
    /// The all-zeros previous state.
    Zeros,
    /// The states a file gives per image stem.
    Given(PathBuf),
}

impl PrevStateProtocol {
    /// The protocols `--prev-state all` stands for.
    pub const ALL: [PrevStateProtocol; 3] = [
        PrevStateProtocol::Own,
        PrevStateProtocol::Predecessor,
        PrevStateProtocol::Zeros,
    ];

    /// A short name for folders and report columns: `self`,
    /// `predecessor`, `none` or `labels`.
    pub fn short_name(&self) -> &'static str {
        match self {
            PrevStateProtocol::Own => "self",
            PrevStateProtocol::Predecessor => "predecessor",
            PrevStateProtocol::Zeros => "none",
            PrevStateProtocol::Given(_) => "labels",
        }
    }
}

impl fmt::Display for PrevStateProtocol {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            PrevStateProtocol::Given(path) => write!(f, "labels:{}", path.display()),
            other => f.write_str(other.short_name()),
        }
    }
}

impl FromStr for PrevStateProtocol {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "self" => Ok(PrevStateProtocol::Own),
            "predecessor" => Ok(PrevStateProtocol::Predecessor),
            "none" => Ok(PrevStateProtocol::Zeros),
            other => match other.strip_prefix("labels:") {
                Some("") => Err("`labels:` needs a file: `labels:FILE`".into()),
                Some(path) => Ok(PrevStateProtocol::Given(PathBuf::from(path))),
                None => Err(format!(
                    "unknown previous-state protocol `{other}`: expected self, predecessor, none, labels:FILE or all"
                )),
            },
        }
    }
}

/// FNV-1a, 64 bits: a hash that every platform and version computes alike.
pub fn fnv1a64(bytes: &[u8]) -> u64 {
    bytes.iter().fold(0xcbf2_9ce4_8422_2325, |h, &b| {
        (h ^ u64::from(b)).wrapping_mul(0x0000_0100_0000_01b3)
    })
}

/// Per class, its predecessors in class order: for a correct state the
/// correct states whose `next` lists it, for an error state those whose
/// `errors` list it (its `return_to` when none does).
pub fn predecessors(tables: &RuntimeTables) -> Vec<Vec<usize>> {
    let mut pred = vec![Vec::new(); tables.num_classes()];
    for c in &tables.classes {
        for &to in c.next.iter().chain(&c.errors) {
            pred[to].push(c.index);
        }
    }
    for (class, list) in pred.iter_mut().enumerate() {
        list.sort_unstable();
        list.dedup();
        if list.is_empty() {
            if let Some(back) = tables.classes[class].return_to {
                list.push(back);
            }
        }
    }
    pred
}

/// The predecessor fed for an image of `class` named `stem` (see the
/// module's rule); the class itself when it has none.
pub fn predecessor_for(pred: &[Vec<usize>], class: usize, stem: &str) -> usize {
    match pred.get(class).map(Vec::as_slice) {
        None | Some([]) => class,
        Some(list) => list[(fnv1a64(stem.as_bytes()) % list.len() as u64) as usize],
    }
}

/// Turns each image's labelled state into the previous state to feed.
#[derive(Debug, Clone)]
pub struct PrevStateFeeder {
    rule: Rule,
    /// What the image before was fed (`None`: zeros).
    last: Option<usize>,
}

#[derive(Debug, Clone)]
enum Rule {
    Own,
    Predecessor(Vec<Vec<usize>>),
    Zeros,
    Given {
        path: PathBuf,
        states: BTreeMap<String, Option<usize>>,
    },
}

impl PrevStateFeeder {
    /// A feeder for one protocol; `labels:FILE` reads and checks its file
    /// against the tables here.
    pub fn new(protocol: &PrevStateProtocol, tables: &RuntimeTables) -> Result<Self, String> {
        let rule = match protocol {
            PrevStateProtocol::Own => Rule::Own,
            PrevStateProtocol::Predecessor => Rule::Predecessor(predecessors(tables)),
            PrevStateProtocol::Zeros => Rule::Zeros,
            PrevStateProtocol::Given(path) => Rule::Given {
                states: read_given(path, tables)?,
                path: path.clone(),
            },
        };
        Ok(PrevStateFeeder {
            rule,
            last: Some(tables.start),
        })
    }

    /// The class to feed one-hot for the image `stem` whose labelled state
    /// is `labelled`, or `None` for the all-zeros vector. Images come in
    /// file-name order.
    pub fn next(&mut self, stem: &str, labelled: Option<usize>) -> Result<Option<usize>, String> {
        let fed = match (&self.rule, labelled) {
            (Rule::Zeros, _) => None,
            (Rule::Given { path, states }, _) => *states.get(stem).ok_or_else(|| {
                format!(
                    "{} gives no previous state for image `{stem}`; list every image",
                    path.display()
                )
            })?,
            (_, None) => self.last,
            (Rule::Own, Some(c)) => Some(c),
            (Rule::Predecessor(pred), Some(c)) => Some(predecessor_for(pred, c, stem)),
        };
        self.last = fed;
        Ok(fed)
    }
}

/// Reads a `labels:FILE`: one `STEM STATE` per line, STATE a class index,
/// a state id (`S3`, `E0`), a state name or `none`; a line starting with
/// `#` is a comment.
fn read_given(
    path: &Path,
    tables: &RuntimeTables,
) -> Result<BTreeMap<String, Option<usize>>, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read the previous states {}: {e}", path.display()))?;
    let mut states = BTreeMap::new();
    for (i, line) in text.lines().enumerate() {
        let at = || format!("{}:{}", path.display(), i + 1);
        // A comment is a whole line: state names may hold `#`
        // (`omission(bottom)#1`).
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let (stem, state) = line
            .split_once(char::is_whitespace)
            .map(|(a, b)| (a, b.trim()))
            .ok_or_else(|| format!("{}: expected `STEM STATE`, found `{line}`", at()))?;
        let class = resolve_state(state, tables).ok_or_else(|| {
            format!(
                "{}: `{state}` is no class index, state id or state name of the tables (nor `none`)",
                at()
            )
        })?;
        if states.insert(stem.to_string(), class).is_some() {
            return Err(format!("{}: image `{stem}` is listed twice", at()));
        }
    }
    Ok(states)
}

/// `none` → zeros; else the class with this index, id or name.
fn resolve_state(state: &str, tables: &RuntimeTables) -> Option<Option<usize>> {
    if state == "none" {
        return Some(None);
    }
    if let Ok(i) = state.parse::<usize>() {
        return (i < tables.num_classes()).then_some(Some(i));
    }
    tables
        .classes
        .iter()
        .find(|c| c.state == state)
        .or_else(|| tables.classes.iter().find(|c| c.name == state))
        .map(|c| Some(c.index))
}

#[cfg(test)]
mod tests {
    use super::*;

    const TABLES: &str = include_str!("../../tests/fixtures/runtime/runtime.json");

    fn tables() -> RuntimeTables {
        RuntimeTables::from_json(TABLES).expect("fixture tables")
    }

    #[test]
    fn protocols_parse_and_print() {
        for s in ["self", "predecessor", "none", "labels:seq.txt"] {
            let p: PrevStateProtocol = s.parse().expect(s);
            assert_eq!(p.to_string(), s);
        }
        let err = "previous".parse::<PrevStateProtocol>().unwrap_err();
        assert!(err.contains("expected self, predecessor"), "{err}");
        assert!("labels:".parse::<PrevStateProtocol>().is_err());
    }

    #[test]
    fn fnv1a64_is_the_published_function() {
        // The FNV test vectors for "" and "a".
        assert_eq!(fnv1a64(b""), 0xcbf29ce484222325);
        assert_eq!(fnv1a64(b"a"), 0xaf63dc4c8601ec8c);
    }

    #[test]
    fn predecessors_follow_next_and_errors() {
        // S0 → S1 → S2 → S3, and E0 made in S0.
        let pred = predecessors(&tables());
        assert_eq!(pred, vec![vec![], vec![0], vec![1], vec![2], vec![0]]);
        assert_eq!(predecessor_for(&pred, 0, "x"), 0);
        assert_eq!(predecessor_for(&pred, 4, "x"), 0);
    }

    #[test]
    fn feeders_follow_their_protocol() {
        let t = tables();
        let feed = |p: PrevStateProtocol| {
            let mut f = PrevStateFeeder::new(&p, &t).expect("feeder");
            [("a", Some(2)), ("b", None), ("c", Some(4))]
                .iter()
                .map(|&(stem, c)| f.next(stem, c).expect("fed"))
                .collect::<Vec<_>>()
        };
        assert_eq!(
            feed(PrevStateProtocol::Own),
            vec![Some(2), Some(2), Some(4)]
        );
        assert_eq!(
            feed(PrevStateProtocol::Predecessor),
            vec![Some(1), Some(1), Some(0)]
        );
        assert_eq!(feed(PrevStateProtocol::Zeros), vec![None, None, None]);
    }

    #[test]
    fn given_states_are_read_by_index_id_or_name_and_checked() {
        let mut t = tables();
        // Names may hold `#`, as the drawer's `omission(bottom)#1`.
        t.classes[1].name = "red_on_base#1".into();
        let dir = tempfile::tempdir().expect("tempdir");
        let path = dir.path().join("seq.txt");
        std::fs::write(
            &path,
            "# stem state\na 3\nb S2\n\n  c wrong_location(red)\nd none\ne red_on_base#1\n",
        )
        .expect("write");
        let mut f = PrevStateFeeder::new(&PrevStateProtocol::Given(path.clone()), &t).expect("ok");
        let fed: Vec<_> = ["a", "b", "c", "d", "e"]
            .iter()
            .map(|s| f.next(s, Some(0)).expect("listed"))
            .collect();
        assert_eq!(fed, vec![Some(3), Some(2), Some(4), None, Some(1)]);
        let err = f.next("f", Some(0)).unwrap_err();
        assert!(err.contains("no previous state for image `f`"), "{err}");
        for (text, want) in [
            ("a S9\n", "seq.txt:1: `S9` is no class index"),
            ("a 5\n", "`5` is no class index"),
            ("a\n", "expected `STEM STATE`"),
            ("a 1\na 2\n", "seq.txt:2: image `a` is listed twice"),
        ] {
            std::fs::write(&path, text).expect("write");
            let err =
                PrevStateFeeder::new(&PrevStateProtocol::Given(path.clone()), &t).unwrap_err();
            assert!(err.contains(want), "{text:?}: {err}");
        }
        let missing = PrevStateProtocol::Given(dir.path().join("missing.txt"));
        let err = PrevStateFeeder::new(&missing, &t).unwrap_err();
        assert!(err.contains("cannot read the previous states"), "{err}");
    }
}
