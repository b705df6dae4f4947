//! Chained errors (`errors { depth 2 }`), checked against the error states
//! of tests/fixtures/chain/pegs.asm worked out by hand.
//!
//! The board has five holes in a row, 40 mm apart: h1 (x = -80), s1 (-40),
//! h2 (0), s2 (40), h3 (80). Three pegs go into h1, h2 and h3 in the steps
//! `left`, `middle` (after left) and `right` (after middle). The rules are
//! `std.wrong_location` with a radius of 45 mm (a peg lands in a free hole
//! next to its own, 40 mm away; the next but one is 80 mm away) and
//! `std.omission` (the step after the skipped one is done instead). The
//! pegs are one type, so which peg sits in a hole does not tell states apart.

mod common;

use asmc::generate::{BuildError, BuildOptions};
use asmc::graph::{EdgeKind, ExtendedGraph, StateKind};
use asmc::project::{self, Silent};
use petgraph::visit::EdgeRef;
use std::collections::BTreeSet;
use std::path::Path;

const PEGS: &str = "tests/fixtures/chain/pegs.asm";

fn model(text: &str) -> asmc::model::Model {
    std::env::set_current_dir(common::root()).unwrap();
    let loaded = project::load_text(Path::new(PEGS), text.to_string());
    let shown = loaded.render_plain();
    let Ok(assembly) = loaded.into_assembly() else {
        panic!("{PEGS} does not compile:\n{shown}");
    };
    assembly.model
}

fn pegs(depth: &str) -> String {
    let text = std::fs::read_to_string(common::root().join(PEGS)).unwrap();
    text.replace("depth 2", depth)
}

fn build(depth: &str) -> ExtendedGraph {
    project::generate(&model(&pegs(depth)), &BuildOptions::default(), &mut Silent).expect("builds")
}

/// A cause as (rule, step, made in, should reach).
type Link = (&'static str, &'static str, &'static str, &'static str);

