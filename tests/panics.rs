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

/// Set in the copy of this test binary that
/// `any_other_panic_is_one_line_without_a_backtrace` starts.
const CHILD: &str = "SKELFUSE_PANICS_CHILD";

#[test]
fn a_child_that_panics_under_the_one_line_hook() {
    if std::env::var_os(CHILD).is_none() {
        return;
    }
    skelfuse::panics::install_one_line_hook();
    // A dependency's panic on a file is still caught quietly under it.
    let e = parse_c3d(&header_with(2, [0xFF, 0xFF]), "bad.c3d").expect_err("malformed");
    eprintln!("{e}");
    panic!("a bug's panic");
}

#[test]
fn any_other_panic_is_one_line_without_a_backtrace() {
    if std::env::var_os(CHILD).is_some() {
        return;
    }
    // This binary again, running only the child above, as `skelfuse`
    // runs: the hook installed, RUST_BACKTRACE unset.
    let run = |backtrace: Option<&str>| {
        let mut command = std::process::Command::new(std::env::current_exe().expect("exe"));
        command
            .args([
                "--exact",
                "a_child_that_panics_under_the_one_line_hook",
                "--nocapture",
                "--test-threads=1",
            ])
            .env(CHILD, "1");
        match backtrace {
            Some(v) => command.env("RUST_BACKTRACE", v),
            None => command.env_remove("RUST_BACKTRACE"),
        };
        let out = command.output().expect("run the child");
        assert!(!out.status.success(), "the child panicked");
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let stderr = run(None);
    let lines: Vec<&str> = stderr.lines().collect();
    assert_eq!(lines.len(), 2, "{stderr}");
    assert!(lines[0].starts_with("bad.c3d: "), "{stderr}");
    assert!(
        lines[1].starts_with("error: internal fault at tests/panics.rs:")
            && lines[1].contains(": a bug's panic (a bug in skelfuse"),
        "{stderr}"
    );
    for noise in ["panicked at", "backtrace", "RUST_BACKTRACE"] {
        assert!(!stderr.contains(noise), "{noise}: {stderr}");
    }
    // Asked for, the backtrace is Rust's own.
    let asked = run(Some("1"));
    assert!(asked.contains("panicked at"), "{asked}");
    assert!(!asked.contains("internal fault"), "{asked}");
}
