//! Orientation filter throughput on a real BROAD trial (the full trial from
//! ../shared when present, else the excerpt committed in tests/fixtures).
//!
//! `madgwick_6d/one_filter` is the baseline the other figures are ratios to:
//! the same samples through the MARG form and VQF, and nine copies of the
//! trial through `orient_session` as a session's nine sensors are (on one
//! core, and on all).

use std::path::{Path, PathBuf};

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};

use skelfuse::imu::ImuSample;
use skelfuse::orientation::madgwick::orient_session;
use skelfuse::orientation::madgwick::{self, Madgwick};
use skelfuse::orientation::vqf::{self, Vqf};
use skelfuse::orientation::OrientationFilter;
use skelfuse::session::imu_csv::read_imu_csv;
use skelfuse::session::ImuSeries;

fn trial() -> (PathBuf, ImuSeries) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let full = root.join("../shared/data/broad/07_undisturbed_fast_rotation_B/imu.csv");
    let path = if full.exists() {
        full
    } else {
        root.join("tests/fixtures/broad_excerpt/imu.csv")
    };
    let series = read_imu_csv(&path).expect("benchmark data readable");
    (path, series)
}

fn run<F: OrientationFilter>(filter: &mut F, samples: &[ImuSample]) -> f64 {
    let mut acc = 0.0;
    for s in samples {
        filter.update(s);
        acc += filter.quaternion().w;
    }
    acc
}

/// [`run`] with each sample's magnetometer reading beside it.
fn run_marg<F: OrientationFilter>(filter: &mut F, series: &ImuSeries) -> f64 {
    let mut acc = 0.0;
    for (s, mag) in series.with_mag() {
        filter.update_with_mag(s, mag.as_ref());
        acc += filter.quaternion().w;
    }
    acc
}

fn filters(c: &mut Criterion) {
    let (path, series) = trial();
    let samples = &series.samples;
    eprintln!(
        "benchmark data: {} ({} samples)",
        path.display(),
        samples.len()
    );
    let mut group = c.benchmark_group("orientation");
    group.throughput(Throughput::Elements(samples.len() as u64));
    group.sample_size(20);
    group.bench_function(BenchmarkId::new("madgwick_6d", "one_filter"), |b| {
        b.iter(|| run(&mut Madgwick::new(madgwick::Settings::default()), samples))
    });
    group.bench_function(BenchmarkId::new("madgwick_9d", "one_filter"), |b| {
        let settings = madgwick::Settings {
            beta: 0.041,
            use_magnetometer: true,
            ..madgwick::Settings::default()
        };
        b.iter(|| run_marg(&mut Madgwick::new(settings), &series))
    });
    group.bench_function(BenchmarkId::new("vqf_6d", "one_filter"), |b| {
        b.iter(|| run(&mut Vqf::new(vqf::Settings::new(285.714)), samples))
    });
    const SENSORS: usize = 9;
    let session: Vec<&[ImuSample]> = vec![&samples[..]; SENSORS];
    group.throughput(Throughput::Elements((samples.len() * SENSORS) as u64));
    let one_core = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .expect("thread pool");
    group.bench_function(
        BenchmarkId::new("madgwick_6d", "nine_in_lanes_one_core"),
        |b| {
            b.iter(|| {
                one_core.install(|| {
                    orient_session(madgwick::Settings::default(), session.iter().copied())
                })
            })
        },
    );
    group.bench_function(BenchmarkId::new("madgwick_6d", "nine_in_lanes"), |b| {
        b.iter(|| orient_session(madgwick::Settings::default(), session.iter().copied()))
    });
    group.finish();
}

criterion_group!(benches, filters);
criterion_main!(benches);
