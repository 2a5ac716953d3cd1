#![no_main]
//! reference.csv from any bytes.

use libfuzzer_sys::fuzz_target;
use skelfuse::session::reference_csv::read_reference_csv_from_reader;

fuzz_target!(|data: &[u8]| {
    let _ = read_reference_csv_from_reader(data, "reference.csv");
});
