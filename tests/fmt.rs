//! `asmc fmt`: the canonical style, comment placement, and the properties a
//! formatter must have (idempotent, every comment kept, the parse tree
//! unchanged, no panic on any input).

use asmc::fmt::{format_source, FormatError};
use asmc::syntax::parser::{AsmParser, Rule};
use pest::iterators::Pair;
use pest::Parser;
use proptest::prelude::*;

// ---- the language fixtures (tests/fixtures/language) ---------------------------------------

const DRAWER: &str = r#"use std

assembly drawer {
  title "IKEA drawer, simplified"
  units mm

  // compatibility: a mount of kind `tip` can go into a mount of kind `hole`
  connector tip fits hole
  connector peg fits hole

  part back {
    shape box(300, 12, 100)            // or: mesh "meshes/back.stl" (STL, OBJ, PLY)
    mount l1: hole at (-144, 6, -25) facing +y
    mount l2: hole at (-144, 6,  25) facing +y
    mount r1: hole at ( 144, 6, -25) facing +y
    mount r2: hole at ( 144, 6,  25) facing +y
  }

  part side[2] {                       // two identical instances: side[0], side[1]
    shape box(12, 250, 100)
    type panel                         // parts of one type are interchangeable
    mount p1: peg  at (0, -125, -25) facing -y
    mount p2: peg  at (0, -125,  25) facing -y
    mount s1: hole at (6, 0, 0) facing +x
  }

  part screw[2] {
    shape cylinder(r: 2, h: 20)
    mount tip: tip at (0, 0, -10) facing -z
  }

  start back                           // the first state holds `back` at the origin

  step left  "Attach the left side"  { mount side[0].p1 on back.l1  occupies back.l2 }
  step right "Attach the right side" { mount side[1].p1 on back.r1  occupies back.r2 }
  step screw_left  after left  { mount screw[0].tip on side[0].s1 }
  step screw_right after right { mount screw[1].tip on side[1].s1 }
}
"#;

const DRAWER_FORMATTED: &str = r#"use std

assembly drawer {
  title "IKEA drawer, simplified"
  units mm

  // compatibility: a mount of kind `tip` can go into a mount of kind `hole`
  connector tip fits hole
  connector peg fits hole

  part back {
    shape box(300, 12, 100) // or: mesh "meshes/back.stl" (STL, OBJ, PLY)
    mount l1: hole at (-144, 6, -25) facing +y
    mount l2: hole at (-144, 6,  25) facing +y
    mount r1: hole at ( 144, 6, -25) facing +y
    mount r2: hole at ( 144, 6,  25) facing +y
  }

  part side[2] { // two identical instances: side[0], side[1]
    shape box(12, 250, 100)
    type panel // parts of one type are interchangeable
    mount p1: peg  at (0, -125, -25) facing -y
    mount p2: peg  at (0, -125,  25) facing -y
    mount s1: hole at (6,    0,   0) facing +x
  }

  part screw[2] {
    shape cylinder(r: 2, h: 20)
    mount tip: tip at (0, 0, -10) facing -z
  }

  start back // the first state holds `back` at the origin

  step left  "Attach the left side"  { mount side[0].p1 on back.l1 occupies back.l2 }
  step right "Attach the right side" { mount side[1].p1 on back.r1 occupies back.r2 }
  step screw_left  after left  { mount screw[0].tip on side[0].s1 }
  step screw_right after right { mount screw[1].tip on side[1].s1 }
}
"#;

const STD_RULES: &str = r#"rule wrong_location {
  category execution
  param radius = 20%
  message "{part} mounted on {site} instead of {expected}"
  repair  "take {part} off {site} and mount it on {expected}"
  for site in sites where site != expected and free(site)
      and compatible(own, site) and distance(site, expected) <= radius
  place part on site
}

rule wrong_orientation {
  category execution
  param angles = [180deg]
  message "{part} mounted on {expected} turned by {angle}"
  repair  "turn {part} back by {angle}"
  for angle in angles
  place part on expected turned angle
}

