//! One fixture per diagnostic code, each rendered with the plain theme and
//! snapshotted: tests/fixtures/check for what `asmc check` reports,
//! tests/fixtures/generate for what generating the error states reports
//! (`asmc build`). Every code has a fixture.

mod common;

use asmc::diagnostics::codes;
use asmc::generate::BuildOptions;
use asmc::project::{self, Silent};
use asmc::resolve::LoadOptions;
use std::collections::BTreeSet;
use std::path::Path;

#[test]
fn every_check_fixture_renders_its_diagnostic() {
    let fixtures = common::files("tests/fixtures/check", &["asm", "rules"]);
    let mut seen: BTreeSet<String> = BTreeSet::new();
    for f in &fixtures {
        let (checked, diags, text) = common::check(f);
        assert!(!diags.items.is_empty(), "{f} produced no diagnostic");
        if diags.has_errors() {
            assert!(checked.is_none(), "{f} has errors but produced a model");
        }
        seen.extend(diags.items.iter().map(|d| d.code.0.to_string()));
        let name = std::path::Path::new(f)
            .file_name()
            .unwrap()
            .to_string_lossy()
            .replace('.', "_");
        insta::with_settings!({ snapshot_path => "snapshots/check", prepend_module_to_snapshot => false }, {
            insta::assert_snapshot!(name, text);
        });
    }
    for f in common::files("tests/fixtures/generate", &["asm"]) {
        let warnings = generation_warnings(&f);
        assert!(
            !warnings.is_empty(),
            "{f} produced no warning while generating"
        );
        seen.extend(warnings.iter().map(|d| d.code.0.to_string()));
        let loaded = project::load(Path::new(&f), &LoadOptions::default()).unwrap();
        let text = asmc::diagnostics::human_report(&warnings, &loaded.sources, false);
        let name = Path::new(&f)
            .file_name()
            .unwrap()
            .to_string_lossy()
            .replace('.', "_");
        insta::with_settings!({ snapshot_path => "snapshots/generate", prepend_module_to_snapshot => false }, {
            insta::assert_snapshot!(name, text);
        });
    }
    let missing: Vec<&str> = codes::ALL
        .iter()
        .map(|(c, _)| c.0)
        .filter(|c| !seen.contains(*c))
        .collect();
    assert!(missing.is_empty(), "codes without a fixture: {missing:?}");
}

/// What generating `rel`'s error states warns about.
fn generation_warnings(rel: &str) -> Vec<asmc::diagnostics::Diagnostic> {
    std::env::set_current_dir(common::root()).expect("cd to the crate root");
    let loaded = project::load(Path::new(rel), &LoadOptions::default()).expect("fixture readable");
    let assembly = loaded.into_assembly().expect("a generate fixture checks");
    let graph = project::generate(
        &assembly.model,
        &BuildOptions { max_states: 10_000 },
        &mut Silent,
    )
    .expect("a generate fixture generates");
    project::generation_warnings(&assembly.model, &graph)
}

#[test]
fn every_code_has_an_explanation_with_an_example() {
    for (code, text) in codes::ALL {
        assert!(text.starts_with(&format!("# {code}\n")), "{code}: heading");
        assert!(
            text.contains("## Example") && text.contains("## Fix"),
            "{code}: sections"
        );
    }
}

#[test]
fn every_code_in_use_is_registered() {
    // A code constant that no fixture produces would be caught above; here
    // the registry and docs/codes/ agree.
    let docs = common::files("docs/codes", &["md"]);
    assert_eq!(
        docs.len(),
        codes::ALL.len(),
        "docs/codes and the registry differ"
    );
}

/// Thousands of diagnostics: each is rendered from the file's line index
/// (once 4 s for 5,000), and past 200 a file's reports are counted in one
/// closing line instead of shown.
#[test]
fn many_diagnostics_are_capped_per_file_with_a_count() {
    let mut text =
        String::from("assembly many {\n  units mm\n  part base { shape box(10, 10, 10) }\n");
    for i in 0..1000 {
        text.push_str(&format!("  part p{i} {{ shape sphere(r: 1) }}\n"));
    }
    text.push_str("  start base\n}\n");
    let loaded = asmc::project::load_text(std::path::Path::new("many.asm"), text);
    let sorted = loaded.sorted();
    assert_eq!(sorted.len(), 1000, "one never-mounted warning a part");
    let shown = asmc::diagnostics::human_report(&sorted, &loaded.sources, false);
    assert_eq!(shown.matches("asm::never-mounted").count(), 200);
    assert!(shown.contains("`p199` is never mounted"));
    assert!(!shown.contains("`p200` is never mounted"));
    assert!(
        shown.ends_with("… and 800 more diagnostics in many.asm (the first 200 are shown; --format json lists all)\n"),
        "{}",
        &shown[shown.len().saturating_sub(300)..]
    );
    let json = asmc::diagnostics::json_report(&sorted, &loaded.sources);
    assert_eq!(json.matches("asm::never-mounted").count(), 1000);
}

