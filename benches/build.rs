//! Benchmarks of the compile: check, build and preview of the bundled
//! examples, and build of a generated assembly with 200 parts and 400
//! mounts.
//!
//! `cargo bench --bench build`; the figures are in BENCHMARKS.md.

use asmc::generate::BuildOptions;
use asmc::project::{self, Silent};
use criterion::{criterion_group, criterion_main, Criterion};
use std::path::Path;

/// A rail with 200 holes and 199 pegs of three kinds of length, each step
/// after the one before: 200 parts, 400 mounts (the rail's 200 and one
/// per peg, plus one spare hole).
pub fn generated_assembly() -> String {
    let mut s = String::from("use std\nassembly rail {\n  connector peg fits hole\n  part rail {\n    shape box(2010, 20, 10)\n");
    for i in 0..201 {
        s.push_str(&format!(
            "    mount h{i}: hole at ({}, 0, 5) facing +z\n",
            -1000 + i * 10
        ));
    }
    s.push_str("  }\n");
    for (kind, length) in [("a", 20), ("b", 24), ("c", 40)] {
        s.push_str(&format!(
            "  part peg_{kind}[67] {{\n    shape cylinder(r: 2, h: {length})\n    mount end: peg at (0, 0, -{}) facing -z\n  }}\n",
            length / 2
        ));
    }
    s.push_str("  start rail\n");
    for i in 0..199 {
        let kind = ["a", "b", "c"][i % 3];
        s.push_str(&format!(
            "  step s{i} {{ mount peg_{kind}[{}].end on rail.h{i} }}\n",
            i / 3
        ));
    }
    s.push_str("  errors {\n    use std.wrong_location with radius = 12mm\n    use std.wrong_orientation, std.omission, std.similar_part\n  }\n}\n");
    s
}

fn model_of(path: &str, text: String) -> asmc::model::Model {
    let loaded = project::load_text(Path::new(path), text);
    let shown = loaded.render_plain();
    match loaded.into_assembly() {
        Ok(a) => a.model,
        Err(e) => panic!("{e}:\n{shown}"),
    }
}

fn build(model: &asmc::model::Model) -> asmc::graph::ExtendedGraph {
    project::generate(model, &BuildOptions::default(), &mut Silent).expect("builds")
}

fn benches(c: &mut Criterion) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    std::env::set_current_dir(root).expect("crate root");
    let mut group = c.benchmark_group("build");
    group.sample_size(10);
    for example in ["examples/drawer/drawer.asm", "examples/toy_car/toy_car.asm"] {
        let text = std::fs::read_to_string(example).expect("example");
        let model = model_of(example, text.clone());
        group.bench_function(format!("check {example}"), |b| {
            b.iter(|| model_of(example, text.clone()))
        });
        group.bench_function(format!("build {example}"), |b| b.iter(|| build(&model)));
        let graph = build(&model);
        group.bench_function(format!("preview thumbnails {example}"), |b| {
            b.iter(|| asmc::emit::preview::scene(&model, &graph).expect("renders"))
        });
    }
    let rail = generated_assembly();
    let model = model_of("rail.asm", rail);
    assert_eq!(model.instances.len(), 202);
    group.bench_function("build rail (200 parts, 400 mounts)", |b| {
        b.iter(|| build(&model))
    });
    group.finish();
}

criterion_group!(build_benches, benches);
criterion_main!(build_benches);
