#![no_main]
//! An IMU table (imu/<name>.csv) from any bytes.

use libfuzzer_sys::fuzz_target;
use skelfuse::session::imu_csv::read_imu_csv_from_reader;

fuzz_target!(|data: &[u8]| {
    let _ = read_imu_csv_from_reader(data, "imu/RS.csv");
});
