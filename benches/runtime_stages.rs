//! The runtime's per-frame stages outside the model, timed on real frames
//! and real model outputs that benches/runtime_bench.py hands over: reading +
//! decoding the image file, letterboxing, and post-processing (decode, NMS,
//! boxes back to frame pixels and one tracker step, each on an output
//! already in cache, as it is right after inference). Prints one JSON object
//! with per-frame medians and, per frame, what was kept, so that the Python
//! side can check it computed the same.
//!
//! ```text
//! cargo run --release --example runtime_stages -- --tables T --frames DIR \
//!     --raw RAW.f32 --channels 92 --anchors 5376 [--conf 0.25] [--iou 0.45] [--repeat 20]
//! ```
//!
//! RAW.f32 holds one `[1, channels, anchors]` output per frame, in frame
//! order, as little-endian f32.

use asmc::runtime::decode::{decode, DecodeScratch, PostprocessConfig};
use asmc::runtime::frames::{expand_frames, load_frame};
use asmc::runtime::preprocess::letterbox_into;
use asmc::runtime::tables::RuntimeTables;
use asmc::runtime::tracker::Tracker;
use std::hint::black_box;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

struct Args {
    tables: PathBuf,
    frames: PathBuf,
    raw: PathBuf,
    channels: usize,
    anchors: usize,
    conf: f32,
    iou: f32,
    repeat: usize,
}

fn parse_args() -> Result<Args, String> {
    let mut it = std::env::args().skip(1);
    let mut get = std::collections::BTreeMap::new();
    while let Some(a) = it.next() {
        let key = a
            .strip_prefix("--")
            .ok_or_else(|| format!("unexpected argument `{a}`"))?
            .to_string();
        let value = it.next().ok_or_else(|| format!("--{key} needs a value"))?;
        get.insert(key, value);
    }
    let need = |k: &str| {
        get.get(k)
            .cloned()
            .ok_or_else(|| format!("--{k} is required"))
    };
    let num = |k: &str, default: &str| -> Result<f64, String> {
        let v = get.get(k).map_or(default, String::as_str);
        v.parse()
            .map_err(|_| format!("--{k}: `{v}` is not a number"))
    };
    Ok(Args {
        tables: need("tables")?.into(),
        frames: need("frames")?.into(),
        raw: need("raw")?.into(),
        channels: num("channels", "0")? as usize,
        anchors: num("anchors", "0")? as usize,
        conf: num("conf", "0.25")? as f32,
        iou: num("iou", "0.45")? as f32,
        repeat: (num("repeat", "20")? as usize).max(1),
    })
}

fn median_ms(mut v: Vec<f64>) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2] * 1e3
}

fn main() -> Result<(), String> {
    let args = parse_args()?;
    let tables = Arc::new(RuntimeTables::load(&args.tables).map_err(|e| e.to_string())?);
    let nc = tables.num_classes();
    let frames = expand_frames(std::slice::from_ref(&args.frames)).map_err(|e| e.to_string())?;
    let bytes = std::fs::read(&args.raw).map_err(|e| format!("{}: {e}", args.raw.display()))?;
    let per_frame = args.channels * args.anchors;
    if per_frame == 0 || bytes.len() != frames.len() * per_frame * 4 {
        return Err(format!(
            "{} holds {} bytes, expected {} frames x {} x {} f32",
            args.raw.display(),
            bytes.len(),
            frames.len(),
            args.channels,
            args.anchors
        ));
    }
    let raw: Vec<f32> = bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    let (w, h) = (tables.input.width, tables.input.height);

    let mut read_decode = Vec::new();
    let mut letterbox = Vec::new();
    let mut input = Vec::new();
    let mut geometry = Vec::new();
    for _ in 0..args.repeat.div_ceil(4) {
        for path in &frames {
            let t0 = Instant::now();
            let image = load_frame(path).map_err(|e| e.to_string())?;
            let t1 = Instant::now();
            let lb = letterbox_into(black_box(&image), w, h, &mut input);
            let t2 = Instant::now();
            read_decode.push((t1 - t0).as_secs_f64());
            letterbox.push((t2 - t1).as_secs_f64());
            if geometry.len() < frames.len() {
                geometry.push(lb);
            }
        }
    }

    let cfg = PostprocessConfig {
        conf_threshold: args.conf,
        iou_threshold: args.iou,
        ..PostprocessConfig::default()
    };
    let shape = [1, args.channels, args.anchors];
    let mut scratch = DecodeScratch::default();
    let mut post = Vec::new();
    let mut kept = Vec::new();
    for round in 0..args.repeat {
        let mut tracker = Tracker::new(tables.clone(), None, None);
        for (i, lb) in geometry.iter().enumerate() {
            let out = &raw[i * per_frame..(i + 1) * per_frame];
            // In `asmc run` the output was just written by the model and is
            // in cache; an untimed pass puts it there here too.
            black_box(decode(out, &shape, nc, &cfg, &mut scratch).map_err(|e| e.to_string())?);
            let t0 = Instant::now();
            let mut dets =
                decode(out, &shape, nc, &cfg, &mut scratch).map_err(|e| e.to_string())?;
            for d in &mut dets {
                d.bbox = lb.box_to_frame(&d.bbox);
            }
            let record = tracker.step(dets.first().map(|d| (d.class, d.conf)), i as f64);
            post.push(t0.elapsed().as_secs_f64());
            black_box(&record);
            if round == 0 {
                let top = dets.first().map(|d| (d.class, d.conf));
                kept.push(serde_json::json!({
                    "kept": dets.len(),
                    "top": top,
                    "confirmed": record.confirmed,
                    "event": record.event.map(|e| e.event.as_str()),
                }));
            }
        }
    }
    let report = serde_json::json!({
        "frames": frames.len(),
        "read_decode_ms": median_ms(read_decode),
        "letterbox_ms": median_ms(letterbox),
        "post_ms": median_ms(post),
        "per_frame": kept,
    });
    println!("{report}");
    Ok(())
}
