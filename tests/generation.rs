//! Error-state generation, checked against cases worked out by hand.

mod common;

use asmc::generate::BuildOptions;
use asmc::graph::{ExtendedGraph, StateKind};
use asmc::project::{self, Silent};
use proptest::prelude::*;
use std::collections::BTreeSet;
use std::path::Path;

fn compile(path: &str, text: &str) -> (asmc::model::Model, ExtendedGraph) {
    std::env::set_current_dir(common::root()).unwrap();
    let loaded = project::load_text(Path::new(path), text.to_string());
    let shown = loaded.render_plain();
    let Ok(assembly) = loaded.into_assembly() else {
        panic!("{path} does not compile:\n{shown}");
    };
    let g =
        project::generate(&assembly.model, &BuildOptions::default(), &mut Silent).expect("builds");
    (assembly.model, g)
}

/// (rule, step, part, site) of every cause of one error state.
type Causes = BTreeSet<(String, String, String, String)>;

fn errors_of_step(g: &ExtendedGraph, step: &str) -> Vec<Causes> {
    g.states()
        .filter(|s| s.kind == StateKind::Error && s.causes[0].cause.step == step)
        .map(|s| {
            s.causes
                .iter()
                .map(|c| {
                    let c = &c.cause;
                    (
                        c.rule.clone(),
                        c.step.clone(),
                        c.part.clone(),
                        c.site.clone().unwrap_or_default(),
                    )
                })
                .collect()
        })
        .collect()
}

fn cause(rule: &str, step: &str, part: &str, site: &str) -> (String, String, String, String) {
    (rule.into(), step.into(), part.into(), site.into())
}

const DRAWER: &str = "tests/fixtures/language/drawer.asm";

#[test]
fn drawer_step_left_gives_exactly_three_error_states() {
    let text = std::fs::read_to_string(common::root().join(DRAWER)).unwrap();
    let (_, g) = compile(DRAWER, &text);
    let left = errors_of_step(&g, "left");
    let expected: Vec<Causes> = vec![
        // back.l2 is within 20% of the extent of back.l1 and its mirror
        // across z = 0: two rules, one state.
        [
            cause("std.wrong_location", "left", "side[0]", "back.l2"),
            cause("std.symmetric_location", "left", "side[0]", "back.l2"),
        ]
        .into(),
        [cause("std.wrong_orientation", "left", "side[0]", "back.l1")].into(),
        // Skipping `left` and doing `right` puts a side on back.r1, which is
        // also the mirror of back.l1 across x = 0 (the sides are one type).
        [
            cause("std.omission", "left", "side[0]", ""),
            cause("std.symmetric_location", "left", "side[0]", "back.r1"),
        ]
        .into(),
    ];
    assert_eq!(left, expected);
}

#[test]
fn drawer_screws_turned_are_dropped_as_indistinguishable() {
    let text = std::fs::read_to_string(common::root().join(DRAWER)).unwrap();
    let (_, g) = compile(DRAWER, &text);
    for step in ["screw_left", "screw_right"] {
        assert!(
            errors_of_step(&g, step).is_empty(),
            "{step} has error states"
        );
        assert!(g.dropped.iter().any(|d| d.step == step
            && d.rule == "std.wrong_orientation"
            && d.reason == "indistinguishable"));
    }
    // Every error has a repair edge back to the state before its step.
    for s in g.states().filter(|s| s.kind == StateKind::Error) {
        let back = g
            .graph
            .edges(petgraph::graph::NodeIndex::new(s.index))
            .any(|e| {
                matches!(e.weight(), asmc::graph::EdgeKind::Repair { .. })
                    && petgraph::visit::EdgeRef::target(&e).index() == s.causes[0].from
            });
        assert!(back, "{} has no repair edge", s.id);
    }
}