/// The codes `asmc check` reports for `rel` with `text` put before its
/// closing brace.
fn codes_with(rel: &str, text: &str) -> Vec<String> {
    let source = std::fs::read_to_string(common::root().join(rel)).expect("fixture readable");
    let end = source.rfind('}').expect("an assembly");
    let edited = format!("{}{text}\n}}\n", &source[..end]);
    let loaded = project::load_text(Path::new(rel), edited);
    loaded
        .sorted()
        .iter()
        .map(|d| d.code.0.to_string())
        .collect()
}

#[test]
fn check_settings_silence_and_trigger_the_geometry_lints() {
    let off = "tests/fixtures/check/mount_off_surface.asm";
    let size = "tests/fixtures/check/implausible_size.asm";
    let cases = [
        // The pilot holes are 6 mm inside the board; the tolerance is
        // 3.2 mm (1% of its diagonal).
        (off, "", "mount-off-surface", 2),
        (off, "check { surface 7mm }", "mount-off-surface", 0),
        (
            off,
            "check { surface 0.5mm or 10% }",
            "mount-off-surface",
            0,
        ),
        // The pegs' holes are on the face: a tighter tolerance flags no more.
        (off, "check { surface 1mm or 0% }", "mount-off-surface", 2),
        (size, "", "implausible-size", 1),
        (size, "check { sizes 1mm to 1000m }", "implausible-size", 0),
        // The 60 cm board is too large for parts of at most 50 cm.
        (size, "check { sizes 1mm to 50cm }", "implausible-size", 2),
    ];
    for (rel, setting, code, expected) in cases {
        let codes = codes_with(rel, setting);
        let warned = codes.iter().filter(|c| *c == code).count();
        assert_eq!(warned, expected, "{rel} with {setting:?}: {codes:?}");
    }
}

#[test]
fn interpenetration_setting_silences_parts_interpenetrate() {
    let rel = "tests/fixtures/generate/screws_inside.asm";
    let interpenetrating = |extra: &str| {
        std::env::set_current_dir(common::root()).expect("cd to the crate root");
        let source = std::fs::read_to_string(rel).expect("fixture readable");
        let text = source.replace("  start panel", &format!("  start panel\n  {extra}"));
        let assembly = project::load_text(Path::new(rel), text)
            .into_assembly()
            .expect("the fixture checks");
        let graph = project::generate(&assembly.model, &BuildOptions::default(), &mut Silent)
            .expect("the fixture generates");
        project::generation_warnings(&assembly.model, &graph)
            .iter()
            .filter(|d| d.code == codes::PARTS_INTERPENETRATE)
            .count()
    };
    // The screws sit 6 to 9 mm inside the panel.
    assert_eq!(interpenetrating(""), 2);
    assert_eq!(interpenetrating("check { interpenetration 5mm }"), 2);
    assert_eq!(interpenetrating("check { interpenetration 10mm }"), 0);
}

/// A connector is reported as reversed only when no step uses it as
/// written: here one step puts a cap's hole on the peg, as declared, and
/// only the other step's mating is wrong.
#[test]
fn a_connector_used_as_written_by_one_step_is_not_reversed() {
    let text = |cap_step: &str| {
        format!(
            "assembly a {{
  connector hole fits peg
  part board {{ shape box(200, 20, 100)  mount h1: hole at (-80, 10, 0) facing +y }}
  part peg {{
    shape cylinder(r: 4, h: 30)
    mount foot: peg at (0, 0, -15) facing -z
    mount top: peg at (0, 0, 15) facing +z
  }}
  part cap {{ shape box(20, 20, 20)  mount c: hole at (0, 0, -10) facing -z }}
  start board
  step insert {{ mount peg.foot on board.h1 }}
  {cap_step}
}}\n"
        )
    };
    let codes_of = |text: String| -> Vec<String> {
        project::load_text(Path::new("a.asm"), text)
            .sorted()
            .iter()
            .map(|d| d.code.0.to_string())
            .collect()
    };
    let with_cap = codes_of(text("step cap { mount cap.c on peg.top }"));
    assert_eq!(with_cap, ["kinds-do-not-fit"]);
    let without = codes_of(text(""));
    assert_eq!(
        without,
        ["connector-reversed", "never-mounted", "kinds-do-not-fit"]
    );
}
