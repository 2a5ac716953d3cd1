#![no_main]
//! BVH text, posed in the file's own units and with detection.

use libfuzzer_sys::fuzz_target;
use skelfuse::mocap::bvh::{parse_bvh, Units};

fuzz_target!(|text: &str| {
    let _ = parse_bvh(text, "fuzz.bvh", Units::Detect);
});