const PEG_BOARD: &str = "use std
assembly pegs {
  connector peg fits hole
  part board { shape box(100, 100, 10)
    mount a: hole at (-10, 0, 5) facing +z
    mount b: hole at ( 10, 0, 5) facing +z
    mount far: hole at (45, 45, 5) facing +z }
  part peg { shape box(4, 4, 20)  mount end: peg at (0, 0, -10) facing -z }
  part block { shape box(30, 30, 30)  mount base: peg at (0, 0, -15) facing -z }
  start board
  step p { mount peg.end on board.a }
  step k after p { mount block.base on board.far }
}";

#[test]
fn square_peg_errors_worked_by_hand() {
    let (_, g) = compile("pegs.asm", PEG_BOARD);
    let p = errors_of_step(&g, "p");
    // Extent 100 mm: b (20 mm away) is within 20%; `far` is not. The
    // mirror of a across x = 0 is b. A square peg turned 180° about its
    // axis looks the same: dropped. Skipping p and doing k is an omission.
    assert_eq!(
        p,
        vec![
            [
                cause("std.wrong_location", "p", "peg", "board.b"),
                cause("std.symmetric_location", "p", "peg", "board.b")
            ]
            .into(),
            [cause("std.omission", "p", "peg", "")].into(),
        ]
    );
    assert!(g
        .dropped
        .iter()
        .any(|d| d.step == "p" && d.reason == "indistinguishable"));
}

#[test]
fn colliding_placements_are_dropped_unless_the_rule_allows_overlap() {
    // The block moved from b to c, next to the post, would pass through it.
    let base = "assembly c {
  connector peg fits hole
  part board { shape box(100, 100, 10)
    mount a: hole at (-30, 0, 5) facing +z
    mount b: hole at ( 20, 0, 5) facing +z
    mount c: hole at (-15, 0, 5) facing +z }
  part post { shape box(10, 10, 60)  mount end: peg at (0, 0, -30) facing -z }
  part block { shape box(40, 40, 20)  mount base: peg at (0, 0, -10) facing -z }
  start board
  step post { mount post.end on board.a }
  step block after post { mount block.base on board.b }
  errors { use shift.shift }
}";
    let rules = "rule shift { category execution  OVERLAP
  for site in sites where site != expected and free(site) and compatible(own, site)
  place part on site }";
    let dir = tempfile::tempdir().unwrap();
    for (overlap, kept) in [("", false), ("allow overlap", true)] {
        std::fs::write(
            dir.path().join("shift.rules"),
            rules.replace("OVERLAP", overlap),
        )
        .unwrap();
        let asm = format!("use \"shift.rules\"\n{base}");
        let path = dir.path().join("c.asm");
        let (_, g) = compile(path.to_str().unwrap(), &asm);
        // The post moved to b or c is fine: nothing is there yet.
        let block = errors_of_step(&g, "block");
        assert_eq!(!block.is_empty(), kept, "overlap={overlap:?}: {block:?}");
        let dropped = g
            .dropped
            .iter()
            .any(|d| d.step == "block" && d.reason == "collision");
        assert_eq!(dropped, !kept);
        assert_eq!(errors_of_step(&g, "post").len(), 2);
    }
}

#[test]
fn build_output_is_byte_identical_across_runs() {
    for example in ["examples/drawer/drawer.asm", DRAWER] {
        let text = std::fs::read_to_string(common::root().join(example)).unwrap();
        let (m1, g1) = compile(example, &text);
        let (m2, g2) = compile(example, &text);
        assert_eq!(
            asmc::emit::graph_json::emit(&m1, &g1),
            asmc::emit::graph_json::emit(&m2, &g2)
        );
        assert_eq!(
            asmc::emit::graph_dot::emit(&g1),
            asmc::emit::graph_dot::emit(&g2)
        );
    }
}

