//! Study scale: `skelfuse fuse` (the command, default outputs) on simulated
//! sessions of 1, 5, 20 and 60 minutes of motion (the bundled CMU kick,
//! realistic preset, seed 4, jumps at the start), each in its own process:
//! wall time, peak memory and the outputs' size, beside the baseline run in
//! the same command on the same samples (the nine-sensor Madgwick,
//! `orient_session`, in this process after reading the session).
//!
//! `cargo bench --bench scale` runs every size (several minutes: the
//! 60-minute session alone is 1.8 GB to simulate); `SKELFUSE_SCALE_MINUTES=1,5`
//! picks sizes. `SKELFUSE_SCALE_BEFORE=/path/to/skelfuse` also runs another
//! build of the command (an earlier version) on the same sessions, just
//! before this one, and adds its figures and the ratio of the two. The
//! table goes to stdout.

use std::path::Path;
use std::process::Command;
use std::time::Instant;

use skelfuse::orientation::madgwick::{self, orient_session};
use skelfuse::session::read_session;
use skelfuse::sim::Preset;
use support::simulate_kick;

mod support;

/// Wall seconds and peak resident memory (MB) of `skelfuse fuse` on `dir`.
// The child is reaped by wait4 (for its rusage), which clippy cannot see.
#[allow(clippy::zombie_processes)]
fn fuse_in_child(binary: &Path, dir: &Path, out: &Path) -> (f64, f64) {
    let start = Instant::now();
    let child = Command::new(binary)
        .arg("fuse")
        .arg(dir)
        .arg("--out")
        .arg(out)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .expect("skelfuse fuse");
    // wait4 rather than Child::wait: it gives this child's own peak memory.
    let mut status = 0;
    // SAFETY: rusage is plain data the call fills; the pid is our child's.
    let mut usage: libc::rusage = unsafe { std::mem::zeroed() };
    let pid = child.id() as libc::pid_t;
    // SAFETY: as above; status and usage outlive the call.
    let waited = unsafe { libc::wait4(pid, &mut status, 0, &mut usage) };
    let wall = start.elapsed().as_secs_f64();
    assert!(
        waited == pid && libc::WIFEXITED(status) && libc::WEXITSTATUS(status) == 0,
        "fuse failed on {}",
        dir.display()
    );
    (wall, usage.ru_maxrss as f64 / 1024.0)
}

fn folder_mb(dir: &Path) -> f64 {
    let bytes: u64 = std::fs::read_dir(dir)
        .expect("output folder")
        .filter_map(|e| e.ok()?.metadata().ok())
        .map(|m| m.len())
        .sum();
    bytes as f64 / 1e6
}

fn main() {
    // `cargo bench` passes `--bench`; a plain `cargo test` runs benches
    // with no argument only to check they start: then do nothing.
    if !std::env::args().any(|a| a == "--bench") {
        return;
    }
    let sizes: Vec<f64> = std::env::var("SKELFUSE_SCALE_MINUTES")
        .unwrap_or_else(|_| "1,5,20,60".into())
        .split(',')
        .filter_map(|s| s.trim().parse().ok())
        .collect();
    let ours = Path::new(env!("CARGO_BIN_EXE_skelfuse"));
    let before = std::env::var_os("SKELFUSE_SCALE_BEFORE").map(std::path::PathBuf::from);
    match before {
        Some(_) => {
            println!("| motion | IMU samples | `fuse` wall | peak memory | outputs | baseline (Madgwick, 9 sensors) | `fuse` / baseline | before: wall | before: peak memory | wall / before | memory / before |");
            println!("|---|---|---|---|---|---|---|---|---|---|---|");
        }
        None => {
            println!("| motion | IMU samples | `fuse` wall | peak memory | outputs | baseline (Madgwick, 9 sensors) | `fuse` / baseline |");
            println!("|---|---|---|---|---|---|---|");
        }
    }
    for minutes in sizes {
        let dir = tempfile::tempdir().expect("temp dir");
        let session_dir = dir.path().join("session");
        simulate_kick(&session_dir, Preset::Realistic, 4, minutes * 60.0);
        let session = read_session(&session_dir).expect("session");
        let recordings: Vec<&[_]> = session
            .imus
            .iter()
            .map(|r| r.series.samples.as_slice())
            .collect();
        let samples: usize = recordings.iter().map(|r| r.len()).sum();
        let start = Instant::now();
        let orientations =
            orient_session(madgwick::Settings::default(), recordings.iter().copied());
        let baseline = start.elapsed().as_secs_f64();
        std::hint::black_box(orientations);
        drop(session);
        let out = dir.path().join("out");
        // The earlier build first, its outputs removed before ours run, so
        // both write into the same empty folder on the same disk.
        let earlier = before.as_ref().map(|binary| {
            let figures = fuse_in_child(binary, &session_dir, &out);
            std::fs::remove_dir_all(&out).expect("remove the earlier outputs");
            figures
        });
        let (wall, peak_mb) = fuse_in_child(ours, &session_dir, &out);
        print!(
            "| {minutes} min | {samples} | {wall:.2} s | {peak_mb:.0} MB | {:.0} MB | {:.1} ms | {:.0}× |",
            folder_mb(&out),
            baseline * 1e3,
            wall / baseline
        );
        if let Some((before_wall, before_mb)) = earlier {
            print!(
                " {before_wall:.2} s | {before_mb:.0} MB | {:.2}× | {:.2}× |",
                wall / before_wall,
                peak_mb / before_mb
            );
        }
        println!();
    }
}
