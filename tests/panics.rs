//! A dependency's panic on a malformed file is the reader's error, printed
//! by no panic hook; any other panic still reaches the hook. Its own test
//! binary: it sets the process's panic hook.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use skelfuse::mocap::c3d::parse_c3d;

/// A C3D header (parameters in block 2, the C3D key; one parameter block
/// of an Intel processor) with two header bytes set: c3dio trips on the
/// header alone.
fn header_with(at: usize, bytes: [u8; 2]) -> Vec<u8> {
    let mut file = vec![0u8; 4096];
    file[0] = 2;
    file[1] = 0x50;
    file[512 + 2] = 1;
    file[512 + 3] = 84;
    file[at..at + 2].copy_from_slice(&bytes);
    file
}

#[test]
fn a_parser_panic_is_an_error_and_prints_nothing() {
    let calls = Arc::new(AtomicUsize::new(0));
    let seen = Arc::clone(&calls);
    std::panic::set_hook(Box::new(move |_| {
        seen.fetch_add(1, Ordering::SeqCst);
    }));
    for (at, bytes) in [(2, [0xFF, 0xFF]), (16, [0, 0])] {
        let e = parse_c3d(&header_with(at, bytes), "bad.c3d")
            .expect_err("malformed")
            .to_string();
        assert!(e.starts_with("bad.c3d: "), "{e}");
        eprintln!("{e}");
    }
    assert_eq!(
        calls.load(Ordering::SeqCst),
        0,
        "a caught panic was printed"
    );
    let _ = std::panic::catch_unwind(|| panic!("not caught quietly"));
    assert_eq!(
        calls.load(Ordering::SeqCst),
        1,
        "other panics reach the hook"
    );
}
