//! Per-frame costs of the runtime outside the model: letterboxing a
//! 1280x720 camera frame to 512x512, decoding + NMS of a 512x512 YOLOv9
//! output (5,376 anchors, 30 classes) and one tracker step.
//!
//! `cargo bench --bench runtime`

use asmc::runtime::decode::{decode, DecodeScratch, PostprocessConfig};
use asmc::runtime::preprocess::letterbox_into;
use asmc::runtime::tables::RuntimeTables;
use asmc::runtime::tracker::Tracker;
use criterion::{criterion_group, criterion_main, Criterion};
use std::hint::black_box;
use std::sync::Arc;
use std::time::Duration;

const NC: usize = 30;
const ANCHORS: usize = 5376; // 64² + 32² + 16² cells of a 512x512 input

/// A small deterministic generator, so every run decodes the same output.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f32 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 40) as f32) / (1u64 << 24) as f32
    }
}

/// Mostly background with a few objects, each seen by a cluster of
/// overlapping anchors, as a trained detector's output looks.
fn synthetic_output() -> Vec<f32> {
    let mut rng = Lcg(42);
    let mut out = vec![0.0f32; (4 + NC) * ANCHORS];
    for a in 0..ANCHORS {
        let (cx, cy) = (rng.next() * 512.0, rng.next() * 512.0);
        let (w, h) = (8.0 + rng.next() * 120.0, 8.0 + rng.next() * 120.0);
        for (ch, v) in [cx, cy, w, h].into_iter().enumerate() {
            out[ch * ANCHORS + a] = v;
        }
        for k in 0..NC {
            out[(4 + k) * ANCHORS + a] = rng.next() * 0.05;
        }
    }
    for obj in 0..4 {
        let class = obj * 7 % NC;
        let (cx, cy) = (100.0 + obj as f32 * 90.0, 256.0);
        for j in 0..40 {
            let a = (obj * 997 + j * 31) % ANCHORS;
            out[a] = cx + rng.next() * 6.0;
            out[ANCHORS + a] = cy + rng.next() * 6.0;
            out[2 * ANCHORS + a] = 80.0 + rng.next() * 8.0;
            out[3 * ANCHORS + a] = 80.0 + rng.next() * 8.0;
            out[(4 + class) * ANCHORS + a] = 0.3 + rng.next() * 0.65;
        }
    }
    out
}

/// A 30-class table: a chain of 20 correct states, 10 error states.
fn tables() -> RuntimeTables {
    let mut classes = Vec::new();
    for i in 0..20 {
        let next = if i < 19 {
            format!("[{}]", i + 1)
        } else {
            "[]".into()
        };
        let errors = if i < 10 {
            format!("[{}]", 20 + i)
        } else {
            "[]".into()
        };
        classes.push(format!(
            r#"{{"index":{i},"state":"S{i}","kind":"correct","name":"s{i}","present":[1],"next":{next},"errors":{errors},"repair":null}}"#
        ));
    }
    for e in 0..10 {
        classes.push(format!(
            r#"{{"index":{},"state":"E{e}","kind":"error","name":"e{e}","present":[1],"return_to":{e},"then":{},"repair":["undo"],
                "cause":{{"rule":"std.r","category":"execution","step":"s","part":"p","message":"m"}}}}"#,
            20 + e,
            e + 1
        ));
    }
    RuntimeTables::from_json(&format!(
        r#"{{"format":"asmc-runtime/1","assembly":"bench","parts":["p"],"classes":[{}],"start":0,
            "prev_state_encoding":"one_hot","vote":{{"window":15,"min_agreement":0.6}},"input":{{"width":512,"height":512}}}}"#,
        classes.join(",")
    ))
    .expect("bench tables are valid")
}

fn bench(c: &mut Criterion) {
    let frame = image::RgbImage::from_fn(1280, 720, |x, y| {
        image::Rgb([(x % 256) as u8, (y % 256) as u8, ((x + y) % 256) as u8])
    });
    let mut input = Vec::new();
    c.bench_function("letterbox 1280x720 -> 512x512", |b| {
        b.iter(|| letterbox_into(black_box(&frame), 512, 512, &mut input))
    });

    let output = synthetic_output();
    let shape = [1, 4 + NC, ANCHORS];
    let cfg = PostprocessConfig::default();
    let mut scratch = DecodeScratch::default();
    let n = decode(&output, &shape, NC, &cfg, &mut scratch)
        .expect("decodes")
        .len();
    assert!(
        (4..=20).contains(&n),
        "the synthetic objects survive NMS ({n})"
    );
    c.bench_function("decode + NMS [1, 34, 5376]", |b| {
        b.iter(|| decode(black_box(&output), &shape, NC, &cfg, &mut scratch))
    });

    let mut tracker = Tracker::new(Arc::new(tables()), None, None);
    let mut i = 0usize;
    c.bench_function("tracker step (30 classes, window 15)", |b| {
        b.iter(|| {
            i += 1;
            // Walks the chain with noise: a new state every 20 frames.
            let class = if i.is_multiple_of(5) {
                (i / 20 + 3) % 30
            } else {
                (i / 20) % 30
            };
            black_box(tracker.step(Some((class, 0.9)), i as f64))
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default()
        .warm_up_time(Duration::from_secs(1))
        .measurement_time(Duration::from_secs(3))
        .sample_size(30);
    targets = bench
}
criterion_main!(benches);
