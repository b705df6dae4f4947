//! Bad input never panics or hangs: every broken file gets diagnostics, and
//! a file with an error never yields a model.
//!
//! A property test mutates the shipped fixtures, packs and examples
//! (truncation, deleted and duplicated ranges, random bytes including
//! invalid UTF-8 and NUL, swapped tokens, absurd numbers); fixed cases cover
//! the classic ways to break a parser (empty files, garbage, deep nesting,
//! huge lines, CRLF, BOM). Every case runs on its own thread under a time
//! limit, so a hang fails the test instead of blocking the suite. Inputs
//! that could overflow the stack run in the `asmc` binary instead: a stack
//! overflow aborts the whole process, which would take every other test in
//! this file down with it.

mod common;

use asmc::diagnostics::{codes, github_annotations, human_report, json_report, Diagnostics, Label};
use asmc::project;
use asmc::resolve::LoadOptions;
use asmc::source::Sources;
use proptest::prelude::*;
use proptest::test_runner::{Config, RngSeed};
use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{mpsc, OnceLock};
use std::time::Duration;

/// Generous: a healthy check of any input here takes milliseconds.
const TIME_LIMIT: Duration = Duration::from_secs(10);

// ---- running one input -------------------------------------------------

/// What one check of one input produced, reduced to what the assertions
/// need (a `Model` need not cross threads).
#[derive(Debug, Clone, PartialEq)]
struct Outcome {
    has_model: bool,
    error_codes: Vec<String>,
    warning_codes: Vec<String>,
    /// `--format json` of the sorted diagnostics; also the determinism key.
    json: String,
}

impl Outcome {
    fn codes(&self) -> Vec<&str> {
        self.error_codes
            .iter()
            .chain(&self.warning_codes)
            .map(String::as_str)
            .collect()
    }
}

/// Runs `work` on a fresh thread and waits at most `limit` for it. A panic
/// on that thread is re-raised here; running past the limit is a failure.
fn within<T: Send + 'static>(
    limit: Duration,
    what: &str,
    work: impl FnOnce() -> T + Send + 'static,
) -> T {
    let (tx, rx) = mpsc::channel();
    let handle = std::thread::Builder::new()
        .name(format!("check {what}"))
        .spawn(move || {
            // The receiver is gone only if we already timed out.
            let _ = tx.send(work());
        })
        .expect("spawn a checker thread");
    match rx.recv_timeout(limit) {
        Ok(value) => {
            let _ = handle.join();
            value
        }
        Err(mpsc::RecvTimeoutError::Disconnected) => match handle.join() {
            Err(payload) => std::panic::resume_unwind(payload),
            Ok(()) => panic!("checking {what} ended without a result"),
        },
        Err(mpsc::RecvTimeoutError::Timeout) => {
            panic!("checking {what} did not finish within {limit:?}: a hang")
        }
    }
}

/// Checks `bytes` as the file `path` the way `asmc check` does: UTF-8 text
/// goes through `load_text` in memory (so relative meshes and imports
/// resolve next to `path`); anything else is written to a temporary file
/// of the same name and read with `load`.
fn check_bytes(path: &Path, bytes: Vec<u8>) -> Outcome {
    let mut tmp = None;
    let loaded = match String::from_utf8(bytes) {
        Ok(text) => project::load_text(path, text),
        Err(e) => {
            let dir = tempfile::tempdir().expect("temporary directory");
            let name = path.file_name().unwrap_or_else(|| "input.asm".as_ref());
            let file = dir.path().join(name);
            std::fs::write(&file, e.as_bytes()).expect("write the temporary file");
            tmp = Some(dir);
            project::load(&file, &LoadOptions::default()).expect("the temporary file is readable")
        }
    };
    let (sources, diags) = (&loaded.sources, &loaded.diagnostics);
    assert_spans_in_bounds(diags, sources);
    let sorted = loaded.sorted();
    // The renderers run on everything the check found; none may panic.
    let _ = human_report(&sorted, sources, false);
    let _ = github_annotations(&sorted, sources);
    let mut json = json_report(&sorted, sources);
    if let Some(dir) = &tmp {
        // The temporary folder's name differs from run to run.
        json = json.replace(&dir.path().display().to_string(), "<tmp>");
    }
    if let Err(e) = serde_json::from_str::<serde_json::Value>(&json) {
        panic!("--format json is not JSON ({e}):\n{json}");
    }
    let pick = |severity| {
        sorted
            .iter()
            .filter(|d| d.severity == severity)
            .map(|d| d.code.to_string())
            .collect::<Vec<_>>()
    };
    Outcome {
        has_model: loaded.checked.is_some(),
        error_codes: pick(asmc::diagnostics::Severity::Error),
        warning_codes: pick(asmc::diagnostics::Severity::Warning),
        json,
    }
}

fn assert_spans_in_bounds(diags: &Diagnostics, sources: &Sources) {
    for d in &diags.items {
        let labels = std::iter::once(&d.primary).chain(&d.secondary);
        for Label { span, .. } in labels {
            let text = &sources.get(span.file).text;
            assert!(
                span.start <= span.end && span.end <= text.len(),
                "{} has a span {}..{} outside its file of {} bytes",
                d.code,
                span.start,
                span.end,
                text.len()
            );
            // The not-UTF-8 span points into the lossy text by byte offset
            // of the original; only its start is promised to be a boundary.
            let end_ok = d.code == codes::NOT_UTF8 || text.is_char_boundary(span.end);
            assert!(
                text.is_char_boundary(span.start) && end_ok,
                "{} has a span {}..{} that cuts a character",
                d.code,
                span.start,
                span.end
            );
        }
    }
}

