//! The runtime-table loader (`runtime.json`) on any text: tables that load
//! serialise and load back equal, and drive a tracker through a stream of
//! detections without a panic.
#![no_main]

use asmc::runtime::tables::RuntimeTables;
use asmc::runtime::tracker::Tracker;
use libfuzzer_sys::fuzz_target;
use std::sync::Arc;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else {
        return;
    };
    let Ok(tables) = RuntimeTables::from_json(text) else {
        return;
    };
    let again = RuntimeTables::from_json(&tables.to_json()).expect("written tables load");
    assert_eq!(again, tables);
    let n = tables.num_classes();
    let mut tracker = Tracker::new(Arc::new(tables), None, None);
    let _ = tracker.prev_state_one_hot();
    // Classes from the input's bytes, one past the end included (the
    // tracker must ignore it), and gaps without a detection.
    for (i, &b) in data.iter().take(256).enumerate() {
        let class = b as usize % (n + 2);
        let detection = (class <= n).then_some((class, 0.9));
        let _ = tracker.step(detection, i as f64 * 33.3);
    }
});
