//! The language fixtures (tests/fixtures/language), the shipped packs and the bundled examples all
//! check clean: no error and no warning.

mod common;

fn assert_clean(rel: &str) {
    let (checked, diags, text) = common::check(rel);
    assert!(diags.items.is_empty(), "{rel} is not clean:\n{text}");
    assert!(checked.is_some(), "{rel} gave no model");
}

#[test]
fn language_examples_check_clean() {
    let files = common::files("tests/fixtures/language", &["asm", "rules"]);
    assert!(
        files.len() >= 5,
        "the language fixtures are missing: {files:?}"
    );
    for f in files {
        assert_clean(&f);
    }
}

#[test]
fn rule_packs_check_clean() {
    for f in common::files("rules", &["rules"]) {
        assert_clean(&f);
    }
}

#[test]
fn bundled_examples_check_clean() {
    let files = common::files("examples", &["asm"]);
    assert!(files.len() >= 2, "examples missing: {files:?}");
    for f in files {
        assert_clean(&f);
    }
}

#[test]
fn std_pack_has_the_five_rules_of_the_method() {
    let (checked, _, text) = common::check("rules/std.rules");
    let Some(asmc::resolve::Checked::Pack { name, rules }) = checked else {
        panic!("std.rules is not a clean pack:\n{text}");
    };
    assert_eq!(name, "std");
    let names: Vec<&str> = rules.iter().map(|r| r.name.as_str()).collect();
    assert_eq!(
        names,
        [
            "wrong_location",
            "wrong_orientation",
            "omission",
            "similar_part",
            "symmetric_location"
        ]
    );
}

#[test]
fn drawer_model_is_resolved_in_metres() {
    let (checked, _, text) = common::check("tests/fixtures/language/drawer.asm");
    let Some(asmc::resolve::Checked::Assembly(model)) = checked else {
        panic!("drawer does not resolve:\n{text}");
    };
    let names: Vec<&str> = model.instances.iter().map(|i| i.name.as_str()).collect();
    assert_eq!(
        names,
        ["back", "side[0]", "side[1]", "screw[0]", "screw[1]"]
    );
    let side = &model.parts[1];
    assert_eq!(side.type_name, "panel");
    let p1 = &side.mounts[0];
    assert!((p1.origin.y - -0.125).abs() < 1e-12 && (p1.origin.z - -0.025).abs() < 1e-12);
    assert_eq!(p1.facing, nalgebra::Vector3::new(0.0, -1.0, 0.0));
    // screw_left comes after left; right after the step before it (left).
    let after: Vec<Vec<usize>> = model.steps.iter().map(|s| s.after.clone()).collect();
    assert_eq!(after, [vec![], vec![0], vec![0], vec![1]]);
    // No errors block: all five std rules run.
    assert_eq!(model.rules.len(), 5);
    assert!(model.fits("tip", "hole") && !model.fits("hole", "tip"));
}

#[test]
fn errors_block_selects_and_tunes_rules() {
    let (checked, _, text) = common::check("tests/fixtures/language/errors_block.asm");
    let Some(asmc::resolve::Checked::Assembly(model)) = checked else {
        panic!("errors_block does not resolve:\n{text}");
    };
    let wl = model
        .rules
        .iter()
        .find(|r| r.name == "wrong_location")
        .expect("selected");
    assert_eq!(wl.params["radius"], asmc::model::ParamValue::Fraction(0.15));
    assert_eq!(model.rules.len(), 5);
}

#[test]
fn new_actions_check_their_operands_where_they_are_written() {
    let text = "rule s { swap part with expected }\n\
                rule a { add part on part }\n\
                rule f { for x in placed where fits(x, expected)  add x on expected }\n";
    let loaded = asmc::project::load_text(std::path::Path::new("t.rules"), text.to_string());
    let found: Vec<(String, &str, String)> = loaded
        .diagnostics
        .items
        .iter()
        .map(|d| {
            let span = d.primary.span;
            (
                d.code.to_string(),
                &text[span.start..span.end],
                d.message.clone(),
            )
        })
        .collect();
    assert_eq!(
        found,
        [
            (
                "asm::type-mismatch".into(),
                "expected",
                "expected a part, found a mount".into()
            ),
            (
                "asm::type-mismatch".into(),
                "part",
                "expected a mount, found a part".into()
            ),
        ],
        "{}",
        loaded.render_plain()
    );
}