/// Checks under the time limit and asserts the contract of the front end:
/// an error means no model, and no model means an error was reported.
fn check_within(path: &Path, bytes: Vec<u8>) -> Outcome {
    let owned = path.to_path_buf();
    let outcome = within(TIME_LIMIT, &path.display().to_string(), move || {
        check_bytes(&owned, bytes)
    });
    assert_eq!(
        outcome.has_model,
        outcome.error_codes.is_empty(),
        "a model must come exactly when there is no error; got model={} with errors {:?}",
        outcome.has_model,
        outcome.error_codes
    );
    outcome
}

#[track_caller]
fn assert_error(outcome: &Outcome, code: &str) {
    assert!(
        outcome.error_codes.iter().any(|c| c == code),
        "expected an error {code}, got {:?}",
        outcome.codes()
    );
}

// ---- the corpus --------------------------------------------------------

fn root() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR"))
}

/// The files the mutations start from: the language fixtures, the shipped
/// packs and the bundled examples, sorted for a stable order.
fn corpus() -> &'static [(PathBuf, Vec<u8>)] {
    static CORPUS: OnceLock<Vec<(PathBuf, Vec<u8>)>> = OnceLock::new();
    CORPUS.get_or_init(|| {
        let mut paths = Vec::new();
        for (dir, depth) in [
            ("tests/fixtures/language", 0),
            ("rules", 0),
            ("examples", 1),
        ] {
            collect(&root().join(dir), depth, &mut paths);
        }
        paths.sort();
        let files: Vec<(PathBuf, Vec<u8>)> = paths
            .into_iter()
            .map(|p| {
                let bytes =
                    std::fs::read(&p).unwrap_or_else(|e| panic!("read {}: {e}", p.display()));
                (p, bytes)
            })
            .collect();
        assert!(files.len() >= 5, "the corpus is missing: {files:?}");
        files
    })
}

/// `.asm` and `.rules` files in `dir` and, for `depth` > 0, its subfolders.
fn collect(dir: &Path, depth: usize, out: &mut Vec<PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for entry in entries.flatten() {
        let path = entry.path();
        if path.is_dir() {
            if depth > 0 {
                collect(&path, depth - 1, out);
            }
        } else if path.extension().is_some_and(|e| e == "asm" || e == "rules") {
            out.push(path);
        }
    }
}

// ---- mutations ---------------------------------------------------------

/// One edit of a file. Positions are drawn as raw numbers and reduced
/// modulo the length of the text at the time the edit applies, so edits
/// compose on texts of any length.
#[derive(Debug, Clone)]
enum Mutation {
    Truncate(usize),
    Delete {
        at: usize,
        len: usize,
    },
    Duplicate {
        at: usize,
        len: usize,
        to: usize,
    },
    Insert {
        at: usize,
        bytes: Vec<u8>,
    },
    SwapTokens(usize, usize),
    /// Two names trade places: usually still parses, so it reaches name
    /// resolution (unknown parts, wrong kinds, cycles ...).
    SwapWords(usize, usize),
    /// One name is overwritten with another name of the file.
    CopyWord {
        from: usize,
        to: usize,
    },
    HugeNumber {
        nth: usize,
        with: &'static str,
    },
}

const HUGE_NUMBERS: &[&str] = &[
    "1e999",
    "-1e999",
    "99999999999999999999",
    "340282366920938463463374607431768211457",
    "1e-999",
    "0",
    "-0",
    "0.0000000000000000000000000001",
];

/// Byte strings that tend to break lexers: invalid UTF-8, NUL, a BOM in the
/// middle, CRLF, openers without closers, comment and string delimiters.
const NASTY: &[&[u8]] = &[
    b"\0",
    b"\xff",
    b"\xc3",
    b"\xe2\x82",
    b"\xef\xbb\xbf",
    b"\r\n",
    b"\r",
    b"{",
    b"}",
    b"(",
    b")",
    b"[",
    b"]",
    b"\"",
    b"\\",
    b"/*",
    b"*/",
    b"//",
    b"{{",
    b"}}",
    b"{part",
    b".",
    b",",
    b":",
    b"=",
    b"%",
    b"-",
    b"e",
    b"\xf0\x9f\xa6\x80",
];

fn mutation() -> impl Strategy<Value = Mutation> {
    let inserted = prop_oneof![
        prop::collection::vec(any::<u8>(), 1..12),
        prop::sample::select(NASTY).prop_map(|b| b.to_vec()),
    ];
    // Edits that keep the file parseable are weighted up: random bytes
    // almost always stop at the parser, and the resolver needs testing too.
    prop_oneof![
        1 => any::<usize>().prop_map(Mutation::Truncate),
        2 => (any::<usize>(), 1..200usize).prop_map(|(at, len)| Mutation::Delete { at, len }),
        2 => (any::<usize>(), 1..400usize, any::<usize>()).prop_map(|(at, len, to)| Mutation::Duplicate { at, len, to }),
        2 => (any::<usize>(), inserted).prop_map(|(at, bytes)| Mutation::Insert { at, bytes }),
        1 => (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapTokens(a, b)),
        3 => (any::<usize>(), any::<usize>()).prop_map(|(a, b)| Mutation::SwapWords(a, b)),
        3 => (any::<usize>(), any::<usize>()).prop_map(|(from, to)| Mutation::CopyWord { from, to }),
        3 => (any::<usize>(), prop::sample::select(HUGE_NUMBERS)).prop_map(|(nth, with)| Mutation::HugeNumber { nth, with }),
    ]
}

