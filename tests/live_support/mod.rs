//! Scoring the live engine's frames against a session's reference, for the
//! live tests.

#![allow(dead_code)]

use skelfuse::angles::FLEXION_COLUMNS;
use skelfuse::eval::angles::{score_column, ScoreOptions};
use skelfuse::live::engine::FusedFrame;
use skelfuse::pipeline::FuseOutput;
use skelfuse::session::Session;

/// Flexion RMSE per joint (`FLEXION_COLUMNS` order) over `motion`, of
/// `columns` at `times`, degrees.
pub fn flexion_rmse(
    session: &Session,
    motion: (f64, f64),
    times: &[f64],
    columns: [&[f64]; 4],
) -> [f64; 4] {
    let reference = session.reference.as_ref().expect("reference angles");
    let options = ScoreOptions {
        interval: Some(motion),
        ..ScoreOptions::default()
    };
    std::array::from_fn(|k| {
        let (name, _) = FLEXION_COLUMNS[k];
        let truth = reference.column(name).expect("reference column");
        score_column(
            name,
            (times, columns[k]),
            (&reference.time_s, truth),
            &options,
        )
        .rmse_deg
    })
}

/// The same for the engine's frames.
pub fn frames_rmse(session: &Session, motion: (f64, f64), frames: &[FusedFrame]) -> [f64; 4] {
    let times: Vec<f64> = frames.iter().map(|f| f.time_s).collect();
    let columns: [Vec<f64>; 4] =
        std::array::from_fn(|k| frames.iter().map(|f| f.angles.flexion_deg[k]).collect());
    flexion_rmse(
        session,
        motion,
        &times,
        std::array::from_fn(|k| columns[k].as_slice()),
    )
}

/// The same for offline `fuse`'s angles.
pub fn offline_rmse(session: &Session, output: &FuseOutput) -> [f64; 4] {
    let columns: [&[f64]; 4] = std::array::from_fn(|k| {
        output
            .angles
            .column(FLEXION_COLUMNS[k].0)
            .expect("fused column")
    });
    flexion_rmse(session, output.motion_s, &output.angles.time_s, columns)
}

pub fn mean(v: &[f64; 4]) -> f64 {
    v.iter().sum::<f64>() / 4.0
}
