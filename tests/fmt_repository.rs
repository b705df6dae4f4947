//! Every `.asm` and `.rules` file of the repository is in the canonical
//! form: `format_source`, which `asmc fmt --check` compares each file
//! with, gives it back unchanged. The only files it cannot format are the
//! fixtures of diagnostics about text that does not parse (a syntax error,
//! nesting too deep) or is not UTF-8; they are listed by that reason, and
//! the parser must refuse them too.

mod common;

use asmc::fmt::{format_source, FormatError};
use asmc::source::FileId;

/// The folders that hold source files.
const FOLDERS: &[&str] = &["examples", "rules", "tests/fixtures", "fuzz/corpus"];

#[test]
fn every_source_file_that_parses_is_formatted() {
    let mut files = Vec::new();
    for dir in FOLDERS {
        files.extend(common::files(dir, &["asm", "rules"]));
    }
    files.sort();
    let mut formatted = Vec::new();
    let mut unformatted = Vec::new();
    let mut unparsed = Vec::new();
    for rel in files {
        let bytes = std::fs::read(common::root().join(&rel)).expect("readable source");
        let Ok(text) = String::from_utf8(bytes) else {
            unparsed.push(format!("{rel}: not UTF-8"));
            continue;
        };
        match format_source(&text) {
            Ok(out) if out == text => formatted.push(rel),
            Ok(_) => unformatted.push(format!("{rel}: would reformat")),
            Err(e @ (FormatError::Syntax(_) | FormatError::TooDeep { .. })) => {
                assert!(
                    asmc::syntax::parse_file(FileId(0), &text).is_err(),
                    "{rel}: the formatter refuses it ({e}), yet it parses"
                );
                // pest's report ends with what it expected.
                let reason = e.to_string();
                let last = reason.lines().last().unwrap_or_default();
                unparsed.push(format!("{rel}: {}", last.trim_start_matches([' ', '='])));
            }
            Err(e) => unformatted.push(format!("{rel}: {e}")),
        }
    }
    eprintln!(
        "left as they are, as they do not parse:\n{}",
        unparsed.join("\n")
    );
    assert!(
        unformatted.is_empty(),
        "not in the canonical form (run `asmc fmt FILE`):\n{}",
        unformatted.join("\n")
    );
    for must in [
        "examples/drawer/drawer.asm",
        "examples/toy_car/toy_car.asm",
        "rules/std.rules",
        "rules/extra.rules",
    ] {
        assert!(
            formatted.iter().any(|c| c == must),
            "{must} was not checked"
        );
    }
    assert!(
        formatted.len() >= 60,
        "only {} files formatted",
        formatted.len()
    );
}