/// Byte ranges of the tokens of `text`: words and numbers (with `.`, so
/// `side[0].p1` splits into a few), strings, and single other characters.
fn tokens(text: &[u8]) -> Vec<(usize, usize)> {
    let word = |b: u8| b.is_ascii_alphanumeric() || b == b'_' || b == b'.';
    let mut out = Vec::new();
    let mut i = 0;
    while i < text.len() {
        let start = i;
        match text[i] {
            b if b.is_ascii_whitespace() => {
                i += 1;
                continue;
            }
            b'"' => {
                i += 1;
                while i < text.len() && text[i] != b'"' && text[i] != b'\n' {
                    i += if text[i] == b'\\' { 2 } else { 1 };
                }
                i = (i + 1).min(text.len());
            }
            b if word(b) => {
                while i < text.len() && word(text[i]) {
                    i += 1;
                }
            }
            _ => i += 1,
        }
        out.push((start, i));
    }
    out
}

/// Words that start an item or a clause; swapping them is a syntax error,
/// which the other mutations already produce plenty of.
const KEYWORDS: &[&str] = &[
    "use",
    "assembly",
    "title",
    "units",
    "connector",
    "fits",
    "part",
    "shape",
    "box",
    "cylinder",
    "sphere",
    "mesh",
    "type",
    "mount",
    "at",
    "facing",
    "roll",
    "partition",
    "start",
    "rotated",
    "about",
    "step",
    "after",
    "on",
    "turned",
    "occupies",
    "label",
    "errors",
    "with",
    "render",
    "camera",
    "image",
    "samples",
    "per",
    "state",
    "split",
    "backgrounds",
    "min_visible",
    "seed",
    "rule",
    "category",
    "param",
    "message",
    "repair",
    "allow",
    "overlap",
    "for",
    "in",
    "where",
    "place",
    "flipped",
    "omit",
    "symmetry",
    "plane",
    "not",
    "and",
    "or",
    "r",
    "h",
    "x",
];

/// The tokens that are names (or dotted paths of names), keywords aside.
fn words(text: &[u8]) -> Vec<(usize, usize)> {
    tokens(text)
        .into_iter()
        .filter(|&(s, e)| {
            (text[s].is_ascii_alphabetic() || text[s] == b'_')
                && !KEYWORDS.iter().any(|k| k.as_bytes() == &text[s..e])
        })
        .collect()
}

/// Exchanges the `a`-th and `b`-th of `toks` (reduced modulo their number).
fn swap(text: &mut Vec<u8>, toks: &[(usize, usize)], a: usize, b: usize) {
    if toks.len() < 2 {
        return;
    }
    let (i, j) = (a % toks.len(), b % toks.len());
    let (first, second) = (toks[i.min(j)], toks[i.max(j)]);
    if first == second {
        return;
    }
    let mut out = text[..first.0].to_vec();
    out.extend_from_slice(&text[second.0..second.1]);
    out.extend_from_slice(&text[first.1..second.0]);
    out.extend_from_slice(&text[first.0..first.1]);
    out.extend_from_slice(&text[second.1..]);
    *text = out;
}

fn apply(text: &mut Vec<u8>, m: &Mutation) {
    let n = text.len();
    match m {
        Mutation::Truncate(at) => text.truncate(at % (n + 1)),
        Mutation::Delete { at, len } if n > 0 => {
            let start = at % n;
            let end = (start + len).min(n);
            text.drain(start..end);
        }
        Mutation::Duplicate { at, len, to } if n > 0 => {
            let start = at % n;
            let piece = text[start..(start + len).min(n)].to_vec();
            let to = to % (n + 1);
            text.splice(to..to, piece);
        }
        Mutation::Insert { at, bytes } => {
            let at = at % (n + 1);
            text.splice(at..at, bytes.iter().copied());
        }
        Mutation::SwapTokens(a, b) => swap(text, &tokens(text), *a, *b),
        Mutation::SwapWords(a, b) => swap(text, &words(text), *a, *b),
        Mutation::CopyWord { from, to } => {
            let w = words(text);
            if w.len() >= 2 {
                let (s, e) = w[from % w.len()];
                let piece = text[s..e].to_vec();
                let (ts, te) = w[to % w.len()];
                text.splice(ts..te, piece);
            }
        }
        Mutation::HugeNumber { nth, with } => {
            let numbers: Vec<(usize, usize)> = tokens(text)
                .into_iter()
                .filter(|&(s, _)| text[s].is_ascii_digit())
                .collect();
            if let Some(&(s, e)) = numbers.get(nth % numbers.len().max(1)) {
                text.splice(s..e, with.bytes());
            }
        }
        Mutation::Delete { .. } | Mutation::Duplicate { .. } => {}
    }
}

fn proptest_config() -> Config {
    Config {
        // PROPTEST_CASES=20000 for a deeper search; 500 keep `cargo test` quick.
        cases: std::env::var("PROPTEST_CASES")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(500),
        // Failures are reported with their shrunk input; no files are left
        // in the source tree.
        failure_persistence: None,
        // Fixed, so every run tries the same inputs; PROPTEST_RNG_SEED=N
        // explores others.
        rng_seed: RngSeed::Fixed(
            std::env::var("PROPTEST_RNG_SEED")
                .ok()
                .and_then(|v| v.parse().ok())
                .unwrap_or(0x61736d63),
        ),
        max_shrink_iters: 2_000,
        ..Config::default()
    }
}

proptest! {
    #![proptest_config(proptest_config())]

    #[test]
    fn mutated_files_never_panic_hang_or_yield_a_model_with_errors(
        pick in any::<prop::sample::Index>(),
        edits in prop::collection::vec(mutation(), 1..3),
    ) {
        let (path, original) = &corpus()[pick.index(corpus().len())];
        let mut text = original.clone();
        for m in &edits {
            apply(&mut text, m);
        }
        let first = check_within(path, text.clone());
        // Determinism: the same bytes give the same diagnostics.
        let again = check_within(path, text);
        prop_assert_eq!(first, again);
    }
}

