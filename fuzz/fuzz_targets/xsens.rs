#![no_main]
//! An Xsens MT Manager text export from any bytes.

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use skelfuse::devices::xsens::read_xsens_from_reader;

fuzz_target!(|data: &[u8]| {
    let _ = read_xsens_from_reader(data, Path::new("MT_fuzz.txt"));
});