rule omission {
  category omission
  message "{part} was skipped"
  repair  "take {next.part} off and mount {part} first"
  omit
}

rule similar_part {
  category confusion
  param size = 30%          // largest bounding-box side may differ this much
  param surface = 5%        // mean bidirectional surface distance after
                            // alignment / bounding-box diagonal of the larger part
  message "{other} mounted instead of {part}"
  repair  "replace {other} with {part}"
  for other in spares where similar(other, part)
  place other on expected
}

rule symmetric_location {
  category confusion
  param tolerance = 2%
  message "{part} mounted on the mirrored mount {site}"
  repair  "move {part} from {site} to {expected}"
  for site in mirrored(expected) where free(site) and compatible(own, site)
  place part on site
}
"#;

const STD_RULES_FORMATTED: &str = r#"rule wrong_location {
  category execution
  param radius = 20%
  message "{part} mounted on {site} instead of {expected}"
  repair  "take {part} off {site} and mount it on {expected}"
  for site in sites where site != expected and free(site)
      and compatible(own, site) and distance(site, expected) <= radius
  place part on site
}

rule wrong_orientation {
  category execution
  param angles = [180deg]
  message "{part} mounted on {expected} turned by {angle}"
  repair  "turn {part} back by {angle}"
  for angle in angles
  place part on expected turned angle
}

rule omission {
  category omission
  message "{part} was skipped"
  repair  "take {next.part} off and mount {part} first"
  omit
}

rule similar_part {
  category confusion
  param size = 30%   // largest bounding-box side may differ this much
  param surface = 5% // mean bidirectional surface distance after
                     // alignment / bounding-box diagonal of the larger part
  message "{other} mounted instead of {part}"
  repair  "replace {other} with {part}"
  for other in spares where similar(other, part)
  place other on expected
}

rule symmetric_location {
  category confusion
  param tolerance = 2%
  message "{part} mounted on the mirrored mount {site}"
  repair  "move {part} from {site} to {expected}"
  for site in mirrored(expected) where free(site) and compatible(own, site)
  place part on site
}
"#;

const QUARTER_TURN: &str = "rule quarter_turn { category execution  for angle in [90deg, 270deg]\nplace part on expected turned angle }\n";

const QUARTER_TURN_FORMATTED: &str = "rule quarter_turn {
  category execution
  for angle in [90deg, 270deg]
  place part on expected turned angle
}
";

/// The `errors` example of §4, in the assembly it belongs in.
const ERRORS: &str = r#"assembly a {
errors {
  use std.wrong_location with radius = 15%
  use std.wrong_orientation, std.omission
  use std.similar_part, std.symmetric_location
}
}
"#;

/// The `render` example of §5, in an assembly.
const RENDER: &str = r#"assembly a {
render {
  camera hololens2_pv                 // or: camera { fx 1000 fy 1000 cx 640 cy 360 size 1280 x 720 }
  image 512 x 512
  samples 1500 per state
  split 70% train, 10% val, 20% test
  backgrounds "backgrounds/"
  min_visible 400 px                  // drop frames where the newest part shows fewer pixels
  seed 7
}
}
"#;

const RENDER_FORMATTED: &str = r#"assembly a {
  render {
    camera hololens2_pv // or: camera { fx 1000 fy 1000 cx 640 cy 360 size 1280 x 720 }
    image 512 x 512
    samples 1500 per state
    split 70% train, 10% val, 20% test
    backgrounds "backgrounds/"
    min_visible 400 px  // drop frames where the newest part shows fewer pixels
    seed 7
  }
}
"#;

