//! How fast the front end is on a large file: `asmc check` must take well
//! under a second on 10,000 lines.
//!
//! The assembly is generated in memory: a tower of blocks, each stacked on
//! the one before (a long path of steps), with a pin on the side of every
//! fifth block in a branch of its own (`after`), comments throughout. It
//! checks clean, so the whole resolver runs. The file is also written next
//! to the bench binary (`target/release/check_10k.asm`) so the real binary
//! can be timed on it: `time target/release/asmc check target/release/check_10k.asm`.
//!
//! Run: `cargo bench --bench check` (add `-- --quick` for a fast figure).

use asmc::project;
use asmc::source::FileId;
use asmc::syntax::parse_file;
mod front_end;

use criterion::{criterion_group, criterion_main, BatchSize, BenchmarkId, Criterion, Throughput};
use std::hint::black_box;
use std::path::{Path, PathBuf};

fn check(path: &Path, text: String) -> usize {
    let loaded = project::load_text(path, text);
    assert!(
        loaded.checked.is_some(),
        "the generated assembly does not resolve"
    );
    loaded.diagnostics.items.len()
}

/// Where the generated file is written: beside the bench binary, i.e. in
/// `target/release/`.
fn output_dir() -> PathBuf {
    std::env::current_exe()
        .ok()
        .and_then(|exe| exe.parent()?.parent().map(Path::to_path_buf))
        .unwrap_or_else(|| PathBuf::from("target"))
}

fn bench_check(c: &mut Criterion) {
    let big = front_end::generate(10_000);
    let line_count = big.lines().count();
    assert!(line_count >= 10_000, "only {line_count} lines");
    let path = output_dir().join("check_10k.asm");
    if let Err(e) = std::fs::write(&path, &big) {
        eprintln!("could not write {}: {e}", path.display());
    } else {
        eprintln!(
            "wrote {} ({line_count} lines, {} bytes)",
            path.display(),
            big.len()
        );
    }
    // The file must be clean, or the bench measures the error path.
    let loaded = project::load_text(&path, big.clone());
    assert!(
        loaded.checked.is_some() && loaded.diagnostics.items.is_empty(),
        "generated file is not clean:\n{}",
        loaded.render_plain()
    );

    let mut group = c.benchmark_group("check");
    for lines in [1_000, 10_000] {
        let text = if lines == 10_000 {
            big.clone()
        } else {
            front_end::generate(lines)
        };
        group.throughput(Throughput::Elements(text.lines().count() as u64));
        group.bench_with_input(BenchmarkId::new("load_text", lines), &text, |b, text| {
            b.iter_batched(
                || text.clone(),
                |t| black_box(check(&path, t)),
                BatchSize::SmallInput,
            )
        });
    }
    group.throughput(Throughput::Elements(line_count as u64));
    group.bench_function(BenchmarkId::new("parse_file", 10_000), |b| {
        b.iter(|| {
            let parsed = parse_file(FileId(0), black_box(&big));
            assert!(parsed.is_ok(), "the generated assembly does not parse");
            black_box(parsed)
        })
    });
    group.finish();
}

criterion_group! {
    name = benches;
    config = front_end::criterion();
    targets = bench_check
}
criterion_main!(benches);