/// (code, the text its primary span covers) of each diagnostic of a rule
/// pack whose one rule has `body` between its braces.
fn rule_diagnostics(body: &str) -> Vec<(String, String)> {
    let text = format!("rule r {{\n{body}\n}}\n");
    let loaded = asmc::project::load_text(std::path::Path::new("pack.rules"), text);
    loaded
        .sorted()
        .iter()
        .map(|d| {
            (
                d.code.0.to_string(),
                loaded.sources.text(d.primary.span).to_string(),
            )
        })
        .collect()
}

fn one(code: &str, at: &str) -> Vec<(String, String)> {
    vec![(code.to_string(), at.to_string())]
}

#[test]
fn named_arguments_are_checked_by_name_place_and_type() {
    let similar = |args: &str| {
        rule_diagnostics(&format!(
            "  param size = 10%\n  for other in spares where similar({args})\n  place other on expected"
        ))
    };
    assert_eq!(similar("other, part, size: size"), vec![]);
    assert_eq!(similar("other, part, size: size, surface: 4mm"), vec![]);
    assert_eq!(
        similar("other, part, size: size, size: 5%"),
        one("duplicate-setting", "size")
    );
    assert_eq!(
        similar("other, size: size, part"),
        one("wrong-arity", "part")
    );
    assert_eq!(
        similar("other, part, size: 90deg"),
        one("type-mismatch", "90deg")
    );
    assert_eq!(
        similar("other, part, tolerance: size"),
        one("unknown-argument", "tolerance")
    );
    assert_eq!(
        rule_diagnostics("  for site in sites where free(site, near: 5mm)\n  place part on site"),
        one("unknown-argument", "near")
    );
}

#[test]
fn a_parameter_nothing_reads_is_a_warning_and_a_message_reads_it() {
    let unused = rule_diagnostics(
        "  param tolerance = 5%\n  for site in mirrored(expected)\n  place part on site",
    );
    assert_eq!(unused, one("unused-param", "tolerance"));
    let passed = rule_diagnostics(
        "  param tolerance = 5%\n  for site in mirrored(expected, tolerance: tolerance)\n  place part on site",
    );
    assert_eq!(passed, vec![]);
    let in_message =
        rule_diagnostics("  param note = \"loose\"\n  message \"{part} is {note}\"\n  omit");
    assert_eq!(in_message, vec![]);
    // A `for` variable of the same name hides the parameter.
    let hidden = rule_diagnostics(
        "  param angle = 90deg\n  for angle in [180deg]\n  place part on expected turned angle",
    );
    assert_eq!(hidden, one("unused-param", "angle"));
}

#[test]
fn ranges_and_turns_are_typed_and_constant_ranges_checked() {
    let turn = |source: &str| {
        rule_diagnostics(&format!(
            "  for angle in {source}\n  place part on expected turned angle about -y"
        ))
    };
    assert_eq!(turn("range(45deg, 360deg, 45deg)"), vec![]);
    assert_eq!(
        turn("range(0deg, 90deg, -15deg)"),
        one("bad-range", "-15deg")
    );
    assert_eq!(
        turn("range(0deg, 360deg, 0.5deg)"),
        one("bad-range", "range(0deg, 360deg, 0.5deg)")
    );
    assert_eq!(
        turn("range(0deg, 360mm, 45deg)"),
        one("type-mismatch", "360mm")
    );
    // Lengths make a list of lengths, which `turned` does not take.
    assert_eq!(
        turn("range(0mm, 30mm, 10mm)"),
        one("type-mismatch", "angle")
    );
    assert_eq!(
        rule_diagnostics("  for x in range(part, part, part)\n  omit"),
        one("type-mismatch", "part")
    );
    assert_eq!(
        rule_diagnostics("  place part on expected turned 5mm about +x"),
        one("type-mismatch", "5mm")
    );
}