/// The rest of the grammar sketch: partitions, symmetry planes, meshes,
/// spheres, `start ... at ... rotated`, `turned`, labels, camera blocks,
/// and rule forms the standard pack does not use.
const OTHER_FORMS: &str = r#"use "packs/extra.rules"
use std
assembly toy { units cm
  symmetry plane x = 0
  part base { mesh "meshes/base.stl" type body
    mount a: hole at (0, 0, 1.5e3 mm) facing (0, 0, 1) roll 90 deg
    mount b: hole at (1, 0, 0) facing +x mount c: hole at (2, 0, 0) facing +x }
  part wheel[4] { shape sphere(r: 2) mount m: peg at (0,0,0) facing -z }
  partition axle { wheel[0] , wheel[1] }
  start base at ( 0 , 0 , 0 ) rotated 90deg about +z
  step s1 "Wheels \"front\" {{n}}" { mount wheel[0].m on base.a turned 180deg occupies base.b, base.c
    label 3 }
  step s2 after s1 {mount wheel[1].m on base.b}
  step s3 { }
  render { camera { fx 1000 fy 1000 cx 640 cy 360 size 1280 x 720 } seed 1 }
}
"#;

const OTHER_FORMS_FORMATTED: &str = r#"use "packs/extra.rules"
use std

assembly toy {
  units cm
  symmetry plane x = 0

  part base {
    mesh "meshes/base.stl"
    type body
    mount a: hole at (0, 0, 1.5e3mm) facing (0, 0, 1) roll 90deg
    mount b: hole at (1, 0,       0) facing +x
    mount c: hole at (2, 0,       0) facing +x
  }

  part wheel[4] {
    shape sphere(r: 2)
    mount m: peg at (0, 0, 0) facing -z
  }

  partition axle { wheel[0], wheel[1] }
  start base at (0, 0, 0) rotated 90deg about +z

  step s1 "Wheels \"front\" {{n}}" {
    mount wheel[0].m on base.a turned 180deg occupies base.b, base.c
    label 3
  }
  step s2 after s1 { mount wheel[1].m on base.b }
  step s3 {}

  render {
    camera { fx 1000 fy 1000 cx 640 cy 360 size 1280 x 720 }
    seed 1
  }
}
"#;

const RULE_FORMS: &str = r#"use std
rule fancy {
  category execution
  param angles = [ 90deg , -90 deg ]
  param none = [ ]
  param name = "x \"y\" {{z}}"
  param who = part
  allow   overlap
  for a in angles for s in sites where not (free(s) or s==expected) and distance(s,expected)>1.5e3mm
  place part on s turned a flipped about +x
}
rule listed { for x in [ ] where f( ) place part on expected }
rule named { for s in mirrored( expected ,tolerance:5% ) for a in range(45deg,360deg , 45deg) place part on s turned a about -x }
"#;

const RULE_FORMS_FORMATTED: &str = r#"use std

rule fancy {
  category execution
  param angles = [90deg, -90deg]
  param none = []
  param name = "x \"y\" {{z}}"
  param who = part
  allow overlap
  for a in angles
  for s in sites where not (free(s) or s == expected) and distance(s, expected) > 1.5e3mm
  place part on s turned a flipped about +x
}

rule listed {
  for x in [] where f()
  place part on expected
}

rule named {
  for s in mirrored(expected, tolerance: 5%)
  for a in range(45deg, 360deg, 45deg)
  place part on s turned a about -x
}
"#;

const ACTION_FORMS: &str = r#"rule s { for o in placed where o.type!=part.type swap part  with o }
rule a { for t in twins for s in sites where fits( t,s ) add t on s }
rule two { omit   2 }
rule until { omit until   fasten }
rule e {
  early
}
"#;

const ACTION_FORMS_FORMATTED: &str = r#"rule s {
  for o in placed where o.type != part.type
  swap part with o
}

rule a {
  for t in twins
  for s in sites where fits(t, s)
  add t on s
}

rule two {
  omit 2
}

rule until {
  omit until fasten
}

rule e {
  early
}
"#;

/// Every example, with its expected canonical form where the test pins it.
const EXAMPLES: &[(&str, &str)] = &[
    (DRAWER, DRAWER_FORMATTED),
    (STD_RULES, STD_RULES_FORMATTED),
    (QUARTER_TURN, QUARTER_TURN_FORMATTED),
    (RENDER, RENDER_FORMATTED),
    (OTHER_FORMS, OTHER_FORMS_FORMATTED),
    (RULE_FORMS, RULE_FORMS_FORMATTED),
    (ACTION_FORMS, ACTION_FORMS_FORMATTED),
];