/// The drawer with explicit `after`s, so that its steps can be written in
/// any order; parts and rules are permuted too.
fn drawer_permuted(parts: &[usize], steps: &[usize], rules: &[usize]) -> String {
    let part_text = [
        "part back { shape box(300, 12, 100)
    mount l1: hole at (-144, 6, -25) facing +y
    mount l2: hole at (-144, 6,  25) facing +y
    mount r1: hole at ( 144, 6, -25) facing +y
    mount r2: hole at ( 144, 6,  25) facing +y }",
        "part side[2] { shape box(12, 250, 100) type panel
    mount p1: peg at (0, -125, -25) facing -y
    mount p2: peg at (0, -125, 25) facing -y
    mount s1: hole at (6, 0, 0) facing +x }",
        "part screw[2] { shape cylinder(r: 2, h: 20) mount tip: tip at (0, 0, -10) facing -z }",
    ];
    let step_text = [
        "step left after start { mount side[0].p1 on back.l1 occupies back.l2 }",
        "step right after left { mount side[1].p1 on back.r1 occupies back.r2 }",
        "step screw_left after left { mount screw[0].tip on side[0].s1 }",
        "step screw_right after right { mount screw[1].tip on side[1].s1 }",
    ];
    let rule_text = [
        "std.wrong_location",
        "std.wrong_orientation",
        "std.omission",
        "std.similar_part",
        "std.symmetric_location",
    ];
    let mut out = String::from("use std\nassembly drawer {\n connector tip fits hole\n connector peg fits hole\n start back\n");
    for &p in parts {
        out.push_str(part_text[p]);
        out.push('\n');
    }
    for &s in steps {
        out.push_str(step_text[s]);
        out.push('\n');
    }
    out.push_str(" errors {\n");
    for &r in rules {
        out.push_str(&format!("  use {}\n", rule_text[r]));
    }
    out.push_str(" }\n}\n");
    out
}

/// Everything generation decided, independent of ids and order: the
/// correct states' done steps, the error states' causes, the dropped
/// candidates.
type Summary = (
    BTreeSet<Vec<String>>,
    BTreeSet<Causes>,
    Vec<(String, String, String)>,
);

fn summary(g: &ExtendedGraph) -> Summary {
    let correct = g
        .states()
        .filter(|s| s.kind == StateKind::Correct)
        .map(|s| {
            let mut done = s.steps_done.to_vec();
            done.sort();
            done
        })
        .collect();
    let errors = ["left", "right", "screw_left", "screw_right"]
        .iter()
        .flat_map(|s| errors_of_step(g, s))
        .collect();
    let mut dropped: Vec<(String, String, String)> = g
        .dropped
        .iter()
        .map(|d| (d.rule.clone(), d.step.clone(), d.reason.to_string()))
        .collect();
    dropped.sort();
    (correct, errors, dropped)
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]

    #[test]
    fn generation_is_order_independent(
        parts in Just(vec![0usize, 1, 2]).prop_shuffle(),
        steps in Just(vec![0usize, 1, 2, 3]).prop_shuffle(),
        rules in Just(vec![0usize, 1, 2, 3, 4]).prop_shuffle(),
    ) {
        let (_, reference) = compile("drawer.asm", &drawer_permuted(&[0, 1, 2], &[0, 1, 2, 3], &[0, 1, 2, 3, 4]));
        let (_, permuted) = compile("drawer.asm", &drawer_permuted(&parts, &steps, &rules));
        prop_assert_eq!(summary(&reference), summary(&permuted));
    }
}

/// (step, site) of the error states one rule made, in graph order.
fn sites_by(g: &ExtendedGraph, rule: &str) -> Vec<(String, String)> {
    g.states()
        .flat_map(|s| &s.causes)
        .filter(|c| c.cause.rule == rule)
        .map(|c| {
            (
                c.cause.step.clone(),
                c.cause.site.clone().unwrap_or_default(),
            )
        })
        .collect()
}

