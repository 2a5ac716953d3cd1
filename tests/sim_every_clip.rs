//! `skelfuse simulate` on every motion-capture file of ../shared/data/mocap
//! (BVH in two unit systems, ASF/AMC): each gives a session that the reader
//! reads back with nine sensors, a Kinect stream and a reference. Needs
//! ../shared; skips with a message without it.

use std::path::PathBuf;
use std::process::Command;

use skelfuse::session::{read_session, shared_data_dir, skip_without_shared};

#[test]
fn sim_simulate_runs_on_every_shared_clip() {
    let Some(shared) = shared_data_dir() else {
        skip_without_shared("../shared not found (set SKELFUSE_SHARED)");
        return;
    };
    let cmu = shared.join("data/mocap/cmu");
    let clips: [(&str, Option<&str>); 5] = [
        ("131_01.bvh", None),
        ("131_03.bvh", None),
        ("01_01.bvh", None),
        ("01_01.amc", Some("01.asf")),
        ("11_01.amc", Some("11.asf")),
    ];
    let dir = tempfile::tempdir().unwrap();
    for (motion, asf) in clips {
        let out: PathBuf = dir.path().join(motion.replace('.', "_"));
        let mut command = Command::new(env!("CARGO_BIN_EXE_skelfuse"));
        command
            .args(["simulate", "--seed", "3", "--duration", "6", "--motion"])
            .arg(cmu.join(motion))
            .arg("--out")
            .arg(&out);
        if let Some(asf) = asf {
            command.arg("--asf").arg(cmu.join(asf));
        }
        let run = command.output().expect("run skelfuse");
        assert!(
            run.status.success(),
            "{motion}: {}",
            String::from_utf8_lossy(&run.stderr)
        );
        let session = read_session(&out).unwrap_or_else(|e| panic!("{motion}: {e}"));
        assert_eq!(session.imus.len(), 9, "{motion}");
        assert!(
            session.kinect.len() > 300,
            "{motion}: {} frames",
            session.kinect.len()
        );
        assert!(session.reference.is_some(), "{motion}");
        assert!(
            out.with_extension("truth").join("truth.json").exists(),
            "{motion}"
        );
    }
}