#[test]
fn the_mutations_do_what_they_say() {
    let mut t = b"part side[2] { shape box(12, 250, 100) }".to_vec();
    apply(
        &mut t,
        &Mutation::HugeNumber {
            nth: 1,
            with: "1e999",
        },
    );
    assert_eq!(t, b"part side[2] { shape box(1e999, 250, 100) }");
    apply(&mut t, &Mutation::SwapTokens(0, 1));
    assert_eq!(t, b"side part[2] { shape box(1e999, 250, 100) }");
    apply(&mut t, &Mutation::Truncate(9));
    assert_eq!(t, b"side part");
    apply(
        &mut t,
        &Mutation::Insert {
            at: 4,
            bytes: b"\xff".to_vec(),
        },
    );
    assert_eq!(t, b"side\xff part");
    apply(&mut t, &Mutation::Delete { at: 4, len: 1 });
    apply(
        &mut t,
        &Mutation::Duplicate {
            at: 0,
            len: 4,
            to: 9,
        },
    );
    assert_eq!(t, b"side partside");
    assert_eq!(
        tokens(b"a \"b c\" (x)"),
        [(0, 1), (2, 7), (8, 9), (9, 10), (10, 11)]
    );
    let mut w = b"step a after b { mount p.m on q.n }".to_vec();
    apply(&mut w, &Mutation::SwapWords(0, 1));
    assert_eq!(w, b"step b after a { mount p.m on q.n }");
    apply(&mut w, &Mutation::CopyWord { from: 2, to: 3 });
    assert_eq!(w, b"step b after a { mount p.m on p.m }");
}

// ---- fixed cases -------------------------------------------------------

fn at(name: &str) -> PathBuf {
    // A folder that does not exist: nothing relative resolves by accident.
    root().join("tests/no-such-folder").join(name)
}

/// A deterministic byte stream (xorshift), so the garbage is the same on
/// every run.
fn garbage(len: usize, seed: u64) -> Vec<u8> {
    let mut x = seed.max(1);
    (0..len)
        .map(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 24) as u8
        })
        .collect()
}

#[test]
fn empty_and_comment_only_files_are_diagnosed() {
    for (name, text) in [
        ("empty.asm", ""),
        ("blank.asm", "  \n\t\n"),
        ("comments.asm", "// nothing here\n/* nor here */\n"),
        ("open_comment.asm", "/* never closed\nassembly a {}\n"),
    ] {
        let out = check_within(&at(name), text.into());
        assert!(!out.error_codes.is_empty(), "{name}: no error");
    }
    // An empty rule pack is a pack with no rules: clean, not an error.
    let pack = check_within(&at("empty.rules"), b"// no rules yet\n".to_vec());
    assert!(pack.has_model, "{:?}", pack.codes());
}

#[test]
fn binary_garbage_is_diagnosed() {
    for seed in 1..=8 {
        let out = check_within(&at("garbage.asm"), garbage(4096, seed));
        assert_error(&out, "asm::not-utf8");
    }
    // Garbage that happens to be UTF-8 (printable ASCII) is a syntax error.
    for seed in 1..=8 {
        let ascii: Vec<u8> = garbage(4096, seed)
            .into_iter()
            .map(|b| b' ' + b % 95)
            .collect();
        let out = check_within(&at("ascii.asm"), ascii);
        assert!(!out.error_codes.is_empty(), "seed {seed}: no error");
    }
    let rules = check_within(&at("garbage.rules"), garbage(4096, 99));
    assert_error(&rules, "asm::not-utf8");
}

#[test]
fn deep_nesting_is_diagnosed() {
    let parens = format!("assembly a {{ title {} }}", "(".repeat(100_000));
    assert_error(
        &check_within(&at("parens.asm"), parens.into()),
        "asm::nesting-too-deep",
    );
    let braces = "{".repeat(10_000);
    assert!(!check_within(&at("braces.asm"), braces.into())
        .error_codes
        .is_empty());
    let lists = format!(
        "rule r {{\n  category execution\n  param p = {}1{}\n  omit\n}}\n",
        "[".repeat(10_000),
        "]".repeat(10_000)
    );
    assert_error(
        &check_within(&at("lists.rules"), lists.into()),
        "asm::nesting-too-deep",
    );
    let calls = format!(
        "rule r {{\n  category execution\n  for s in sites where {}s{}\n  omit\n}}\n",
        "f(".repeat(50_000),
        ")".repeat(50_000)
    );
    assert_error(
        &check_within(&at("calls.rules"), calls.into()),
        "asm::nesting-too-deep",
    );
}

#[test]
fn a_megabyte_line_is_handled() {
    let title = format!("assembly a {{ title \"{}\" }}\n", "x".repeat(1 << 20));
    assert!(!check_within(&at("long_title.asm"), title.into())
        .error_codes
        .is_empty());
    let open = format!("assembly a {{ title \"{}\n}}\n", "y".repeat(1 << 20));
    assert_error(
        &check_within(&at("open_string.asm"), open.into()),
        "asm::syntax-error",
    );
    // Names and numbers beyond 256 characters are refused before parsing.
    let word = format!("assembly {} {{}}\n", "z".repeat(1 << 20));
    assert_error(
        &check_within(&at("long_name.asm"), word.into()),
        "asm::name-too-long",
    );
    let digits = format!(
        "assembly a {{ part p {{ shape box({}, 1, 1) }} }}\n",
        "9".repeat(1 << 20)
    );
    assert_error(
        &check_within(&at("long_number.asm"), digits.into()),
        "asm::name-too-long",
    );
}

