//! Numbers into text, per number: what writing a long session's CSVs
//! costs at the least. The baseline is the standard library's `{}` into
//! the same line (what `results::numbers::push_shortest` reproduces byte
//! for byte); `{:.6}` beside `push_fixed6`. Values of the files' kinds:
//! angles in degrees for the shortest form, metres for the fixed one.

use std::fmt::Write as _;

use criterion::{criterion_group, criterion_main, Criterion, Throughput};

use skelfuse::results::numbers::{push_fixed6, push_shortest};

/// Measured-looking values: every bit of the mantissa in use, as computed
/// angles and positions have (seeded, so every run formats the same).
fn values(count: usize, scale: f64) -> Vec<f64> {
    let mut rng = skelfuse::rng::Rng::stream(7, "numbers bench");
    (0..count).map(|_| (rng.uniform() - 0.5) * scale).collect()
}

fn bench(c: &mut Criterion) {
    const COUNT: usize = 100_000;
    let degrees = values(COUNT, 240.0);
    let metres = values(COUNT, 4.0);
    let mut group = c.benchmark_group("numbers");
    group.throughput(Throughput::Elements(COUNT as u64));
    let mut line = String::with_capacity(COUNT * 24);
    let mut each = |name: &str, values: &[f64], push: &dyn Fn(&mut String, f64)| {
        group.bench_function(name, |b| {
            b.iter(|| {
                line.clear();
                for v in values {
                    push(&mut line, *v);
                    line.push(',');
                }
                line.len()
            })
        });
    };
    each("std_shortest (baseline)", &degrees, &|l, v| {
        let _ = write!(l, "{v}");
    });
    each("push_shortest", &degrees, &push_shortest);
    each("std_fixed6", &metres, &|l, v| {
        let _ = write!(l, "{v:.6}");
    });
    each("push_fixed6", &metres, &push_fixed6);
    group.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
