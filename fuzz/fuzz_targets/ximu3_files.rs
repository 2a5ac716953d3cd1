#![no_main]
//! An x-IMU3 logger's Inertial.csv and Quaternion.csv from any bytes.

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use skelfuse::devices::ximu3::{read_inertial_from_reader, read_quaternions_from_reader};

fuzz_target!(|data: &[u8]| {
    let _ = read_inertial_from_reader(data, Path::new("Inertial.csv"));
    let _ = read_quaternions_from_reader(data, Path::new("Quaternion.csv"));
});
