//! One inference of a model on a given tensor, printed raw: how the
//! training tests check that the runtime's backends compute what PyTorch
//! computed for the same image and previous state.
//!
//! ```text
//! target/debug/examples/raw_output --backend tract|onnxruntime \
//!     --tables runtime.json --model model.onnx --image IMAGE.f32 [--prev K]
//! ```
//!
//! IMAGE.f32 holds the letterboxed NCHW image (`3 * height * width`
//! little-endian f32). `--prev K` feeds state K one-hot to a state-aware
//! model (default: no previous state, all zeros). Prints
//! `{"shape": [...], "data": [...]}`.

use asmc::runtime::backend::{Backend, BackendKind, Detector};
use asmc::runtime::tables::RuntimeTables;
use std::collections::BTreeMap;
use std::path::Path;

fn parse_args() -> Result<BTreeMap<String, String>, String> {
    let mut it = std::env::args().skip(1);
    let mut args = BTreeMap::new();
    while let Some(a) = it.next() {
        let key = a
            .strip_prefix("--")
            .ok_or_else(|| format!("unexpected argument `{a}`"))?
            .to_string();
        let value = it.next().ok_or_else(|| format!("--{key} needs a value"))?;
        args.insert(key, value);
    }
    Ok(args)
}

fn main() -> Result<(), String> {
    let args = parse_args()?;
    let need = |k: &str| args.get(k).ok_or_else(|| format!("--{k} is required"));
    let kind: BackendKind = need("backend")?.parse()?;
    let tables = RuntimeTables::load(Path::new(need("tables")?)).map_err(|e| e.to_string())?;
    let backend = Backend::init(kind).map_err(|e| e.to_string())?;
    let mut detector =
        Detector::load(backend, Path::new(need("model")?), &tables).map_err(|e| e.to_string())?;
    let bytes = std::fs::read(need("image")?).map_err(|e| e.to_string())?;
    let image: Vec<f32> = bytes
        .chunks_exact(4)
        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        .collect();
    let mut prev = vec![0.0f32; detector.io().prev_state_shape.iter().product()];
    if let Some(k) = args.get("prev") {
        let k: usize = k
            .parse()
            .map_err(|_| format!("--prev: `{k}` is not an index"))?;
        let states = prev.len();
        *prev
            .get_mut(k)
            .ok_or_else(|| format!("--prev {k}: the model has {states} states"))? = 1.0;
    }
    let out = detector.infer(&image, &prev).map_err(|e| e.to_string())?;
    let json = serde_json::json!({ "shape": out.shape, "data": out.data });
    println!("{json}");
    Ok(())
}