fn all_examples() -> Vec<&'static str> {
    let mut all: Vec<&str> = EXAMPLES.iter().map(|(src, _)| *src).collect();
    all.push(ERRORS);
    all
}

// ---- oracles, written independently of the formatter -------------------

fn fmt(text: &str) -> String {
    match format_source(text) {
        Ok(out) => out,
        Err(e) => panic!("format failed: {e}\n--- input ---\n{text}"),
    }
}

/// The parse tree as text: every rule with its children, every leaf with
/// its text. Equal trees mean the same tokens in the same structure.
fn syntax_tree(text: &str) -> String {
    let pairs = match AsmParser::parse(Rule::file, text) {
        Ok(p) => p,
        Err(e) => panic!("does not parse: {e}\n{text}"),
    };
    let mut out = String::new();
    for pair in pairs {
        write_tree(pair, &mut out);
    }
    out
}

fn write_tree(pair: Pair<'_, Rule>, out: &mut String) {
    let kind = pair.as_rule();
    let children: Vec<Pair<'_, Rule>> = pair.clone().into_inner().collect();
    if kind == Rule::string || children.is_empty() && !is_bracket_rule(kind) {
        out.push_str(&format!("{kind:?}={:?} ", pair.as_str()));
    } else {
        out.push_str(&format!("{kind:?}( "));
        for child in children {
            write_tree(child, out);
        }
        out.push_str(") ");
    }
}

/// Rules whose text is brackets around their children (possibly none).
fn is_bracket_rule(kind: Rule) -> bool {
    matches!(kind, Rule::value_list | Rule::list | Rule::camera_block)
}

/// Byte ranges of the comments of `text`, found by a scan that knows only
/// that strings are the one other place a `//` or `/*` can appear.
fn comment_ranges(text: &str) -> Vec<(usize, usize)> {
    let b = text.as_bytes();
    let mut out = Vec::new();
    let mut i = 0;
    while i < b.len() {
        if b[i] == b'"' {
            i += 1;
            while i < b.len() && b[i] != b'"' && b[i] != b'\n' {
                i += if b[i] == b'\\' { 2 } else { 1 };
            }
            i += 1;
        } else if b[i..].starts_with(b"//") {
            let end = b[i..]
                .iter()
                .position(|&c| c == b'\n')
                .map_or(b.len(), |k| i + k);
            out.push((i, end));
            i = end;
        } else if b[i..].starts_with(b"/*") {
            let end = b[i + 2..]
                .windows(2)
                .position(|w| w == b"*/")
                .map_or(b.len(), |k| i + 2 + k + 2);
            out.push((i, end));
            i = end;
        } else {
            i += 1;
        }
    }
    out
}

/// The comments of `text` as the formatter may print them (line comments
/// without trailing blanks, block comments with LF line ends), sorted.
fn comments(text: &str) -> Vec<String> {
    let mut all: Vec<String> = comment_ranges(text)
        .into_iter()
        .map(|(s, e)| {
            let c = &text[s..e];
            if c.starts_with("//") {
                c.trim_end().to_string()
            } else {
                c.replace("\r\n", "\n")
            }
        })
        .collect();
    all.sort();
    all
}

/// What every formatting must satisfy; returns the formatted text.
fn check_properties(text: &str) -> String {
    let once = fmt(text);
    let twice = fmt(&once);
    assert_eq!(once, twice, "not idempotent\n--- input ---\n{text}");
    assert_eq!(comments(text), comments(&once), "comments changed\n{text}");
    assert_eq!(
        syntax_tree(text),
        syntax_tree(&once),
        "tree changed\n{text}"
    );
    once
}

// ---- the examples ------------------------------------------------------

#[test]
fn examples_format_to_their_canonical_form() {
    for (src, expected) in EXAMPLES {
        assert_eq!(fmt(src), *expected, "--- input ---\n{src}");
    }
}

#[test]
fn canonical_forms_are_fixed_points() {
    for (_, expected) in EXAMPLES {
        assert_eq!(fmt(expected), *expected);
    }
}

