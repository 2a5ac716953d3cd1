#![no_main]
//! The live stream protocol, line by line.

use libfuzzer_sys::fuzz_target;
use skelfuse::live::protocol::parse_line;

fuzz_target!(|text: &str| {
    for (k, line) in text.split('\n').enumerate() {
        let _ = parse_line(line, k as u64 + 1);
    }
});
