use crate::sim::*;
use std::time::Instant;

fn clips() -> Vec<(&'static str, clip::MotionClip)> {
    let base = "/work/shared/data/mocap/cmu/";
    vec![
        (
            "131_01",
            crate::formats::bvh::read_bvh(format!("{base}131_01.bvh")).unwrap(),
        ),
        (
            "11_01",
            crate::formats::asf_amc::read_asf_amc(
                format!("{base}11.asf"),
                format!("{base}11_01.amc"),
            )
            .unwrap(),
        ),
        (
            "01_01",
            crate::formats::bvh::read_bvh(format!("{base}01_01.bvh")).unwrap(),
        ),
    ]
}

#[test]
#[ignore]
fn scratch() {
    let preset: Preset = std::env::var("PRESET")
        .unwrap_or("realistic".into())
        .parse()
        .unwrap();
    for (name, clip) in &clips() {
        let settings = SimSettings {
            seed: 3,
            preset,
            ..SimSettings::default()
        };
        let out = std::path::PathBuf::from(format!("/tmp/simscratch/{name}"));
        let t = Instant::now();
        let info = write_session(clip, &settings, &out, &|_| {}).unwrap();
        println!("{name}: written in {:?}", t.elapsed());
        let session = crate::session::read_session(&out).unwrap();
        let output = crate::pipeline::fuse(
            &session,
            &crate::pipeline::FuseOptions::default(),
            &mut |_| {},
        )
        .unwrap();
        let reference = crate::eval::angles::AngleSeries::from(session.reference.clone().unwrap());
        let opts = crate::eval::angles::ScoreOptions {
            interval: Some(output.motion_s),
            ..Default::default()
        };
        let f = crate::eval::angles::score(
            &output.angles,
            &reference,
            &crate::session::REFERENCE_COLUMNS,
            &opts,
        )
        .unwrap();
        let k = crate::eval::angles::score(
            &output.kinect_angles,
            &reference,
            &crate::session::REFERENCE_COLUMNS,
            &opts,
        )
        .unwrap();
        for (a, b) in f.iter().zip(&k) {
            println!(
                "   {:28} fused {:6.2} ({:.3})  kinect {:6.2} ({:.3})",
                a.column, a.rmse_deg, a.pearson_c, b.rmse_deg, b.pearson_c
            );
        }
        println!("   landings truth {:?}", info.landings_session_s);
        println!("   landings found {:?}", output.sync.landings_session_s);
        for (heading, lines) in &output.notes {
            if heading.starts_with("Sync")
                || heading.starts_with("Bone")
                || heading.starts_with("Ref")
            {
                for l in lines {
                    println!("   {l}");
                }
            }
        }
        for (n, c) in &info.clocks {
            println!("   clock {n}: {c:?}");
        }
    }
}

#[test]
#[ignore]
fn landings() {
    let preset: Preset = std::env::var("PRESET")
        .unwrap_or("realistic".into())
        .parse()
        .unwrap();
    let (_, clip) = clips().remove(1);
    let settings = SimSettings {
        seed: 3,
        preset,
        ..SimSettings::default()
    };
    let sim = simulate(&clip, &settings).unwrap();
    let info = &sim.truth.info;
    for rec in &sim.session.imus {
        let c = info.clocks[&rec.name];
        let l = crate::sync::imu_landing::landing_candidates(
            &rec.series.samples,
            None,
            &Default::default(),
        )
        .unwrap();
        let errs: Vec<String> = l
            .iter()
            .map(|x| {
                let t = c.true_of(x.time_s);
                let best = info.landings_true_s.iter().map(|tl| t - tl).fold(
                    f64::INFINITY,
                    |a: f64, b| if b.abs() < a.abs() { b } else { a },
                );
                format!("{:+.2}ms/{:.1}g", best * 1e3, x.peak_acc / 9.81)
            })
            .collect();
        println!("{} {}", rec.name, errs.join(" "));
    }
}

#[test]
#[ignore]
fn onset() {
    let (_, clip) = clips().remove(1);
    let settings = SimSettings {
        seed: 3,
        preset: Preset::Clean,
        ..SimSettings::default()
    };
    let sim = Simulator::new(&clip, &settings).unwrap();
    let sc = &sim.scenario;
    let tl = sc.landings()[0];
    for i in [0usize, 7] {
        println!("sensor {}", SENSORS[i].0);
        let mut t = tl - 0.012;
        while t < tl + 0.02 {
            let (_, f) = imu_model::kinematics(sc, i, t);
            let (c, a) = sc.jumps[0].profile(t);
            println!(
                "  {:+.2} ms |f| {:.3} g   c {:.5} a {:.5}",
                (t - tl) * 1e3,
                f.norm() / 9.80665,
                c,
                a
            );
            t += 0.001;
        }
    }
}

#[test]
#[ignore]
fn long() {
    let d: f64 = std::env::var("DUR")
        .unwrap_or("600".into())
        .parse()
        .unwrap();
    let (_, clip) = clips().remove(0);
    let settings = SimSettings {
        seed: 5,
        duration_s: Some(d),
        ..SimSettings::default()
    };
    let t = Instant::now();
    let sim = Simulator::new(&clip, &settings).unwrap();
    println!("prepared in {:?}, units {}", t.elapsed(), sim.work_units());
    let n = std::sync::atomic::AtomicU64::new(0);
    let info = write_session(
        &clip,
        &settings,
        std::path::Path::new("/tmp/simlong/s"),
        &|k| {
            n.fetch_add(k, std::sync::atomic::Ordering::Relaxed);
        },
    )
    .unwrap();
    println!(
        "written in {:?}; rows {}; motion {}",
        t.elapsed(),
        n.into_inner(),
        info.motion
    );
}