#[test]
fn examples_keep_comments_and_tokens_and_are_idempotent() {
    for src in all_examples() {
        check_properties(src);
    }
}

/// The `.asm` and `.rules` files under `dir`, recursively, sorted.
fn source_files(dir: &std::path::Path, out: &mut Vec<std::path::PathBuf>) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    let mut paths: Vec<_> = entries.filter_map(|e| e.ok().map(|e| e.path())).collect();
    paths.sort();
    for path in paths {
        if path.is_dir() {
            source_files(&path, out);
        } else if path.extension().is_some_and(|x| x == "asm" || x == "rules") {
            out.push(path);
        }
    }
}

#[test]
fn project_files_keep_comments_and_tokens_and_are_idempotent() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR"));
    let mut files = Vec::new();
    for dir in ["tests", "rules", "examples"] {
        source_files(&root.join(dir), &mut files);
    }
    let mut formatted = 0;
    for path in &files {
        let Ok(text) = std::fs::read_to_string(path) else {
            continue; // a fixture for the not-UTF-8 diagnostic
        };
        // Fixtures of syntax and nesting diagnostics fail cleanly.
        match format_source(&text) {
            Ok(_) => {
                check_properties(&text);
                formatted += 1;
            }
            Err(FormatError::Syntax(_) | FormatError::TooDeep { .. }) => {}
            Err(e) => panic!("{}: {e}", path.display()),
        }
    }
    assert!(formatted >= 8, "only {formatted} project files found");
}

#[test]
fn errors_block_formats() {
    let out = check_properties(ERRORS);
    assert_eq!(
        out,
        "assembly a {\n  errors {\n    use std.wrong_location with radius = 15%\n    \
         use std.wrong_orientation, std.omission\n    \
         use std.similar_part, std.symmetric_location\n  }\n}\n"
    );
}

#[test]
fn threshold_settings_format_one_a_line() {
    let out = check_properties(
        "assembly a { errors { use std.omission indistinguishable 0.5 % collision 2mm } \
         check { surface 0.5 mm or 1%  sizes 1mm to 10 m interpenetration 1 } }",
    );
    assert_eq!(
        out,
        "assembly a {\n  errors {\n    use std.omission\n    indistinguishable 0.5%\n    \
         collision 2mm\n  }\n\n  check {\n    surface 0.5mm or 1%\n    sizes 1mm to 10m\n    \
         interpenetration 1\n  }\n}\n"
    );
}

#[test]
fn crlf_input_gives_lf_output() {
    let src = DRAWER.replace('\n', "\r\n");
    assert_eq!(fmt(&src), DRAWER_FORMATTED);
    let block = "rule r { /* a\r\n b */ omit }\r\n";
    assert_eq!(fmt(block), "rule r {\n  /* a\n b */\n  omit\n}\n");
}

// ---- layout ------------------------------------------------------------

#[test]
fn empty_and_comment_only_files() {
    assert_eq!(fmt(""), "");
    assert_eq!(fmt(" \n\n\t"), "");
    assert_eq!(fmt("\u{FEFF}use std"), "use std\n");
    assert_eq!(fmt("// a\n\n\n// b\n"), "// a\n\n// b\n");
    assert_eq!(fmt("\n\n/* x */ // y\n"), "/* x */\n// y\n");
}

#[test]
fn blank_lines_collapse_and_never_open_a_block() {
    let src = "assembly a {\n\n\n  units mm\n\n\n\n  title \"t\"\n  connector a fits b\n\n}\n";
    assert_eq!(
        fmt(src),
        "assembly a {\n  units mm\n\n  title \"t\"\n  connector a fits b\n}\n"
    );
}

#[test]
fn multi_line_items_are_set_apart() {
    let src = "assembly a { units mm part p {\n type t } part q { type t\n } start p step s { mount q.a on p.b } }";
    assert_eq!(
        fmt(src),
        "assembly a {\n  units mm\n\n  part p {\n    type t\n  }\n\n  part q {\n    type t\n  }\n\n  \
         start p\n  step s { mount q.a on p.b }\n}\n"
    );
}

