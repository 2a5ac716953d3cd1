//! `skelfuse orient`: one IMU CSV in, its orientation per sample out.

use std::path::PathBuf;

use anyhow::{bail, Context, Result};
use clap::{Args as ClapArgs, ValueEnum};

use skelfuse::imu::median_rate_hz;
use skelfuse::orientation::{madgwick, vqf, FilterSettings, StepReport};
use skelfuse::results::quaternion_csv::write_quaternion_csv;
use skelfuse::session::imu_csv::read_imu_csv;

/// Estimate the orientation of one IMU (sensor to earth, z up; North-West-Up
/// with --mag) and write `time_s,qw,qx,qy,qz`, one row per input sample.
#[derive(ClapArgs)]
pub struct Args {
    /// IMU CSV in the session layout (time_s,acc_*,gyr_*[,mag_*]).
    imu_csv: PathBuf,
    /// Output CSV; written only when the whole run succeeds.
    #[arg(long)]
    out: PathBuf,
    #[arg(long, value_enum, default_value_t = Filter::Madgwick)]
    filter: Filter,
    /// Madgwick gain beta, rad/s.
    #[arg(long, default_value_t = 0.033)]
    beta: f64,
    /// Use the magnetometer columns (MARG / 9D).
    #[arg(long)]
    mag: bool,
    /// Nominal sampling rate for VQF, Hz; default: from the median time step.
    #[arg(long)]
    rate_hz: Option<f64>,
    /// Longest step the gyro integration bridges, seconds.
    #[arg(long, default_value_t = 0.25)]
    max_gap_s: f64,
}

#[derive(Clone, Copy, ValueEnum)]
enum Filter {
    Madgwick,
    Vqf,
}

pub fn run(args: Args) -> Result<()> {
    if !(args.beta.is_finite() && args.beta >= 0.0) {
        bail!("--beta must be a finite number ≥ 0, got {}", args.beta);
    }
    if !(args.max_gap_s.is_finite() && args.max_gap_s > 0.0) {
        bail!("--max-gap-s must be > 0, got {}", args.max_gap_s);
    }
    let series = read_imu_csv(&args.imu_csv)?;
    if args.mag && !series.has_mag() {
        bail!(
            "{}: --mag asks for the magnetometer, but the file has no mag_x,mag_y,mag_z columns",
            args.imu_csv.display()
        );
    }
    let settings = match args.filter {
        Filter::Madgwick => FilterSettings::Madgwick(madgwick::Settings {
            beta: args.beta,
            use_magnetometer: args.mag,
            max_gap_s: args.max_gap_s,
            initial: None,
        }),
        Filter::Vqf => {
            let rate_hz = match args.rate_hz {
                Some(r) if r.is_finite() && r > 0.0 => r,
                Some(r) => bail!("--rate-hz must be > 0, got {r}"),
                None => median_rate_hz(&series.samples).with_context(|| {
                    format!(
                        "{}: too few samples to tell the sampling rate",
                        args.imu_csv.display()
                    )
                })?,
            };
            let mut s = vqf::Settings::new(rate_hz);
            s.use_magnetometer = args.mag;
            s.max_gap_s = args.max_gap_s;
            FilterSettings::Vqf(s)
        }
    };
    let mut filter = settings.build();
    let mut tally = Tally::default();
    let mut rotations = Vec::with_capacity(series.samples.len());
    for (sample, mag) in series.with_mag() {
        tally.add(filter.update_with_mag(sample, mag.as_ref()));
        rotations.push(filter.quaternion());
    }
    let times: Vec<f64> = series.samples.iter().map(|s| s.time_s).collect();
    write_quaternion_csv(&args.out, &times, &rotations)?;
    eprintln!(
        "{}: {} samples -> {}{}",
        args.imu_csv.display(),
        series.samples.len(),
        args.out.display(),
        tally.describe()
    );
    Ok(())
}

/// Counts of what the filter noticed, for the user.
#[derive(Default)]
struct Tally {
    skipped: usize,
    gaps: usize,
    acc_ignored: usize,
    mag_ignored: usize,
}

impl Tally {
    fn add(&mut self, r: StepReport) {
        self.skipped += r.skipped as usize;
        self.gaps += r.gap_reset as usize;
        self.acc_ignored += r.acc_ignored as usize;
        self.mag_ignored += r.mag_ignored as usize;
    }

    fn describe(&self) -> String {
        let parts: Vec<String> = [
            (self.skipped, "skipped (non-finite gyro)"),
            (self.gaps, "gaps longer than --max-gap-s"),
            (self.acc_ignored, "without a usable accelerometer"),
            (self.mag_ignored, "without a usable magnetometer"),
        ]
        .iter()
        .filter(|(n, _)| *n > 0)
        .map(|(n, what)| format!("{n} {what}"))
        .collect();
        if parts.is_empty() {
            String::new()
        } else {
            format!(" ({})", parts.join(", "))
        }
    }
}