/// `for site in sites where … distance(site, expected) <= radius` takes
/// its sites from a k-d tree; a filter the planner does not recognise (the
/// same bound behind a `not`) tests every site. Both find the same sites,
/// also those exactly at the radius (the hole grid's pitch).
#[test]
fn radius_query_finds_what_the_full_scan_finds() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("scan.rules"),
        "rule scan_location {\n  category execution\n  param radius = 20%\n  \
         message \"{part} on {site}\"\n  repair \"move {part} to {expected}\"\n  \
         for site in sites where site != expected and free(site)\n      \
         and compatible(own, site) and not (distance(site, expected) > radius)\n  \
         place part on site\n}\n",
    )
    .unwrap();
    let mut holes = String::new();
    for i in 0..4 {
        for j in 0..4 {
            holes.push_str(&format!(
                "    mount h{i}{j}: hole at ({}, {}, 2) facing +z\n",
                -37.5 + 25.0 * i as f64,
                -37.5 + 25.0 * j as f64
            ));
        }
    }
    let assembly = |errors: &str| {
        format!(
            "use std\nuse \"scan.rules\"\nassembly grid {{\n  connector peg fits hole\n  \
             part plate {{\n    shape box(100, 100, 4)\n{holes}  }}\n  \
             part pin[4] {{\n    shape cylinder(r: 2, h: 10)\n    \
             mount end: peg at (0, 0, -5) facing -z\n  }}\n  start plate\n  \
             step p0 {{ mount pin[0].end on plate.h11 }}\n  \
             step p1 {{ mount pin[1].end on plate.h12 }}\n  \
             step p2 {{ mount pin[2].end on plate.h21 }}\n  \
             step p3 {{ mount pin[3].end on plate.h22 }}\n  \
             errors {{ {errors} }}\n}}\n"
        )
    };
    let path = dir.path().join("grid.asm");
    let path = path.to_str().unwrap();
    let (_, planned) = compile(path, &assembly("use std.wrong_location with radius = 25mm"));
    let (_, scanned) = compile(path, &assembly("use scan.scan_location with radius = 25mm"));
    let planned = sites_by(&planned, "std.wrong_location");
    assert_eq!(planned, sites_by(&scanned, "scan.scan_location"));
    // p0 on h11: its free neighbours at exactly 25 mm are found.
    for site in ["plate.h01", "plate.h10"] {
        assert!(planned.contains(&("p0".into(), site.into())), "{planned:?}");
    }
}

/// Where instance `name` stands in `state`, in millimetres.
fn position_mm(model: &asmc::model::Model, state: &asmc::graph::State, name: &str) -> [f64; 3] {
    let i = model.instances.iter().position(|p| p.name == name).unwrap();
    let t = state.config.poses[i].expect("placed").translation.vector * 1000.0;
    [t.x, t.y, t.z].map(|c| (c * 1000.0).round() / 1000.0)
}

#[test]
fn swapped_parts_exchange_their_holes_and_stand_on_the_board() {
    let path = "rules/tests/extra/swapped_parts.asm";
    let (model, g) = compile(path, &std::fs::read_to_string(path).unwrap());
    let swapped: Vec<_> = g.states().filter(|s| s.kind == StateKind::Error).collect();
    assert_eq!(swapped.len(), 1, "{:?}", g.dropped);
    // The long peg (50 mm) in h1 at x = -30, the short one (20 mm) in h2
    // at x = +30, each with its foot on the board's top face (z = 5).
    assert_eq!(position_mm(&model, swapped[0], "long"), [-30.0, 0.0, 30.0]);
    assert_eq!(position_mm(&model, swapped[0], "short"), [30.0, 0.0, 15.0]);
}

#[test]
fn a_swap_into_a_part_that_carries_another_is_not_applicable() {
    // The post carries the cap: swapping the block with the post would
    // leave the cap in the air.
    let asm = "use \"swap.rules\"
assembly s {
  connector peg fits hole
  part board { shape box(100, 100, 10)
    mount a: hole at (-30, 0, 5) facing +z
    mount b: hole at ( 30, 0, 5) facing +z }
  part post { shape box(10, 10, 40)
    mount end: peg at (0, 0, -20) facing -z
    mount top: hole at (0, 0, 20) facing +z }
  part cap { shape box(12, 12, 4)  mount base: peg at (0, 0, -2) facing -z }
  part block { shape box(20, 20, 20)  mount base: peg at (0, 0, -10) facing -z }
  start board
  step post { mount post.end on board.a }
  step cap { mount cap.base on post.top }
  step block { mount block.base on board.b }
}";
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("swap.rules"),
        "rule swap { for other in placed where other.type == \"post\"  swap part with other }",
    )
    .unwrap();
    let path = dir.path().join("s.asm");
    let (_, g) = compile(path.to_str().unwrap(), asm);
    let why = |step: &str| -> Vec<&str> {
        g.dropped
            .iter()
            .filter(|d| d.step == step)
            .map(|d| d.detail.as_str())
            .collect()
    };
    assert!(errors_of_step(&g, "block").is_empty());
    assert_eq!(why("block"), ["post carries other parts"]);
    // Before the cap is on, the post carries nothing, but the cap's mount
    // is on the post: the post cannot go on itself.
    assert_eq!(why("cap"), ["post.top is a mount of post itself"]);
}