#[test]
fn use_lines_are_followed_by_a_blank_line() {
    assert_eq!(
        fmt("use std use \"a.rules\" rule r { omit }"),
        "use std\nuse \"a.rules\"\n\nrule r {\n  omit\n}\n"
    );
}

#[test]
fn one_line_steps_stay_only_when_simple() {
    // One mating, on one line: kept.
    assert_eq!(
        fmt("assembly a {\n step s \"T\" after a, b {mount p.m on q.n}\n}"),
        "assembly a {\n  step s \"T\" after a, b { mount p.m on q.n }\n}\n"
    );
    // Written over several lines: a block.
    assert_eq!(
        fmt("assembly a {\n step s {\n mount p.m on q.n }\n}"),
        "assembly a {\n  step s {\n    mount p.m on q.n\n  }\n}\n"
    );
    // Two matings (a partition): a block.
    assert_eq!(
        fmt("assembly a { step s { mount p.m on q.n mount r.m on p.k } }"),
        "assembly a {\n  step s {\n    mount p.m on q.n\n    mount r.m on p.k\n  }\n}\n"
    );
    // A label is not a mating.
    assert_eq!(
        fmt("assembly a { step s { label \"x\" } }"),
        "assembly a {\n  step s {\n    label \"x\"\n  }\n}\n"
    );
    // A comment inside: a block, the comment kept inside.
    assert_eq!(
        fmt("assembly a { step s { mount p.m on q.n /* why */ } }"),
        "assembly a {\n  step s {\n    mount p.m on q.n\n    /* why */\n  }\n}\n"
    );
}

