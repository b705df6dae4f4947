//! The YOLO output decoder on arbitrary shapes, class counts, thresholds
//! and values (NaN and infinities included): never a panic, and what it
//! returns keeps its promises (at most `max_detections`, strongest first,
//! classes in range, scores above the threshold).
#![no_main]

use asmc::runtime::decode::{decode, DecodeScratch, PostprocessConfig};
use libfuzzer_sys::arbitrary::{Result, Unstructured};
use libfuzzer_sys::fuzz_target;

struct Case {
    data: Vec<f32>,
    shape: Vec<usize>,
    nc: usize,
    cfg: PostprocessConfig,
}

fn case(u: &mut Unstructured) -> Result<Case> {
    // Mostly plausible sizes, so that most inputs get past the shape
    // check; sometimes anything at all.
    let wild = u.ratio(1, 8)?;
    let nc = if wild {
        u.arbitrary()?
    } else {
        u.int_in_range(0..=12)?
    };
    let anchors: usize = u.int_in_range(0..=64)?;
    let shape = if wild {
        u.arbitrary()?
    } else if u.arbitrary()? {
        vec![1, nc + 4, anchors]
    } else {
        vec![1, anchors, nc + 4]
    };
    let cfg = PostprocessConfig {
        conf_threshold: u.arbitrary()?,
        iou_threshold: u.arbitrary()?,
        max_detections: u.int_in_range(0..=400)?,
        multi_label: u.arbitrary()?,
    };
    let mut data = Vec::new();
    while !u.is_empty() && data.len() < 1 << 16 {
        data.push(u.arbitrary()?);
    }
    Ok(Case {
        data,
        shape,
        nc,
        cfg,
    })
}

fuzz_target!(|bytes: &[u8]| {
    let Ok(c) = case(&mut Unstructured::new(bytes)) else {
        return;
    };
    let mut scratch = DecodeScratch::default();
    let Ok(found) = decode(&c.data, &c.shape, c.nc, &c.cfg, &mut scratch) else {
        return;
    };
    assert!(found.len() <= c.cfg.max_detections);
    for pair in found.windows(2) {
        assert!(pair[0].conf >= pair[1].conf, "not strongest first");
    }
    for d in &found {
        assert!(d.class < c.nc.max(1), "class {} of {}", d.class, c.nc);
        assert!(d.conf > c.cfg.conf_threshold);
    }
});
