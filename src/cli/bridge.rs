//! `skelfuse bridge`: a device's live stream turned into `skelfuse live`'s
//! protocol (`live::bridge`). `bridge ximu3`: x-IMU3 devices sending over
//! UDP, each to its own port.

use std::io::BufWriter;
use std::net::UdpSocket;
use std::time::Duration;

use anyhow::{bail, Context, Result};
use clap::{Args as ClapArgs, Subcommand};

use skelfuse::live::bridge::forward_ximu3;

#[derive(ClapArgs)]
pub struct Args {
    #[command(subcommand)]
    device: Device,
}

#[derive(Subcommand)]
enum Device {
    /// x-IMU3 over UDP: each `--device ADDR=NAME` is a local address a
    /// device sends to and the manifest's name of its sensor.
    Ximu3(Ximu3Args),
}

#[derive(ClapArgs)]
struct Ximu3Args {
    /// `ADDR=NAME`, e.g. `0.0.0.0:9001=RS` (port 0: any free one); repeat
    /// per device.
    #[arg(long = "device", required = true)]
    devices: Vec<String>,
    /// Where `skelfuse live` listens.
    #[arg(long)]
    to: String,
    /// Stop once no message has come for this long, s (after the first).
    #[arg(long, default_value_t = 10.0)]
    idle_s: f64,
    #[command(flatten)]
    auth: super::live::ClientAuth,
}

pub fn run(args: Args) -> Result<()> {
    match args.device {
        Device::Ximu3(args) => ximu3(args),
    }
}

fn ximu3(args: Ximu3Args) -> Result<()> {
    if !(args.idle_s.is_finite() && args.idle_s > 0.0) {
        bail!("--idle-s must be > 0, got {}", args.idle_s);
    }
    let mut devices = Vec::new();
    for spec in &args.devices {
        let Some((addr, name)) = spec.rsplit_once('=') else {
            bail!("--device {spec:?}: expected ADDR=NAME, e.g. 0.0.0.0:9001=RS");
        };
        if name.is_empty() || name.contains(',') {
            bail!("--device {spec:?}: the sensor name must be the manifest's, without commas");
        }
        let socket = UdpSocket::bind(addr).with_context(|| format!("listening on {addr}"))?;
        println!("ximu3: {name} on {}", socket.local_addr()?);
        devices.push((socket, name.to_string()));
    }
    let names: Vec<String> = devices.iter().map(|(_, n)| n.clone()).collect();
    let stream = args.auth.connect(&args.to)?;
    let mut out = BufWriter::new(stream);
    let idle = Duration::from_secs_f64(args.idle_s);
    let forwarded =
        forward_ximu3(devices, &mut out, idle, &super::live::Terminal).context("sending")?;
    let counts: Vec<String> = names
        .iter()
        .zip(&forwarded.samples)
        .map(|(n, c)| format!("{n} {c}"))
        .collect();
    println!(
        "ximu3: forwarded {} inertial samples; {} other messages left out, {} unreadable",
        counts.join(", "),
        forwarded.other,
        forwarded.unreadable
    );
    Ok(())
}