#[test]
fn a_nul_byte_is_diagnosed() {
    let (path, text) = corpus()
        .iter()
        .find(|(p, _)| p.ends_with("tests/fixtures/language/drawer.asm"))
        .expect("the drawer fixture");
    // Where code is expected (a NUL inside a comment is comment text).
    let keyword = text
        .windows(8)
        .position(|w| w == b"assembly")
        .expect("an assembly");
    for at_byte in [0, keyword, keyword + 8, text.len()] {
        let mut with_nul = text.clone();
        with_nul.insert(at_byte, 0);
        let out = check_within(path, with_nul);
        assert!(
            !out.error_codes.is_empty(),
            "NUL at byte {at_byte}: no error"
        );
    }
}

#[test]
fn huge_and_tiny_numbers_are_diagnosed_not_used() {
    let part = |dims: &str| {
        format!(
            "assembly a {{\n  part p {{\n    shape box({dims})\n    mount m: hole at (0, 0, 0) facing +z\n  }}\n  start p\n}}\n"
        )
    };
    for dims in [
        "1e999, 1, 1",
        "1, -1e999, 1",
        "1, 1, 340282366920938463463374607431768211457e999",
    ] {
        let out = check_within(&at("huge.asm"), part(dims).into());
        assert_error(&out, "asm::number-out-of-range");
    }
    let count =
        "assembly a {\n  part p[99999999999999999999] { shape sphere(r: 1) }\n  start p[0]\n}\n";
    assert_error(
        &check_within(&at("count.asm"), count.into()),
        "asm::number-out-of-range",
    );
    let many = "assembly a {\n  part p[4000000000] { shape sphere(r: 1) }\n  start p[0]\n}\n";
    assert!(!check_within(&at("many.asm"), many.into())
        .error_codes
        .is_empty());
}

/// Found by the property test (a token swap in `render_block.asm`): a bare
/// number where a percentage belongs.
#[test]
fn a_bare_number_where_a_percentage_belongs_is_a_diagnostic() {
    let (path, text) = corpus()
        .iter()
        .find(|(p, _)| p.ends_with("tests/fixtures/language/render_block.asm"))
        .expect("the render block fixture");
    let text = String::from_utf8(text.clone()).expect("UTF-8 fixture");
    assert!(text.contains("split 70% train"), "the fixture changed");
    for (from, to) in [
        ("split 70% train", "split 70 train"),
        ("10% val", "10 val"),
        ("20% test", "20px test"),
    ] {
        let out = check_within(path, text.replace(from, to).into_bytes());
        assert_error(&out, "asm::wrong-unit");
    }
}

/// Checks `main` after writing `files` (name, bytes) into a fresh folder.
fn check_files(main: &str, files: &[(&str, Vec<u8>)]) -> Outcome {
    let dir = tempfile::tempdir().expect("temporary directory");
    for (name, bytes) in files {
        std::fs::write(dir.path().join(name), bytes).expect("write input");
    }
    std::fs::create_dir(dir.path().join("folder.stl")).expect("create folder");
    let path = dir.path().join(main);
    let bytes = std::fs::read(&path).expect("read the main file");
    let mut out = check_within(&path, bytes);
    out.json = out.json.replace(&dir.path().display().to_string(), "<tmp>");
    out
}

fn with_mesh(mesh: &str) -> Vec<u8> {
    format!(
        "assembly a {{\n  part base {{\n    mesh \"{mesh}\"\n    mount h: hole at (0, 0, 5) facing +z\n  }}\n  start base\n}}\n"
    )
    .into_bytes()
}

#[test]
fn broken_meshes_are_diagnosed() {
    let mut huge_stl = vec![0u8; 80];
    huge_stl.extend_from_slice(&u32::MAX.to_le_bytes());
    let ply = |vertices: &str, body: &str| {
        format!(
            "ply\nformat ascii 1.0\nelement vertex {vertices}\nproperty float x\nproperty float y\nproperty float z\n\
             element face 1\nproperty list uchar int vertex_indices\nend_header\n{body}"
        )
        .into_bytes()
    };
    let meshes: Vec<(&str, Vec<u8>)> = vec![
        ("empty.stl", Vec::new()),
        // A binary STL that claims four billion triangles and holds none.
        ("huge.stl", huge_stl),
        ("nan.stl", b"solid x\n facet normal 0 0 1\n  outer loop\n   vertex nan 0 0\n   vertex 0 1 0\n   vertex 0 0 1\n  endloop\n endfacet\nendsolid x\n".to_vec()),
        ("garbage.stl", garbage(3000, 5)),
        ("index.obj", b"v 0 0 0\nv 1 0 0\nf 1 2 99999999\n".to_vec()),
        ("negative.obj", b"v 0 0 0\nf -5 -6 -7\n".to_vec()),
        ("garbage.obj", garbage(3000, 6)),
        ("index.ply", ply("3", "0 0 0\n1 0 0\n0 1 0\n3 0 1 77\n")),
        ("huge.ply", ply("4000000000", "0 0 0\n")),
        ("garbage.ply", garbage(3000, 7)),
        ("folder.stl", Vec::new()),
    ];
    for (mesh, bytes) in &meshes {
        let mut files = vec![("main.asm", with_mesh(mesh))];
        if *mesh != "folder.stl" {
            files.push((mesh, bytes.clone()));
        }
        let out = check_files("main.asm", &files);
        assert!(
            out.error_codes.iter().any(|c| c.starts_with("asm::mesh-")),
            "{mesh}: expected a mesh error, got {:?}",
            out.codes()
        );
    }
    let out = check_files("main.asm", &[("main.asm", with_mesh("nowhere/none.stl"))]);
    assert_error(&out, "asm::mesh-missing");
}

