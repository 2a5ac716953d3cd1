//! What the benchmarks share: the bundled clip (CMU 11_01, a kick)
//! simulated into a session folder.

use std::path::Path;

use skelfuse::mocap::asf_amc::{read_asf_amc_with, Units, CMU_FRAME_TIME_S};
use skelfuse::sim::{write_session, Preset, SimSettings};

/// The bundled kick simulated into `dir` with `preset` and `seed`, its
/// motion looped to `duration_s`.
pub fn simulate_kick(dir: &Path, preset: Preset, seed: u64, duration_s: f64) {
    let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("assets/mocap");
    let clip = read_asf_amc_with(
        root.join("11.asf"),
        root.join("11_01.amc"),
        Units::Detect,
        CMU_FRAME_TIME_S,
    )
    .expect("bundled clip");
    let settings = SimSettings {
        preset,
        seed,
        duration_s: Some(duration_s),
        ..SimSettings::default()
    };
    write_session(&clip, &settings, dir, &|_| {}).expect("simulated session");
}
