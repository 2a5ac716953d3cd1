#![no_main]
//! kinect.csv from any bytes.

use libfuzzer_sys::fuzz_target;
use skelfuse::session::kinect_csv::read_kinect_csv_from_reader;

fuzz_target!(|data: &[u8]| {
    let _ = read_kinect_csv_from_reader(data, "kinect.csv");
});
