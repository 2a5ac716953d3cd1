//! `skelfuse eval-orientation`: an estimated orientation file against an
//! optical ground truth, with the BROAD benchmark's error metrics.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::{Args as ClapArgs, ValueEnum};
use nalgebra::UnitQuaternion;

use skelfuse::eval::orientation::{orientation_errors, pair_by_row};
use skelfuse::orientation::vqf::enu_to_nwu;
use skelfuse::results::quaternion_csv::read_quaternion_csv;

/// Total, heading and inclination RMSE (degrees) over the truth's movement
/// phase. The estimate is sensor-to-earth in skelfuse's convention (North-
/// West-Up when a magnetometer was used); the truth is BROAD's (ENU).
#[derive(ClapArgs)]
pub struct Args {
    /// Estimated orientations: time_s,qw,qx,qy,qz (as `skelfuse orient` writes).
    estimate: PathBuf,
    /// Ground truth: time_s,qw,qx,qy,qz,movement (NaN where unknown).
    truth: PathBuf,
    /// Remove one constant heading offset first (for 6-axis filters, whose
    /// heading is unobservable).
    #[arg(long)]
    heading_align: bool,
    /// Earth frame of the estimate.
    #[arg(long, value_enum, default_value_t = Earth::Nwu)]
    estimate_earth: Earth,
    /// Largest difference, seconds, between the times of matched rows.
    #[arg(long, default_value_t = 1e-6)]
    time_tolerance_s: f64,
}

#[derive(Clone, Copy, ValueEnum)]
enum Earth {
    Nwu,
    Enu,
}

pub fn run(args: Args) -> Result<()> {
    let estimate = read_quaternion_csv(&args.estimate)?;
    let truth = read_quaternion_csv(&args.truth)?;
    if truth.movement.is_empty() {
        bail!(
            "{}: the truth needs a movement column (time_s,qw,qx,qy,qz,movement)",
            args.truth.display()
        );
    }
    let to_enu = match args.estimate_earth {
        Earth::Nwu => enu_to_nwu().inverse(),
        Earth::Enu => UnitQuaternion::identity(),
    };
    let paired = pair_by_row(
        (&estimate.time_s, &estimate.rotation),
        (&truth.time_s, &truth.rotation),
        &truth.movement,
        to_enu,
        args.time_tolerance_s,
    )
    .with_context(|| {
        format!(
            "pairing {} with {} (data row 0 is line 2)",
            args.estimate.display(),
            args.truth.display()
        )
    })?;
    let Some(errors) = orientation_errors(&paired, args.heading_align) else {
        bail!(
            "{}: no movement sample with a known truth",
            args.truth.display()
        );
    };
    println!("samples {}", errors.samples);
    println!(
        "RMSE deg  total {:.2}  heading {:.2}  inclination {:.2}",
        errors.total_deg, errors.heading_deg, errors.inclination_deg
    );
    if args.heading_align {
        println!(
            "heading offset removed {:.2} deg",
            errors.heading_offset_deg
        );
    }
    Ok(())
}
