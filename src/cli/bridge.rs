//! `skelfuse bridge`: a device's live stream turned into `skelfuse live`'s
//! protocol. `bridge ximu3`: x-IMU3 devices sending over UDP (each to its
//! own port, as the x-IMU3 GUI sets them up), ASCII or binary.

use std::io::{BufWriter, Write};
use std::net::UdpSocket;
use std::sync::mpsc::{channel, RecvTimeoutError, Sender};
use std::time::{Duration, Instant};

use anyhow::{bail, Context, Result};
use clap::{Args as ClapArgs, Subcommand};

use skelfuse::devices::ximu3_stream::{decode, split_messages, DataMessage};
use skelfuse::imu::ImuSample;
use skelfuse::live::protocol::{push_line, Message};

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

/// A decoded inertial sample, or a message that could not be read, by
/// device.
enum Received {
    Sample(usize, ImuSample),
    Other,
    Bad(usize, String),
}

/// A message that could not be decoded is reported up to this many times.
const REPORTED: usize = 10;

fn ximu3(args: Ximu3Args) -> Result<()> {
    if !(args.idle_s.is_finite() && args.idle_s > 0.0) {
        bail!("--idle-s must be > 0, got {}", args.idle_s);
    }
    let mut names = Vec::new();
    let (tx, rx) = channel();
    for spec in &args.devices {
        let Some((addr, name)) = spec.rsplit_once('=') else {
            bail!("--device {spec:?}: expected ADDR=NAME, e.g. 0.0.0.0:9001=RS");
        };
        if name.is_empty() || name.contains(',') {
            bail!("--device {spec:?}: the sensor name must be the manifest's, without commas");
        }
        let socket = UdpSocket::bind(addr).with_context(|| format!("listening on {addr}"))?;
        println!("ximu3: {name} on {}", socket.local_addr()?);
        let index = names.len();
        names.push(name.to_string());
        let tx = tx.clone();
        std::thread::spawn(move || receive(&socket, index, &tx));
    }
    drop(tx);
    let stream = args.auth.connect(&args.to)?;
    let mut out = BufWriter::new(stream);
    let mut forwarded = vec![0usize; names.len()];
    let (mut other, mut bad) = (0usize, 0usize);
    let idle = Duration::from_secs_f64(args.idle_s);
    let mut started: Option<Instant> = None;
    let mut line = String::with_capacity(128);
    loop {
        let received = match rx.recv_timeout(if started.is_some() {
            idle
        } else {
            Duration::from_secs(3600)
        }) {
            Ok(r) => r,
            Err(RecvTimeoutError::Timeout) => break,
            Err(RecvTimeoutError::Disconnected) => break,
        };
        started.get_or_insert_with(Instant::now);
        match received {
            Received::Sample(device, sample) => {
                line.clear();
                push_line(
                    &mut line,
                    &Message::Imu {
                        sensor: names[device].clone(),
                        sample,
                        has_mag: false,
                    },
                );
                out.write_all(line.as_bytes()).context("sending")?;
                forwarded[device] += 1;
            }
            Received::Other => other += 1,
            Received::Bad(device, why) => {
                bad += 1;
                if bad <= REPORTED {
                    eprintln!("{}: {why}", names[device]);
                }
            }
        }
        // Lines leave at once: the engine waits for every sensor.
        out.flush().context("sending")?;
    }
    out.flush().context("sending")?;
    let counts: Vec<String> = names
        .iter()
        .zip(&forwarded)
        .map(|(n, c)| format!("{n} {c}"))
        .collect();
    println!(
        "ximu3: forwarded {} inertial samples; {other} other messages left out, {bad} unreadable",
        counts.join(", ")
    );
    Ok(())
}

/// Datagrams of one device, decoded, until the receiver has gone.
fn receive(socket: &UdpSocket, device: usize, tx: &Sender<Received>) {
    let mut buffer = vec![0u8; 65_536];
    let mut pending: Vec<u8> = Vec::new();
    loop {
        let Ok(len) = socket.recv(&mut buffer) else {
            return;
        };
        // A message may in principle span datagrams: keep the unended rest.
        pending.extend_from_slice(&buffer[..len]);
        let (messages, rest) = split_messages(&pending);
        let decoded: Vec<Received> = messages
            .into_iter()
            .map(|m| match decode(m) {
                Ok(DataMessage::Inertial(sample)) => Received::Sample(device, sample),
                Ok(DataMessage::Other(_)) => Received::Other,
                Err(e) => Received::Bad(device, e.to_string()),
            })
            .collect();
        pending = rest.to_vec();
        for r in decoded {
            if tx.send(r).is_err() {
                return;
            }
        }
    }
}
