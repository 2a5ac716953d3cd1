//! `skelfuse import`: a device's own export into the session's IMU CSV
//! format (and the device's own orientation into the quaternion CSV that
//! `orient` writes, so `eval-orientation` can compare our filters with the
//! vendor's), or a depth camera's body tracking into the session's
//! kinect.csv.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::{Args as ClapArgs, Subcommand};

use skelfuse::devices::azure_kinect::read_azure_kinect_json;
use skelfuse::devices::ximu3::read_ximu3_log;
use skelfuse::devices::xsens::read_xsens_txt;
use skelfuse::devices::DeviceRecording;
use skelfuse::imu::median_rate_hz;
use skelfuse::session::writer::write_kinect_csv;
use skelfuse::session::KINECT_FILE;

/// Convert a device's export into the session format: IMU CSV files, or a camera's kinect.csv.
#[derive(ClapArgs)]
pub struct Args {
    #[command(subcommand)]
    device: Device,
    /// Output folder: `<device>.csv` (time_s,acc_*,gyr_*: s, m/s², rad/s)
    /// and, where the export has the device's own orientation,
    /// `<device>.orientation.csv` (time_s,qw,qx,qy,qz, sensor → the device's
    /// earth frame); for a camera, `kinect.csv`.
    #[arg(long, global = true)]
    out: Option<PathBuf>,
}

#[derive(Subcommand)]
enum Device {
    /// An x-IMU3 log folder (one subfolder per device, with Inertial.csv).
    Ximu3 {
        /// The log folder.
        log: PathBuf,
    },
    /// Xsens MT Manager text exports (.txt, tab separated, with Gyr_*).
    Xsens {
        /// One or more exported files.
        #[arg(required = true)]
        files: Vec<PathBuf>,
    },
    /// Azure Kinect body tracking, the Body Tracking SDK offline processor's
    /// JSON: written as OUT/kinect.csv (the session's camera file).
    AzureKinect {
        /// The processor's output (.json).
        file: PathBuf,
        /// The body to read (its body_id); default: the one tracked in the
        /// most frames.
        #[arg(long)]
        body: Option<u32>,
    },
}

pub fn run(args: Args) -> Result<()> {
    let out = args
        .out
        .context("--out is required: the folder the converted files go into")?;
    // Everything is read before anything is written: a bad file leaves no
    // partial import behind.
    let devices: Vec<DeviceRecording> = match &args.device {
        Device::Ximu3 { log } => read_ximu3_log(log)?,
        Device::Xsens { files } => files
            .iter()
            .map(|f| read_xsens_txt(f))
            .collect::<Result<_, _>>()?,
        Device::AzureKinect { file, body } => return import_azure_kinect(file, *body, &out),
    };
    let mut names: Vec<&str> = devices.iter().map(|d| d.name.as_str()).collect();
    names.sort_unstable();
    if let Some(w) = names.windows(2).find(|w| w[0] == w[1]) {
        anyhow::bail!(
            "two devices are both named '{}': their files would overwrite each other",
            w[0]
        );
    }
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    for device in &devices {
        let written = device.write_to(&out)?;
        println!("{}", summary(device, written.len() > 1));
    }
    eprintln!("{} device(s) -> {}", devices.len(), out.display());
    Ok(())
}

/// The camera's body track into OUT/kinect.csv, with what a user checks
/// before using it.
fn import_azure_kinect(file: &Path, body: Option<u32>, out: &Path) -> Result<()> {
    let track = read_azure_kinect_json(file, body)?;
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let target = out.join(KINECT_FILE);
    let span = match (track.frames.first(), track.frames.last()) {
        (Some(a), Some(b)) => b.time_s - a.time_s,
        _ => 0.0,
    };
    let count = track.frames.len();
    write_kinect_csv(&target, track.frames)
        .with_context(|| format!("writing {}", target.display()))?;
    let others: Vec<String> = track
        .bodies
        .iter()
        .filter(|(id, _)| **id != track.body_id)
        .map(|(id, n)| format!("{id} ({n} frames)"))
        .collect();
    println!(
        "body {}: {count} frames over {span:.1} s ({:.1} Hz), {} without it (tracking losses){}",
        track.body_id,
        if span > 0.0 {
            (count - 1) as f64 / span
        } else {
            0.0
        },
        track.frames_without_body,
        if others.is_empty() {
            String::new()
        } else {
            format!("; other bodies left out: {}", others.join(", "))
        }
    );
    eprintln!("-> {}", target.display());
    Ok(())
}

/// One line per device: what a user checks before using the recording.
fn summary(device: &DeviceRecording, with_orientation: bool) -> String {
    let samples = &device.series.samples;
    let span = device
        .series
        .time_span()
        .map_or(0.0, |(first, last)| last - first);
    let rate = median_rate_hz(samples).unwrap_or(f64::NAN);
    let expected = (span * rate).round() as usize + 1;
    let gaps = device.series.gap_count();
    format!(
        "{}: {} samples over {span:.1} s at {rate:.1} Hz ({} missing by the rate, {gaps} with empty fields){}",
        device.name,
        samples.len(),
        expected.saturating_sub(samples.len()),
        if with_orientation {
            format!("; the device's orientation (sensor → {})", device.earth.as_str().to_uppercase())
        } else {
            String::new()
        }
    )
}