/// A state as the test compares it: its name, the holes its pegs are in,
/// and its causes.
type Summary = (String, Vec<&'static str>, Vec<Link>);

fn holes(g: &ExtendedGraph, index: usize) -> Vec<String> {
    let s = g.state(index);
    let mut out: Vec<String> = s
        .config
        .occupied
        .iter()
        .filter(|at| at.instance == 0)
        // The board is instance 0; its mounts are the holes, in order.
        .map(|at| ["h1", "s1", "h2", "s2", "h3"][at.mount].to_string())
        .collect();
    out.sort();
    out
}

fn summary(g: &ExtendedGraph) -> Vec<(String, Vec<String>, Vec<[String; 4]>)> {
    g.states()
        .filter(|s| s.kind == StateKind::Error)
        .map(|s| {
            let causes = s
                .causes
                .iter()
                .map(|c| {
                    [
                        c.cause.rule.clone(),
                        c.cause.step.clone(),
                        g.state(c.from).id.clone(),
                        g.state(c.to).id.clone(),
                    ]
                })
                .collect();
            (s.name.clone(), holes(g, s.index), causes)
        })
        .collect()
}

fn expected(states: &[Summary]) -> Vec<(String, Vec<String>, Vec<[String; 4]>)> {
    states
        .iter()
        .map(|(name, holes, causes)| {
            let mut holes: Vec<String> = holes.iter().map(|h| h.to_string()).collect();
            holes.sort();
            let causes = causes
                .iter()
                .map(|&(r, s, f, t)| [r.into(), s.into(), f.into(), t.into()])
                .collect();
            (name.clone(), holes, causes)
        })
        .collect()
}

/// A state of one cause.
fn one(name: &str, holes: &[&'static str], cause: Link) -> Summary {
    (name.to_string(), holes.to_vec(), vec![cause])
}

fn wl(step: &'static str, from: &'static str, to: &'static str) -> Link {
    ("std.wrong_location", step, from, to)
}

fn om(step: &'static str, from: &'static str, to: &'static str) -> Link {
    ("std.omission", step, from, to)
}

/// Depth 1. Correct states: S0 start (board), S1 left (h1), S2 middle
/// (h1, h2), S3 right (h1, h2, h3).
/// * S0 -left-> S1: wrong_location puts the peg in s1, the only hole
///   within 45 mm of h1 (E0); omission does `middle` instead, a peg in h2
///   (E1).
/// * S1 -middle-> S2: wrong_location puts the peg in s1 or s2, both next
///   to h2 and free (E2, E3, named by their site); omission does `right`
///   instead: h1 and h3 (E4).
/// * S2 -right-> S3: wrong_location puts the peg in s2 (E5); no step comes
///   after `right`, so omission has nothing to do.
fn depth_one() -> Vec<Summary> {
    vec![
        one("wrong_location(left)", &["s1"], wl("left", "S0", "S1")),
        one("omission(left)", &["h2"], om("left", "S0", "S1")),
        one(
            "wrong_location(middle)@board.s1",
            &["h1", "s1"],
            wl("middle", "S1", "S2"),
        ),
        one(
            "wrong_location(middle)@board.s2",
            &["h1", "s2"],
            wl("middle", "S1", "S2"),
        ),
        one("omission(middle)", &["h1", "h3"], om("middle", "S1", "S2")),
        one(
            "wrong_location(right)",
            &["h1", "h2", "s2"],
            wl("right", "S2", "S3"),
        ),
    ]
}

#[test]
fn depth_two_gives_exactly_the_chains_worked_out_by_hand() {
    let g = build("depth 2");
    let mut states = depth_one();
    // Depth 2: each error state of depth 1 stands in for the correct state
    // its step should have reached, and the rules run on it for each step
    // that can be done on it as written.
    // * E0 (left's peg in s1) stands in for S1: `middle` can be done (h2 is
    //   free). wrong_location: s1 is taken, so s2 (E6); omission does
    //   `right` instead: s1 and h3 (E7).
    // * E1 (omission of left: middle's peg in h2) holds middle's part, so
    //   it stands in for S2, after `middle`: `right` can be done.
    //   wrong_location puts the peg in s2 (E8); nothing comes after right.
    // * E2 (middle's peg in s1) stands in for S2: `right`, into s2 (E9).
    // * E3 (middle's peg in s2): `right` can be done, but s2, the only hole
    //   near h3, is taken: no candidate.
    // * E4 (omission of middle: right's peg in h3) holds right's part, so
    //   it stands in for S3, after which no step comes; so does E5.
    states.extend([
        one(
            "wrong_location(left) + wrong_location(middle)",
            &["s1", "s2"],
            wl("middle", "E0", "S2"),
        ),
        one(
            "wrong_location(left) + omission(middle)",
            &["s1", "h3"],
            om("middle", "E0", "S2"),
        ),
        one(
            "omission(left) + wrong_location(right)",
            &["h2", "s2"],
            wl("right", "E1", "S3"),
        ),
        one(
            "wrong_location(middle)@board.s1 + wrong_location(right)",
            &["h1", "s1", "s2"],
            wl("right", "E2", "S3"),
        ),
    ]);
    assert_eq!(summary(&g), expected(&states));
    // Error edges lead from the state each cause was made in, repair edges
    // back to it: a chained state is repaired one error at a time.
    let edges = |kind: &str| -> BTreeSet<(String, String)> {
        g.graph
            .edge_references()
            .filter(|e| match e.weight() {
                EdgeKind::Error { .. } => kind == "error",
                EdgeKind::Repair { .. } => kind == "repair",
                EdgeKind::Step { .. } => kind == "step",
            })
            .map(|e| {
                (
                    g.graph[e.source()].id.clone(),
                    g.graph[e.target()].id.clone(),
                )
            })
            .collect()
    };
    let pairs = |list: &[(&str, &str)]| -> BTreeSet<(String, String)> {
        list.iter().map(|&(a, b)| (a.into(), b.into())).collect()
    };
    let made_in = [
        ("S0", "E0"),
        ("S0", "E1"),
        ("S1", "E2"),
        ("S1", "E3"),
        ("S1", "E4"),
        ("S2", "E5"),
        ("E0", "E6"),
        ("E0", "E7"),
        ("E1", "E8"),
        ("E2", "E9"),
    ];
    assert_eq!(edges("error"), pairs(&made_in));
    let back: Vec<(&str, &str)> = made_in.iter().map(|&(a, b)| (b, a)).collect();
    assert_eq!(edges("repair"), pairs(&back));
    // The repair of a chained state undoes its own error, the last one.
    let e6 = g.state(10);
    assert_eq!(e6.id, "E6");
    assert_eq!(
        e6.repairs(),
        vec!["take peg[1] off board.s2 and mount it on board.h2".to_string()]
    );
    assert_eq!(
        e6.causes[0].cause.message,
        "peg[1] mounted on board.s2 instead of board.h2"
    );
    // A chained state has done the steps of the correct state its chain
    // started from: E6's chain starts at S0, E9's at S1.
    assert!(e6.steps_done.is_empty());
    assert_eq!(&*g.state(13).steps_done, &["left".to_string()]);
}

#[test]
fn depth_one_is_the_default_and_makes_no_chains() {
    let written = build("depth 1");
    let default = build("");
    assert_eq!(summary(&written), expected(&depth_one()));
    assert_eq!(summary(&default), summary(&written));
    let text = |g: &ExtendedGraph, m: &asmc::model::Model| asmc::emit::graph_json::emit(m, g);
    let m = model(&pegs(""));
    assert_eq!(text(&default, &m), text(&written, &m));
}

#[test]
fn a_depth_past_the_chains_adds_nothing() {
    // Depth 3 runs the rules on E6 to E9. E7, E8 and E9 stand in for S3
    // (E7 holds right's peg, which omission placed), after which no step
    // comes. E6 stands in for S2: `right` can be done, but s2, the only
    // hole near h3, is taken, and no step comes after it to do instead. So
    // no state is added.
    assert_eq!(summary(&build("depth 3")), summary(&build("depth 2")));
}

#[test]
fn the_state_bound_names_the_depth_and_the_rule() {
    let m = model(&pegs("depth 2"));
    // 4 correct and 6 error states of depth 1 fit in 12; the third state
    // of depth 2 does not.
    let err = project::generate(&m, &BuildOptions { max_states: 12 }, &mut Silent)
        .expect_err("12 states are too few");
    match &err {
        BuildError::TooManyErrorStates {
            depth,
            rule,
            count,
            at_depth,
            ..
        } => {
            assert_eq!((*depth, rule.as_str()), (2, "std.wrong_location"));
            assert_eq!((*count, *at_depth), (2, 3));
        }
        other => panic!("{other}"),
    }
    let message = err.to_string();
    assert!(
        message.starts_with("the assembly has more than 12 states: 4 correct, and at depth 2 rule `std.wrong_location` made 2 of the 3 error states of that depth; lower `depth`"),
        "{message}"
    );
    let err = project::generate(&m, &BuildOptions { max_states: 7 }, &mut Silent)
        .expect_err("7 states are too few");
    assert!(
        err.to_string()
            .contains("at depth 1 rule `std.wrong_location` made 3 of the 4"),
        "{err}"
    );
    assert!(project::generate(&m, &BuildOptions { max_states: 15 }, &mut Silent).is_ok());
}

#[test]
fn chained_builds_are_byte_identical_whatever_the_threads() {
    let m = model(&pegs("depth 2"));
    let json = |threads: usize| {
        let pool = rayon::ThreadPoolBuilder::new()
            .num_threads(threads)
            .build()
            .unwrap();
        pool.install(|| {
            let g = project::generate(&m, &BuildOptions::default(), &mut Silent).unwrap();
            asmc::emit::graph_json::emit(&m, &g)
        })
    };
    let one = json(1);
    assert_eq!(one, json(4));
    assert!(one.contains("\"chain\""), "graph.json lists the chain");
}
