//! What the clocks over the whole recording (`sync::motion`) cost on a
//! 20-minute session: the bundled clip (CMU 11_01 kick) simulated with the
//! realistic preset, 20 minutes of motion, jumps at the start only.
//!
//! `jump_sync` (the jumps alone) is the baseline; `jump_and_motion_sync`
//! is what `fuse` runs (`pipeline::synchronise_session`), and `fuse_full`
//! the whole of `fuse` in memory, against which the motion's share is
//! read: (jump_and_motion_sync - jump_sync) / fuse_full.

use criterion::{criterion_group, criterion_main, Criterion};

use skelfuse::pipeline::{fuse, sync_request, synchronise_session, FuseOptions};
use skelfuse::session::read_session;
use skelfuse::sim::Preset;
use support::simulate_kick;

mod support;
use skelfuse::sync::{synchronise, SyncSettings};

fn bench(c: &mut Criterion) {
    let dir = tempfile::tempdir().expect("temp dir");
    let session_dir = dir.path().join("twenty");
    simulate_kick(&session_dir, Preset::Realistic, 4, 1200.0);
    let session = read_session(&session_dir).expect("session");
    let mut group = c.benchmark_group("twenty_minutes");
    group.sample_size(10);
    group.bench_function("jump_sync", |b| {
        b.iter(|| synchronise(&sync_request(&session), &SyncSettings::default()).expect("sync"))
    });
    group.bench_function("jump_and_motion_sync", |b| {
        b.iter(|| synchronise_session(&session).expect("sync"))
    });
    group.bench_function("fuse_full", |b| {
        b.iter(|| fuse(&session, &FuseOptions::default(), &mut |_| {}).expect("fuse"))
    });
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