#[test]
fn quantities_and_strings_are_kept_as_written() {
    let src = r#"assembly a { part p { shape box(1.5e3 mm, -0.25 cm, 2E-3m) mount x: k at (1 mm, 2, 3) facing +z roll 1 rad } render { split 70 % train min_visible 40 px } title "tab\t \\ \" {{x}}" }"#;
    let out = check_properties(src);
    assert!(out.contains("shape box(1.5e3mm, -0.25cm, 2E-3m)"), "{out}");
    assert!(out.contains("at (1mm, 2, 3) facing +z roll 1rad"), "{out}");
    assert!(out.contains("split 70% train"), "{out}");
    assert!(out.contains("min_visible 40 px"), "{out}");
    assert!(out.contains(r#"title "tab\t \\ \" {{x}}""#), "{out}");
}

#[test]
fn operators_calls_and_parentheses() {
    let src = "rule r { for s in f(g(a),[1,2]) where not(a<=b)and((c))or d>=-1 place part on s }";
    assert_eq!(
        fmt(src),
        "rule r {\n  for s in f(g(a), [1, 2]) where not (a <= b) and ((c)) or d >= -1\n  place part on s\n}\n"
    );
}

// ---- comments ----------------------------------------------------------

#[test]
fn trailing_line_comments_stay_on_their_line() {
    let src =
        "assembly a { // header\n  part p { // open\n    type t // item\n  } // close\n} // end\n";
    assert_eq!(
        fmt(src),
        "assembly a { // header\n  part p { // open\n    type t // item\n  } // close\n} // end\n"
    );
}

#[test]
fn own_line_and_block_comments_go_before_the_next_item() {
    let src =
        "rule r {\n  category x /* after */\n  // own line\n\n  /* block */ omit\n  // last\n}\n";
    assert_eq!(
        fmt(src),
        "rule r {\n  category x\n  /* after */\n  // own line\n\n  /* block */\n  omit\n  // last\n}\n"
    );
}

#[test]
fn comments_inside_an_item_go_before_it() {
    let src = "assembly a {\n  units mm\n\n  part /* h1 */ p // h2\n  { mount m: /* k */ hole at (1, // x\n 2, 3) facing +z }\n}\n";
    assert_eq!(
        fmt(src),
        "assembly a {\n  units mm\n\n  /* h1 */\n  // h2\n  part p {\n    /* k */\n    // x\n    \
         mount m: hole at (1, 2, 3) facing +z\n  }\n}\n"
    );
}

#[test]
fn comments_in_an_otherwise_empty_block() {
    assert_eq!(fmt("rule r { // why\n}"), "rule r { // why\n}\n");
    assert_eq!(fmt("rule r { /* a */ }"), "rule r {\n  /* a */\n}\n");
    assert_eq!(
        fmt("rule r {\n\n  // a\n\n  // b\n}"),
        "rule r {\n  // a\n\n  // b\n}\n"
    );
}

#[test]
fn continued_trailing_comments_stay_aligned() {
    let src = "rule r {\n  category x   // one\n               // two\n               // three\n  // own\n  omit\n}\n";
    assert_eq!(
        fmt(src),
        "rule r {\n  category x // one\n             // two\n             // three\n  // own\n  omit\n}\n"
    );
}

#[test]
fn comment_markers_inside_strings_are_text() {
    let src = "assembly a { title \"http://x /* y */\" // real\n}";
    assert_eq!(
        fmt(src),
        "assembly a {\n  title \"http://x /* y */\" // real\n}\n"
    );
}

#[test]
fn trailing_whitespace_leaves_line_comments() {
    assert_eq!(fmt("// a   \t\nuse std // b  \n"), "// a\nuse std // b\n");
}

// ---- errors ------------------------------------------------------------

#[test]
fn syntax_errors_are_reported_not_formatted() {
    for bad in [
        "assembly",
        "rule r { omit",
        "use std assembly a {} rule r {}",
        "\"open",
    ] {
        match format_source(bad) {
            Err(FormatError::Syntax(_)) => {}
            other => panic!("{bad:?}: expected a syntax error, got {other:?}"),
        }
    }
}

#[test]
fn deep_nesting_is_refused_not_overflowed() {
    let src = format!(
        "rule r {{ for x in {}a{} omit }}",
        "(".repeat(10_000),
        ")".repeat(10_000)
    );
    assert!(matches!(
        format_source(&src),
        Err(FormatError::TooDeep { .. })
    ));
    let fine = format!(
        "rule r {{ for x in {}a{} omit }}",
        "(".repeat(20),
        ")".repeat(20)
    );
    check_properties(&fine);
}

// ---- properties --------------------------------------------------------

/// Where whitespace and comments may be added: the ends of leaf tokens and
/// of the punctuation between them.
fn insertion_points(text: &str) -> Vec<usize> {
    let pairs = match AsmParser::parse(Rule::file, text) {
        Ok(p) => p,
        Err(e) => panic!("example does not parse: {e}"),
    };
    let mut leaves: Vec<(usize, usize)> = Vec::new();
    for pair in pairs.flatten() {
        let (s, e) = (pair.as_span().start(), pair.as_span().end());
        if leaves.last().is_some_and(|&(_, end)| s < end) || s == e {
            continue;
        }
        let leaf = pair.clone().into_inner().next().is_none();
        if pair.as_rule() == Rule::string || leaf && !is_bracket_rule(pair.as_rule()) {
            leaves.push((s, e));
        }
    }
    let in_comment = comment_ranges(text);
    let mut points = vec![0];
    let mut gap_start = 0;
    for &(s, e) in leaves
        .iter()
        .chain(std::iter::once(&(text.len(), text.len())))
    {
        for (k, c) in text[gap_start..s].char_indices() {
            let at = gap_start + k;
            let commented = in_comment.iter().any(|&(cs, ce)| cs <= at && at < ce);
            if !commented && !c.is_whitespace() && c != '\u{FEFF}' {
                points.push(at + c.len_utf8());
            }
        }
        points.push(e);
        gap_start = e;
    }
    points.sort_unstable();
    points.dedup();
    points
}

const FRAGMENTS: &[&str] = &[
    " ",
    "\n",
    "\n\n\n",
    "\t",
    "\r\n",
    "// line {}\n",
    "/* block {} */",
    "/* multi\n   line {} */",
    "\n  // own line {}\n",
    " /* a {} */ // b {}\n",
];

/// How many comments each of [`FRAGMENTS`] holds.
const FRAGMENT_COMMENTS: &[usize] = &[0, 0, 0, 0, 0, 1, 1, 1, 1, 2];

fn with_insertions(text: &str, edits: &[(usize, usize)]) -> String {
    let points = insertion_points(text);
    let mut chosen: Vec<(usize, usize, String)> = edits
        .iter()
        .enumerate()
        .map(|(n, (at, f))| {
            let fragment = FRAGMENTS[*f].replace("{}", &n.to_string());
            (points[at % points.len()], n, fragment)
        })
        .collect();
    // Back to front, so earlier positions stay valid.
    chosen.sort_by_key(|c| std::cmp::Reverse((c.0, c.1)));
    let mut out = text.to_string();
    for (at, _, fragment) in chosen {
        out.insert_str(at, &fragment);
    }
    out
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn random_comments_and_whitespace_are_kept(
        example in 0..7usize,
        edits in prop::collection::vec((any::<usize>(), 0..FRAGMENTS.len()), 0..40),
    ) {
        let examples = all_examples();
        let src = with_insertions(examples[example], &edits);
        let out = check_properties(&src);
        let inserted: usize = edits.iter().map(|(_, f)| FRAGMENT_COMMENTS[*f]).sum();
        prop_assert_eq!(
            comments(&out).len(),
            comments(examples[example]).len() + inserted,
            "{}", src
        );
    }

    #[test]
    fn trailing_comment_runs_are_stable(
        lines in prop::collection::vec(
            (0..4usize, 0..4usize, prop::option::of(0..6usize), prop::collection::vec(0..4usize, 0..3), any::<bool>()),
            1..8,
        ),
    ) {
        // Items with runs of spaces inside, each maybe with a trailing
        // comment and comment lines after it in, or near, its column.
        const ITEMS: &[&str] = &["category x", "param a = 1", "message \"m\"", "allow overlap"];
        let mut src = String::from("rule r {\n");
        for (n, (item, pad, trailing, more, blank)) in lines.iter().enumerate() {
            let line = format!("  {}", ITEMS[*item].replace(' ', &" ".repeat(pad + 1)));
            src.push_str(&line);
            let mut col = 2;
            if let Some(gap) = trailing {
                col = line.len() + gap + 1;
                src.push_str(&format!("{}// t{n}", " ".repeat(gap + 1)));
            }
            for (k, shift) in more.iter().enumerate() {
                let at = (col + shift).saturating_sub(1);
                src.push_str(&format!("\n{}// c{n}.{k}", " ".repeat(at)));
            }
            src.push_str(if *blank { "\n\n" } else { "\n" });
        }
        src.push_str("  omit\n}\n");
        let out = check_properties(&src);
        prop_assert_eq!(comments(&out).len(), comments(&src).len());
    }

    #[test]
    fn arbitrary_text_never_panics(text in "\\PC{0,200}") {
        let _ = format_source(&text);
    }

    #[test]
    fn mutated_files_format_or_fail_cleanly(
        example in 0..7usize,
        edits in prop::collection::vec(
            (any::<prop::sample::Index>(), prop::sample::select(vec![
                "", "{", "}", "(", ")", "[", "]", ",", ".", ":", "=", "\"", "/", "*", "\n",
                " x ", "1", "%", "mm", "-", "+", "rule r { omit }", "not", "==",
            ])),
            1..6,
        ),
    ) {
        let examples = all_examples();
        let mut text: Vec<char> = examples[example].chars().collect();
        for (at, s) in &edits {
            let i = at.index(text.len());
            if s.is_empty() {
                text.remove(i);
            } else {
                for (k, c) in s.chars().enumerate() {
                    text.insert(i + k, c);
                }
            }
        }
        let text: String = text.into_iter().collect();
        match format_source(&text) {
            Ok(_) => {
                check_properties(&text);
            }
            Err(FormatError::Syntax(_)) => {
                prop_assert!(AsmParser::parse(Rule::file, &text).is_err());
            }
            Err(e) => prop_assert!(false, "unexpected error {e} for\n{text}"),
        }
    }
}
