//! Every `.asm` and `.rules` file of the repository is in the canonical
//! form (what `asmc fmt --check` tests). Fixtures that exist for their
//! diagnostics are left out: a file that `asmc check` does not pass
//! cleanly (an error or a warning) is pinned by a snapshot that quotes its
//! lines, spacing included, so it keeps the layout its diagnostic shows.

mod common;

use asmc::fmt::format_source;
use asmc::project;
use asmc::resolve::LoadOptions;
use std::path::Path;

/// The folders that hold source files.
const FOLDERS: &[&str] = &["examples", "rules", "tests/fixtures", "fuzz/corpus"];

/// `asmc check` passes with no diagnostic at all.
fn checks_cleanly(rel: &str) -> bool {
    std::env::set_current_dir(common::root()).expect("cd to the crate root");
    match project::load(Path::new(rel), &LoadOptions::default()) {
        Ok(loaded) => loaded.checked.is_some() && loaded.diagnostics.items.is_empty(),
        Err(_) => false,
    }
}

#[test]
fn every_clean_source_file_is_formatted() {
    let mut files = Vec::new();
    for dir in FOLDERS {
        files.extend(common::files(dir, &["asm", "rules"]));
    }
    files.sort();
    let mut checked = Vec::new();
    let mut unformatted = Vec::new();
    for rel in files {
        if !checks_cleanly(&rel) {
            continue;
        }
        let text = std::fs::read_to_string(common::root().join(&rel)).expect("UTF-8 source");
        match format_source(&text) {
            Ok(formatted) if formatted == text => {}
            Ok(_) => unformatted.push(format!("{rel}: would reformat")),
            Err(e) => unformatted.push(format!("{rel}: {e}")),
        }
        checked.push(rel);
    }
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
        assert!(checked.iter().any(|c| c == must), "{must} was not checked");
    }
    assert!(checked.len() >= 12, "only {} files checked", checked.len());
}
