#![no_main]
//! x-IMU3 live messages (ASCII and binary) from any bytes.

use libfuzzer_sys::fuzz_target;
use skelfuse::devices::ximu3_stream::{decode, split_messages};

fuzz_target!(|data: &[u8]| {
    let (messages, rest) = split_messages(data);
    for m in messages {
        let _ = decode(m);
    }
    let _ = decode(rest);
});
