#![no_main]
//! The Azure Kinect offline processor's JSON, default body and body 1.

use std::path::Path;

use libfuzzer_sys::fuzz_target;
use skelfuse::devices::azure_kinect::parse_azure_kinect_json;

fuzz_target!(|text: &str| {
    let _ = parse_azure_kinect_json(text, Path::new("fuzz.json"), None);
    let _ = parse_azure_kinect_json(text, Path::new("fuzz.json"), Some(1));
});
