//! COCO and YOLO evaluation of 10,000 synthetic images (the size of the
//! benchmark against pycocotools in benches/bench_eval.sh), generated in
//! memory so that only the evaluation is timed.

use std::hint::black_box;

use asmc::eval::{coco_map, yolo_map, Dataset, Image, Label, NormBox, Prediction};
use criterion::{criterion_group, criterion_main, Criterion};

/// SplitMix64: a seeded generator, so every run times the same data.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }
}

fn synthetic(images: usize, classes: usize, seed: u64) -> Dataset {
    let mut rng = Rng(seed);
    let images = (0..images)
        .map(|i| {
            let mut labels = Vec::new();
            let mut predictions = Vec::new();
            for _ in 0..1 + rng.below(6) {
                let w = 0.05 + 0.3 * rng.unit();
                let h = 0.05 + 0.3 * rng.unit();
                let bbox = NormBox {
                    cx: w / 2.0 + (1.0 - w) * rng.unit(),
                    cy: h / 2.0 + (1.0 - h) * rng.unit(),
                    w,
                    h,
                };
                let class = rng.below(classes);
                labels.push(Label { class, bbox });
                // A jittered detection, sometimes of the wrong class.
                let jitter =
                    |rng: &mut Rng, v: f64, s: f64| (v + s * (rng.unit() - 0.5)).clamp(0.0, 1.0);
                let s = 0.1 * w.min(h);
                predictions.push(Prediction {
                    class: if rng.unit() < 0.1 {
                        rng.below(classes)
                    } else {
                        class
                    },
                    bbox: NormBox {
                        cx: jitter(&mut rng, bbox.cx, s),
                        cy: jitter(&mut rng, bbox.cy, s),
                        w: jitter(&mut rng, bbox.w, s),
                        h: jitter(&mut rng, bbox.h, s),
                    },
                    confidence: rng.unit(),
                });
            }
            // Low-confidence clutter, as at confidence threshold 0.001.
            for _ in 0..rng.below(10) {
                let w = 0.02 + 0.2 * rng.unit();
                let h = 0.02 + 0.2 * rng.unit();
                predictions.push(Prediction {
                    class: rng.below(classes),
                    bbox: NormBox {
                        cx: rng.unit(),
                        cy: rng.unit(),
                        w,
                        h,
                    },
                    confidence: 0.3 * rng.unit(),
                });
            }
            Image {
                name: format!("{i:06}"),
                labels,
                predictions,
            }
        })
        .collect();
    Dataset { images }
}

fn bench_eval(c: &mut Criterion) {
    let dataset = synthetic(10_000, 14, 7);
    let mut group = c.benchmark_group("eval_10k_images");
    group.sample_size(10);
    group.bench_function("coco", |b| b.iter(|| coco_map(black_box(&dataset))));
    group.bench_function("yolo", |b| b.iter(|| yolo_map(black_box(&dataset))));
    group.finish();
}

criterion_group!(benches, bench_eval);
criterion_main!(benches);
