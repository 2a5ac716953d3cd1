#![no_main]
//! The input as an ASF skeleton (posed at rest: one frame of zeros), and
//! as an AMC motion of the bundled CMU subject 11, posed.

use std::sync::OnceLock;

use libfuzzer_sys::fuzz_target;
use skelfuse::mocap::asf_amc::{
    asf_amc_clip, parse_amc, parse_asf, AmcMotion, AsfSkeleton, Units, CMU_FRAME_TIME_S,
};

const ASF: &str = include_str!("../../assets/mocap/11.asf");

/// Parsed once: the AMC half is what is fuzzed.
fn subject_11() -> Option<&'static AsfSkeleton> {
    static SKELETON: OnceLock<Option<AsfSkeleton>> = OnceLock::new();
    SKELETON
        .get_or_init(|| parse_asf(ASF, "11.asf").ok())
        .as_ref()
}

fuzz_target!(|text: &str| {
    if let Ok(skeleton) = parse_asf(text, "fuzz.asf") {
        let rest = AmcMotion {
            source: "rest".into(),
            frame_numbers: vec![1],
            values: vec![skeleton
                .joints
                .iter()
                .map(|j| vec![0.0; j.dof.len()])
                .collect()],
        };
        let _ = asf_amc_clip(&skeleton, &rest, Units::Detect, CMU_FRAME_TIME_S);
    }
    let Some(skeleton) = subject_11() else {
        return;
    };
    if let Ok(motion) = parse_amc(text, "fuzz.amc", skeleton) {
        let _ = asf_amc_clip(skeleton, &motion, Units::Detect, CMU_FRAME_TIME_S);
    }
});
