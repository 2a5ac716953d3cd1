//! Device bridges: a device's own live stream turned into the protocol's
//! lines. x-IMU3 devices send over UDP, each to its own port (as the x-IMU3
//! GUI sets them up), ASCII or binary messages
//! (`skelfuse_io::devices::ximu3_stream` decodes them); each device's
//! datagrams are read by its own thread and their inertial samples
//! forwarded, a line each, as they come.

use std::io::{self, Write};
use std::net::UdpSocket;
use std::sync::mpsc::{channel, RecvTimeoutError, Sender};
use std::time::{Duration, Instant};

use skelfuse_core::imu::ImuSample;
use skelfuse_io::devices::ximu3_stream::{decode, split_messages, DataMessage};

use crate::protocol::{push_line, Message};
use crate::run::Console;

/// A message that could not be decoded is said up to this many times.
const REPORTED: usize = 10;

/// What a bridge forwarded, when its devices went quiet.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Forwarded {
    /// Inertial samples sent, per device (in the order given).
    pub samples: Vec<usize>,
    /// Messages that were not inertial samples, left out.
    pub other: usize,
    /// Messages that could not be decoded.
    pub unreadable: usize,
}

/// A decoded inertial sample, or a message that could not be read, by
/// device.
enum Received {
    Sample(usize, ImuSample),
    Other,
    Bad(usize, String),
}

/// Forwards every x-IMU3 device's inertial samples (`devices`: its socket
/// and its sensor's manifest name) to `out` as protocol lines, until no
/// message has come for `idle` after the first; undecodable messages are
/// said to `console`.
pub fn forward_ximu3(
    devices: Vec<(UdpSocket, String)>,
    out: &mut dyn Write,
    idle: Duration,
    console: &dyn Console,
) -> io::Result<Forwarded> {
    let (tx, rx) = channel();
    let mut names = Vec::new();
    for (index, (socket, name)) in devices.into_iter().enumerate() {
        names.push(name);
        let tx = tx.clone();
        std::thread::spawn(move || receive(&socket, index, &tx));
    }
    drop(tx);
    let mut forwarded = Forwarded {
        samples: vec![0; names.len()],
        other: 0,
        unreadable: 0,
    };
    let mut started: Option<Instant> = None;
    let mut line = String::with_capacity(128);
    loop {
        let wait = match started {
            Some(_) => idle,
            None => Duration::from_secs(3600),
        };
        let received = match rx.recv_timeout(wait) {
            Ok(r) => r,
            Err(RecvTimeoutError::Timeout | RecvTimeoutError::Disconnected) => break,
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
                        mag: None,
                    },
                );
                out.write_all(line.as_bytes())?;
                forwarded.samples[device] += 1;
            }
            Received::Other => forwarded.other += 1,
            Received::Bad(device, why) => {
                forwarded.unreadable += 1;
                if forwarded.unreadable <= REPORTED {
                    console.warn(&format!("{}: {why}", names[device]));
                }
            }
        }
        // Lines leave at once: the engine waits for every sensor.
        out.flush()?;
    }
    out.flush()?;
    Ok(forwarded)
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
