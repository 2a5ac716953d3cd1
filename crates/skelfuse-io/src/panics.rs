//! Panics as errors. A reader must never crash on a file, yet a dependency
//! (the C3D parser) may still panic on a malformed one: [`catch_quietly`]
//! turns such a panic into the reader's error without printing it, and
//! [`install_one_line_hook`] makes any other panic of the command one
//! clear line instead of Rust's message and backtrace hint.

use std::cell::Cell;
use std::panic::{self, PanicHookInfo, UnwindSafe};
use std::sync::Once;

thread_local! {
    /// Set while this thread runs code whose panic its caller reports.
    static QUIET: Cell<bool> = const { Cell::new(false) };
}

static WRAP_HOOK: Once = Once::new();

/// Runs `f`; a panic in it comes back as its message, and no hook prints
/// it (other threads' panics still print as before).
pub fn catch_quietly<T>(f: impl FnOnce() -> T + UnwindSafe) -> Result<T, String> {
    WRAP_HOOK.call_once(|| {
        let previous = panic::take_hook();
        panic::set_hook(Box::new(move |info| {
            if !QUIET.with(Cell::get) {
                previous(info);
            }
        }));
    });
    let was = QUIET.with(|q| q.replace(true));
    let result = panic::catch_unwind(f);
    QUIET.with(|q| q.set(was));
    result.map_err(|payload| payload_text(payload.as_ref()))
}

/// For a binary: a panic prints one line saying what failed and where, the
/// backtrace only when `RUST_BACKTRACE` asks for it.
pub fn install_one_line_hook() {
    let default = panic::take_hook();
    panic::set_hook(Box::new(move |info| {
        if QUIET.with(Cell::get) {
            return;
        }
        if std::env::var_os("RUST_BACKTRACE").is_some_and(|v| v != "0") {
            default(info);
            return;
        }
        eprintln!("{}", one_line(info));
    }));
}

fn one_line(info: &PanicHookInfo<'_>) -> String {
    let place = info
        .location()
        .map(|l| format!("{}:{}", l.file(), l.line()))
        .unwrap_or_else(|| "an unknown place".into());
    panic_line(&payload_text(info.payload()), &place)
}

/// The line a panic prints.
pub fn panic_line(message: &str, place: &str) -> String {
    format!(
        "error: internal fault at {place}: {message} (a bug in skelfuse or a library it uses, \
         not in your input's format; please report it with the input)"
    )
}

fn payload_text(payload: &(dyn std::any::Any + Send)) -> String {
    payload
        .downcast_ref::<&str>()
        .map(|s| s.to_string())
        .or_else(|| payload.downcast_ref::<String>().cloned())
        .unwrap_or_else(|| "a panic without a message".into())
}
