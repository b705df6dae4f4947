//! Frame decoding as `asmc run` and `serve` do it: any bytes through the
//! PNG/JPEG decoder with its limits, then letterboxed into the network
//! input. The tensor has the input's size and values in 0..1, and a box
//! mapped back to the frame lies inside it.
#![no_main]

use asmc::runtime::frames::decode_frame;
use asmc::runtime::preprocess::{letterbox_into, BoxXyxy};
use libfuzzer_sys::fuzz_target;

const INPUT: (u32, u32) = (64, 48);

fuzz_target!(|data: &[u8]| {
    let Ok(img) = decode_frame(data) else {
        return;
    };
    let mut tensor = Vec::new();
    let lb = letterbox_into(&img, INPUT.0, INPUT.1, &mut tensor);
    assert_eq!(tensor.len(), 3 * (INPUT.0 * INPUT.1) as usize);
    assert!(
        tensor.iter().all(|v| (0.0..=1.0).contains(v)),
        "a value outside 0..1"
    );
    let all = BoxXyxy {
        x1: -10.0,
        y1: -10.0,
        x2: INPUT.0 as f32 + 10.0,
        y2: INPUT.1 as f32 + 10.0,
    };
    let b = lb.box_to_frame(&all);
    let (w, h) = (img.width() as f32, img.height() as f32);
    assert!(
        b.x1 >= 0.0 && b.y1 >= 0.0 && b.x2 <= w && b.y2 <= h,
        "{b:?} outside {w}x{h}"
    );
});