const SCREWS_INSIDE: &str = "tests/fixtures/generate/screws_inside.asm";

/// The screws of this fixture sit 9 mm inside the panel: at the default
/// collision depth of 1 mm the screw put in the mirrored hole collides; at
/// 10 mm it is kept, an error state of its own.
#[test]
fn a_deeper_collision_setting_keeps_a_placement_the_default_drops() {
    let text = std::fs::read_to_string(common::root().join(SCREWS_INSIDE)).unwrap();
    let (_, g) = compile(SCREWS_INSIDE, &text);
    assert!(errors_of_step(&g, "first").is_empty());
    let dropped = |g: &ExtendedGraph| {
        g.dropped
            .iter()
            .filter(|d| d.step == "first" && d.reason == "collision")
            .count()
    };
    assert_eq!(dropped(&g), 2);
    let deeper = text.replace(
        "  start panel",
        "  start panel\n  errors { collision 10mm }",
    );
    let (model, g2) = compile(SCREWS_INSIDE, &deeper);
    assert_eq!(model.errors.collision, 0.01);
    let first = errors_of_step(&g2, "first");
    assert!(
        first.iter().any(|causes| causes.contains(&cause(
            "std.symmetric_location",
            "first",
            "screw[0]",
            "panel.b"
        ))),
        "{first:?}"
    );
    assert_eq!(dropped(&g2), 0);
    assert!(g2.states().count() > g.states().count());
}

/// A screw turned about its axis looks the same at the default 1% and is
/// dropped; at `indistinguishable 0%` nothing looks like the intended state
/// unless it is it, and the turned screw is kept.
#[test]
fn indistinguishable_zero_keeps_the_turned_screw() {
    let text = std::fs::read_to_string(common::root().join(DRAWER)).unwrap();
    let tuned = text.replace(
        "  start back",
        "  start back\n  errors { indistinguishable 0% }",
    );
    assert_ne!(tuned, text);
    let (model, g) = compile(DRAWER, &tuned);
    assert_eq!(model.errors.indistinguishable, 0.0);
    for step in ["screw_left", "screw_right"] {
        let errors = errors_of_step(&g, step);
        assert!(
            errors
                .iter()
                .any(|causes| causes.iter().any(|c| c.0 == "std.wrong_orientation")),
            "{step}: {errors:?}"
        );
        assert!(!g
            .dropped
            .iter()
            .any(|d| d.step == step && d.reason == "indistinguishable"));
    }
}

/// The thresholds at their defaults, written out, give the graph of no
/// setting at all, byte for byte.
#[test]
fn default_thresholds_written_out_change_nothing() {
    let text = std::fs::read_to_string(common::root().join(DRAWER)).unwrap();
    let written = text.replace(
        "  start back",
        "  start back\n  errors {\n    indistinguishable 1%\n    collision 1mm\n  }",
    );
    assert_ne!(written, text);
    let (m1, g1) = compile(DRAWER, &text);
    let (m2, g2) = compile(DRAWER, &written);
    assert_eq!(
        asmc::emit::graph_json::emit(&m1, &g1),
        asmc::emit::graph_json::emit(&m2, &g2)
    );
}

#[test]
fn omit_with_more_steps_than_the_assembly_has_is_not_applicable_and_quick() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(
        dir.path().join("skip.rules"),
        "rule all { omit 18446744073709551615 }",
    )
    .unwrap();
    let asm = "use \"skip.rules\"
