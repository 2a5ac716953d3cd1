#![no_main]
//! session.toml: any text is a manifest or an error naming the file.

use libfuzzer_sys::fuzz_target;
use skelfuse::session::manifest::parse_manifest;

fuzz_target!(|text: &str| {
    let _ = parse_manifest(text, "session.toml");
});