#[test]
fn broken_imports_are_diagnosed() {
    let assembly = |pack: &str| {
        format!("use \"{pack}\"\nassembly a {{\n  part p {{ shape sphere(r: 1) }}\n  start p\n}}\n")
            .into_bytes()
    };
    let cases: Vec<(&str, Vec<u8>)> = vec![
        ("binary.rules", garbage(2000, 11)),
        (
            "latin1.rules",
            b"rule caf\xe9 { category execution omit }\n".to_vec(),
        ),
        (
            "truncated.rules",
            b"rule r {\n  category execution\n  for s in sites where".to_vec(),
        ),
        ("assembly.rules", b"assembly x {}\n".to_vec()),
        (
            "self.rules",
            b"use \"self.rules\"\nrule r { category execution omit }\n".to_vec(),
        ),
    ];
    for (pack, bytes) in &cases {
        let files = [("main.asm", assembly(pack)), (pack, bytes.clone())];
        let out = check_files("main.asm", &files);
        assert!(!out.error_codes.is_empty(), "use \"{pack}\": no error");
    }
    let out = check_files("main.asm", &[("main.asm", assembly("missing.rules"))]);
    assert_error(&out, "asm::use-missing");
    let out = check_files("main.asm", &[("main.asm", assembly("folder.stl"))]);
    assert!(!out.error_codes.is_empty(), "use of a folder: no error");
}

/// Every clean file of the corpus stays clean with CRLF line ends, with a
/// byte-order mark, and with both.
#[test]
fn crlf_and_bom_variants_of_clean_files_stay_clean() {
    let mut tried = 0;
    for (path, bytes) in corpus() {
        let plain = check_within(path, bytes.clone());
        if !plain.codes().is_empty() {
            continue;
        }
        tried += 1;
        let crlf: Vec<u8> = String::from_utf8_lossy(bytes)
            .replace("\r\n", "\n")
            .replace('\n', "\r\n")
            .into_bytes();
        let mut bom = b"\xef\xbb\xbf".to_vec();
        bom.extend_from_slice(bytes);
        let mut both = b"\xef\xbb\xbf".to_vec();
        both.extend_from_slice(&crlf);
        for (what, variant) in [("CRLF", crlf), ("BOM", bom), ("BOM+CRLF", both)] {
            let out = check_within(path, variant);
            assert!(
                out.codes().is_empty() && out.has_model,
                "{} with {what} is not clean: {:?}",
                path.display(),
                out.codes()
            );
        }
    }
    assert!(tried >= 5, "too few clean files in the corpus ({tried})");
}

// ---- inputs that could overflow the stack ------------------------------