assembly k {
  connector peg fits hole
  part board { shape box(100, 100, 10)
    mount a: hole at (-30, 0, 5) facing +z
    mount b: hole at ( 30, 0, 5) facing +z }
  part peg[2] { shape cylinder(r: 4, h: 20)  mount foot: peg at (0, 0, -10) facing -z }
  start board
  step one { mount peg[0].foot on board.a }
  step two { mount peg[1].foot on board.b }
}";
    let path = dir.path().join("k.asm");
    let (_, g) = compile(path.to_str().unwrap(), asm);
    assert_eq!(g.states().filter(|s| s.kind == StateKind::Error).count(), 0);
    let reasons: Vec<(&str, &str)> = g
        .dropped
        .iter()
        .map(|d| (d.step.as_str(), d.reason))
        .collect();
    assert_eq!(
        reasons,
        [("one", "not_applicable"), ("two", "not_applicable")]
    );
}

/// A board with two holes whose positions mirror across the board's centre
/// plane x = 0, and a peg for the left one; `shape` is the board's geometry.
fn mirrored_holes(shape: &str) -> String {
    format!(
        "use std\nassembly holes {{\n  units mm\n  connector peg fits hole\n  \
         part board {{\n    {shape}\n    \
         mount l: hole at (-60, 0, 50) facing +z\n    \
         mount r: hole at ( 60, 0, 50) facing +z\n  }}\n  \
         part peg {{\n    shape cylinder(r: 4, h: 30)\n    \
         mount foot: peg at (0, 0, -15) facing -z\n  }}\n  \
         start board\n  step insert {{ mount peg.foot on board.l }}\n  \
         errors {{ use std.symmetric_location }}\n}}\n"
    )
}

/// `mirrored` mirrors positions and then checks the geometry: the holes of
/// a plain board mirror each other, and the peg in the right one is a
/// symmetric-location error; the same holes in a board notched at its left
/// end (tests/fixtures/language/notched_board.stl, 200 × 20 × 100 mm like
/// the box, a 30 × 10 mm notch along x < -70) still sit at mirrored
/// positions, but the board is not its own mirror image, so a user can
/// tell the holes apart and there is no such error.
#[test]
fn mirrored_keeps_a_site_only_where_the_part_is_symmetric() {
    let path = "tests/fixtures/language/mirrored_holes.asm";
    let (_, plain) = compile(path, &mirrored_holes("shape box(200, 20, 100)"));
    assert_eq!(
        errors_of_step(&plain, "insert"),
        vec![Causes::from([cause(
            "std.symmetric_location",
            "insert",
            "peg",
            "board.r"
        )])]
    );
    let (_, notched) = compile(path, &mirrored_holes("mesh \"notched_board.stl\""));
    assert_eq!(errors_of_step(&notched, "insert"), Vec::<Causes>::new());
    // Both boards have the same bounding box, so the positions alone
    // cannot tell them apart: the tolerance decides nothing here.
    let (m_plain, m_notched) = (plain.extent, notched.extent);
    assert!((m_plain - m_notched).abs() < 1e-12, "{m_plain} {m_notched}");
}

/// A `range` whose step comes from a parameter is checked when the rule
/// runs: overridden to zero, the build stops with an error naming the rule
/// and the step, instead of looping or making nothing without a word.
#[test]
fn a_range_with_a_zero_step_parameter_stops_the_build() {
    std::env::set_current_dir(common::root()).unwrap();
    let path = "rules/tests/extra/tilted_tab.asm";
    let text = std::fs::read_to_string(path)
        .unwrap()
        .replace("with step = 90deg", "with step = 0deg");
    let loaded = project::load_text(Path::new(path), text);
    let assembly = loaded
        .into_assembly()
        .expect("checks: the step is a parameter");
    let err = project::generate(&assembly.model, &BuildOptions::default(), &mut Silent)
        .expect_err("a zero step cannot build");
    let message = err.to_string();
    assert!(
        message.contains("extra.any_turn")
            && message.contains("insert")
            && message.contains("`range`'s step is 0deg, and must be greater than zero"),
        "{message}"
    );
}
