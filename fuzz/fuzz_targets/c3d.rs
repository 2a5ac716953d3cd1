#![no_main]
//! C3D bytes (c3dio's parser behind the reader's own checks).

use libfuzzer_sys::fuzz_target;
use skelfuse::mocap::c3d::parse_c3d;

fuzz_target!(|data: &[u8]| {
    let _ = parse_c3d(data, "fuzz.c3d");
});