/// Runs `asmc check --format json` on `text` written to a temporary file
/// and returns its exit code; a signal (a crash) is `None`.
fn exit_code_of_check(name: &str, text: &str) -> (Option<i32>, String) {
    let dir = tempfile::tempdir().expect("temporary directory");
    let file = dir.path().join(name);
    std::fs::write(&file, text).expect("write input");
    let mut child = Command::new(env!("CARGO_BIN_EXE_asmc"))
        .args(["check", "--format", "json"])
        .arg(&file)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .expect("run asmc");
    let started = std::time::Instant::now();
    loop {
        if let Some(status) = child.try_wait().expect("wait for asmc") {
            let mut stderr = String::new();
            if let Some(mut e) = child.stderr.take() {
                use std::io::Read;
                let _ = e.read_to_string(&mut stderr);
            }
            return (status.code(), stderr);
        }
        if started.elapsed() > TIME_LIMIT {
            let _ = child.kill();
            let _ = child.wait();
            panic!("`asmc check {name}` did not finish within {TIME_LIMIT:?}: a hang");
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn rule_where(condition: &str) -> String {
    format!("rule r {{\n  category execution\n  for s in sites where {condition}\n  place part on s\n}}\n")
}

/// Long operator chains nest in the syntax tree without any bracket, so
/// the bracket limit does not catch them. They must be a diagnostic (exit
/// 1) or accepted (exit 0), never a crash.
#[test]
fn long_operator_chains_do_not_crash() {
    let n = 100_000;
    let cases = [
        (
            "nots.rules",
            rule_where(&format!("{}free(s)", "not ".repeat(n))),
        ),
        ("ors.rules", rule_where(&vec!["free(s)"; n].join(" or "))),
        ("ands.rules", rule_where(&vec!["free(s)"; n].join(" and "))),
        ("compares.rules", rule_where(&vec!["s"; n].join(" == "))),
    ];
    let mut crashes = Vec::new();
    for (name, text) in cases {
        let (code, stderr) = exit_code_of_check(name, &text);
        if !matches!(code, Some(0) | Some(1)) {
            let first_lines: Vec<&str> = stderr
                .lines()
                .filter(|l| !l.trim().is_empty())
                .take(2)
                .collect();
            crashes.push(format!(
                "`asmc check {name}` ({n} operators): exit {code:?}: {}",
                first_lines.join(" / ")
            ));
        }
    }
    assert!(
        crashes.is_empty(),
        "crashed instead of reporting:\n{}",
        crashes.join("\n")
    );
}

#[test]
fn long_lists_of_names_do_not_crash() {
    let base = "assembly a {\n  connector peg fits hole\n  part base {\n    shape box(10, 10, 10)\n    mount h: hole at (0, 0, 5) facing +z\n  }\n  part pin {\n    shape cylinder(r: 1, h: 4)\n    mount p: peg at (0, 0, -2) facing -z\n  }\n  start base\n  step one { mount pin.p on base.h }\n}\n";
    let n = 100_000;
    let cases = [
        (
            "path.asm",
            base.replace("pin.p on", &format!("pin{} on", ".p".repeat(n))),
        ),
        (
            "occupies.asm",
            base.replace(
                "on base.h }",
                &format!("on base.h occupies {} }}", vec!["base.h"; n].join(", ")),
            ),
        ),
        (
            "after.asm",
            base.replace(
                "step one {",
                &format!("step one after {} {{", vec!["one"; 1000].join(", ")),
            ),
        ),
    ];
    for (name, text) in cases {
        let (code, stderr) = exit_code_of_check(name, &text);
        assert_eq!(
            code,
            Some(1),
            "`asmc check {name}`: exit {code:?}\n{stderr}"
        );
    }
}

// ---- limits ------------------------------------------------------------
//
// Each limit of docs/language.md "Limits" refuses input beyond it with a
// diagnostic or a clear error instead of exhausting memory or time.

#[test]
fn expressions_have_at_most_512_terms() {
    let conditions = |n: usize| rule_where(&vec!["free(s)"; n].join(" or "));
    let within = check_within(&at("short.rules"), conditions(200).into());
    assert!(
        !within.codes().contains(&"asm::nesting-too-deep"),
        "399 terms are allowed: {:?}",
        within.codes()
    );
    let beyond = check_within(&at("long.rules"), conditions(300).into());
    assert_error(&beyond, "asm::nesting-too-deep");
    assert!(beyond.json.contains("at most 512"), "{}", beyond.json);
}

#[test]
fn source_files_beyond_64_mib_are_refused_unread() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let big = dir.path().join("big.asm");
    // Sparse: nothing is written, the size alone must refuse it.
    let file = std::fs::File::create(&big).expect("create");
    file.set_len((64 << 20) + 1).expect("grow");
    let out = Command::new(env!("CARGO_BIN_EXE_asmc"))
        .arg("check")
        .arg(&big)
        .output()
        .expect("run asmc");
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("larger than 64 MiB"), "{stderr}");
    // Imported, it is a diagnostic at the `use` line.
    let main = dir.path().join("main.asm");
    std::fs::write(
        &main,
        "use \"big.rules\"\nassembly a {\n  part p { shape sphere(r: 1) }\n  start p\n}\n",
    )
    .expect("write");
    std::fs::rename(&big, dir.path().join("big.rules")).expect("rename");
    let out = check_within(&main, std::fs::read(&main).expect("read"));
    assert_error(&out, "asm::use-missing");
    assert!(out.json.contains("larger than 64 MiB"), "{}", out.json);
}

fn parts_text(parts: &[(&str, u64)]) -> String {
    let mut text = String::from("assembly a {\n");
    for (name, count) in parts {
        text += &format!("  part {name}[{count}] {{ shape sphere(r: 1) }}\n");
    }
    text += &format!("  start {}[0]\n}}\n", parts[0].0);
    text
}

#[test]
fn instance_counts_are_limited_per_part_and_in_all() {
    let one = check_within(&at("one.asm"), parts_text(&[("p", 10_001)]).into());
    assert_error(&one, "asm::invalid-size");
    assert!(one.json.contains("1 to 10000 instances"), "{}", one.json);
    let fits = check_within(
        &at("fits.asm"),
        parts_text(&[("p", 4000), ("q", 6000)]).into(),
    );
    assert!(
        !fits.codes().contains(&"asm::too-many-instances"),
        "{:?}",
        fits.codes()
    );
    let all = check_within(
        &at("all.asm"),
        parts_text(&[("p", 4000), ("q", 6000), ("r", 1)]).into(),
    );
    // Only the limit is reported, not thousands of follow-up warnings.
    assert_eq!(all.codes(), vec!["asm::too-many-instances"]);
    assert!(all.json.contains("10001 part instances"), "{}", all.json);
}

#[test]
fn meshes_beyond_the_size_and_triangle_limits_are_diagnosed() {
    let dir = tempfile::tempdir().expect("temporary directory");
    let main = dir.path().join("main.asm");
    let check_mesh = |mesh: &str| {
        std::fs::write(&main, with_mesh(mesh)).expect("write");
        let mut out = check_within(&main, std::fs::read(&main).expect("read"));
        out.json = out.json.replace(&dir.path().display().to_string(), "<tmp>");
        out
    };
    // Sparse, so the test writes nothing: the size is refused unread.
    let big = std::fs::File::create(dir.path().join("big.stl")).expect("create");
    big.set_len((256 << 20) + 1).expect("grow");
    let out = check_mesh("big.stl");
    assert_error(&out, "asm::mesh-too-large");
    assert!(out.json.contains("at most 256 MiB"), "{}", out.json);
    // A PLY header declaring more faces than allowed: refused before the
    // (missing) body is parsed.
    std::fs::write(
        dir.path().join("scan.ply"),
        "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n\
         property float z\nelement face 5000001\nproperty list uchar int vertex_indices\nend_header\n",
    )
    .expect("write");
    let out = check_mesh("scan.ply");
    assert_error(&out, "asm::mesh-too-large");
    assert!(out.json.contains("5000001 face elements"), "{}", out.json);
}

/// An assembly of `steps` pegs that go into their own holes in any order:
/// 2^steps correct states.
fn independent_steps(steps: usize, spare_instances: usize) -> String {
    common::pegs(steps, common::PegOrder::AnyOrder, spare_instances, false)
}

/// Runs `asmc build` (no error rules: the correct states are what counts)
/// and returns its exit code and stderr.
fn build_exit(text: &str, extra: &[&str]) -> (Option<i32>, String) {
    let dir = tempfile::tempdir().expect("temporary directory");
    let file = dir.path().join("grid.asm");
    std::fs::write(&file, text).expect("write");
    let out = Command::new(env!("CARGO_BIN_EXE_asmc"))
        .arg("build")
        .arg(&file)
        .arg("-o")
        .arg(dir.path().join("out"))
        .args(extra)
        .output()
        .expect("run asmc");
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn the_state_count_is_limited_by_default_and_by_max_states() {
    // 2^14 = 16384 states: past the default of 10000.
    let (code, stderr) = build_exit(&independent_steps(14, 0), &[]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("more than 10000 states"), "{stderr}");
    let (code, stderr) = build_exit(&independent_steps(6, 0), &["--max-states", "40"]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("more than 40 states"), "{stderr}");
    let (code, stderr) = build_exit(&independent_steps(6, 0), &["--max-states", "64"]);
    assert_eq!(code, Some(0), "64 states fit in 64: {stderr}");
}

#[test]
fn many_instances_lower_the_state_limit_before_memory_runs_out() {
    // 2^13 states of 2060 instances would hold 16.9 M poses; 16.8 M is the
    // cap.
    let (code, stderr) = build_exit(&independent_steps(13, 2048), &[]);
    assert_eq!(code, Some(1), "{stderr}");
    assert!(stderr.contains("part poses a build may hold"), "{stderr}");
}

#[test]
fn render_samples_are_limited_in_the_file_and_on_the_command_line() {
    let render = |samples: &str| {
        format!("assembly a {{\n  part p {{ shape sphere(r: 1) }}\n  start p\n  render {{ samples {samples} per state }}\n}}\n")
    };
    let fits = check_within(&at("fits.asm"), render("1000000").into());
    assert!(fits.codes().is_empty(), "{:?}", fits.codes());
    let beyond = check_within(&at("beyond.asm"), render("1000000000000").into());
    assert_error(&beyond, "asm::bad-render-setting");
    assert!(
        beyond.json.contains("at most 1000000 images"),
        "{}",
        beyond.json
    );
    let (code, stderr) = build_exit(&independent_steps(1, 0), &["--samples", "1000001"]);
    assert_eq!(code, Some(2), "{stderr}");
}

/// Numbers the parser takes but no assembly means: a length of 1e197 m
/// once passed `check` and panicked in the collision code, one of 1e305 m
/// wrote `null` poses and infinite STL coordinates, a subnormal size failed
/// the build with no code. Every length and angle is checked where it is
/// resolved, with its span.
#[test]
fn lengths_and_angles_out_of_range_are_diagnostics() {
    let part = |body: &str| format!("  part base {{\n    {body}\n  }}\n  start base\n");
    let step = "  part base {\n    shape box(1, 1, 1)\n    mount h: hole at (0, 0, 5) facing +z\n  }\n  \
                part peg {\n    shape box(1, 1, 1)\n    mount p: peg at (0, 0, 0) facing -z\n  }\n  \
                start base\n  step s { mount peg.p on base.h turned 1e300deg }\n";
    for (items, value) in [
        (part("shape box(1e200, 10, 10)"), "1e197 m"),
        (part("shape box(1e-320, 1, 1)"), "1e-323 m"),
        (
            part("shape box(1, 1, 1)\n    mount h: hole at (1e308, 0, 5) facing +z"),
            "1e305 m",
        ),
        (step.to_string(), "1e300 degrees"),
    ] {
        let text = format!("assembly a {{\n  units mm\n  connector peg fits hole\n{items}}}\n");
        let outcome = check_within(&at("range.asm"), text.into());
        assert_error(&outcome, "asm::number-out-of-range");
        assert!(outcome.json.contains(value), "{value}: {}", outcome.json);
    }
}

/// A label past column 65,535 once panicked the human renderer (miette
/// pads to the column with a format width): such a report names the place
/// in words instead of drawing the line.
#[test]
fn a_diagnostic_far_to_the_right_is_reported_without_its_line() {
    let text = format!(
        "assembly a {{\n  part b {{ shape box(1, 1, 1) }}  {}start c\n}}\n",
        " ".repeat(70_000)
    );
    let outcome = check_within(&at("wide.asm"), text.into_bytes());
    assert_error(&outcome, "asm::unknown-part");
    let loaded = asmc::project::load_text(
        &at("wide.asm"),
        format!(
            "assembly a {{\n  part b {{ shape box(1, 1, 1) }}  {}start c\n}}\n",
            "\t".repeat(20_000)
        ),
    );
    let shown = human_report(&loaded.sorted(), &loaded.sources, false);
    // The report wraps at 80 columns, where the wrap falls depends on how
    // long the checkout's path is: compare the words, not the layout.
    let words: Vec<&str> = shown.split_whitespace().filter(|w| *w != "│").collect();
    assert!(
        words
            .join(" ")
            .contains("wide.asm:2:20040; the line is too long to show)"),
        "{shown}"
    );
}

/// Parts that name one mesh file share its mesh: 16 parts of one 25 MB
/// mesh once loaded it 16 times (835 MB).
#[test]
fn parts_of_one_mesh_file_share_it() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::copy(
        common::root().join("examples/drawer/meshes/front.stl"),
        dir.path().join("front.stl"),
    )
    .unwrap();
    let path = dir.path().join("two.asm");
    let text = "assembly two {\n  units mm\n  part a { mesh \"front.stl\" }\n  part b { mesh \"front.stl\" }\n  start a\n}\n";
    let loaded = asmc::project::load_text(&path, text.to_string());
    let shown = loaded.render_plain();
    let Some(asmc::resolve::Checked::Assembly(model)) = loaded.checked else {
        panic!("{shown}");
    };
    let mesh = |i: usize| match &model.parts[i].geometry {
        asmc::model::Geometry::Mesh { mesh, .. } => mesh.clone(),
        other => panic!("not a mesh: {other:?}"),
    };
    assert!(std::sync::Arc::ptr_eq(&mesh(0), &mesh(1)));
}
