//! The x-IMU3's live data messages, as it streams them over UDP, TCP or
//! serial (x-IMU3 User Manual v0.11, section 8.2): the inertial message
//! becomes an [`ImuSample`] (µs → s, °/s → rad/s, g → m/s², as
//! [`crate::devices::ximu3`] reads the logger's Inertial.csv); the other messages
//! (quaternion, magnetometer, battery, notifications…) are recognised and
//! left out.
//!
//! - ASCII: comma-separated, ended by CR LF; the first value the message's
//!   letter (`I` for inertial), the second the timestamp in µs, then the
//!   arguments (gyroscope x, y, z, accelerometer x, y, z);
//! - binary: ended by LF; the first byte 0x80 plus that letter (0xC9), an
//!   unsigned 64-bit timestamp, then 32-bit floats, all little-endian, with
//!   SLIP-like byte stuffing so that LF appears only at the end.
//!
//! Written here rather than taken from x-io's `ximu3` crate: that crate
//! brings its connections (serial ports need the system's libudev headers,
//! which a lab machine or CI may lack) where only the decoding is wanted.

use nalgebra::Vector3;

use crate::devices::{MAX_ACC_G, MAX_GYRO_DPS};
use skelfuse_core::imu::ImuSample;
use skelfuse_core::sync::STANDARD_GRAVITY;

/// What one message was.
#[derive(Debug, Clone, PartialEq)]
pub enum DataMessage {
    /// An inertial message (`I`): time in s on the device's own clock, gyroscope in rad/s, accelerometer in m/s², sensor axes.
    Inertial(ImuSample),
    /// Another message type, by its letter (`Q`, `M`, `B`, `N`, …).
    Other(char),
}

/// A message that cannot be read.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum MessageError {
    /// An ASCII message that cannot be read (wrong number of values, a value that is not a number); the problem says which.
    #[error("x-IMU3 ASCII message {letter}: {problem}")]
    Ascii {
        /// The message's type letter.
        letter: char,
        /// What is wrong with it.
        problem: String,
    },
    /// A binary inertial message whose length after unstuffing is not 33 bytes.
    #[error("x-IMU3 binary inertial message: {len} bytes after unstuffing, expected 33")]
    BinaryLength {
        /// Its length after unstuffing, bytes.
        len: usize,
    },
    /// A binary message with an escape byte not followed by 0xDC or 0xDD.
    #[error("x-IMU3 binary message: an escape byte not followed by 0xDC or 0xDD")]
    BadEscape,
    /// An inertial value is not finite or beyond any sensor's range.
    #[error("x-IMU3 inertial message: {field} {value:e} {problem}")]
    Value {
        /// Which value, with its unit as the device sends it (e.g. `gyroscope x (°/s)`).
        field: &'static str,
        /// The value as sent, in °/s (gyroscope) or g (accelerometer).
        value: f64,
        /// What is wrong with it (not a number, beyond any sensor's range).
        problem: &'static str,
    },
    /// The message is empty.
    #[error("empty message")]
    Empty,
}

const END: u8 = 0x0A;
const ESC: u8 = 0xDB;
const ESC_END: u8 = 0xDC;
const ESC_ESC: u8 = 0xDD;
const INERTIAL: u8 = b'I';

/// Splits `bytes` (one datagram or a chunk of a stream) into messages, each
/// without its terminator; a trailing piece without one is returned as the
/// rest, to be completed by the next chunk.
pub fn split_messages(bytes: &[u8]) -> (Vec<&[u8]>, &[u8]) {
    let mut messages = Vec::new();
    let mut start = 0;
    for (i, &b) in bytes.iter().enumerate() {
        if b == END {
            let message = &bytes[start..i];
            // ASCII messages end with CR LF.
            let message = message.strip_suffix(b"\r").unwrap_or(message);
            if !message.is_empty() {
                messages.push(message);
            }
            start = i + 1;
        }
    }
    (messages, &bytes[start..])
}

/// One message without its terminator.
pub fn decode(message: &[u8]) -> Result<DataMessage, MessageError> {
    let &first = message.first().ok_or(MessageError::Empty)?;
    if first >= 0x80 {
        decode_binary(first - 0x80, &message[1..])
    } else {
        decode_ascii(message)
    }
}

fn decode_ascii(message: &[u8]) -> Result<DataMessage, MessageError> {
    let text = String::from_utf8_lossy(message);
    let mut fields = text.split(',');
    let letter = fields.next().and_then(|f| f.chars().next()).unwrap_or('?');
    if letter != INERTIAL as char {
        return Ok(DataMessage::Other(letter));
    }
    let fail = |problem: String| MessageError::Ascii { letter, problem };
    let values: Vec<&str> = fields.collect();
    if values.len() != 7 {
        return Err(fail(format!(
            "{} values after the letter, expected 7 (timestamp, gyroscope x y z, accelerometer x y z)",
            values.len()
        )));
    }
    let timestamp_us: u64 = values[0].trim().parse().map_err(|_| {
        fail(format!(
            "timestamp {:?} is not a whole number of µs",
            values[0]
        ))
    })?;
    let mut v = [0.0f64; 6];
    for (k, slot) in v.iter_mut().enumerate() {
        let field = values[k + 1].trim();
        *slot = field
            .parse()
            .map_err(|_| fail(format!("value {} {field:?} is not a number", k + 1)))?;
    }
    inertial(timestamp_us, v)
}

fn decode_binary(letter: u8, stuffed: &[u8]) -> Result<DataMessage, MessageError> {
    if letter != INERTIAL {
        return Ok(DataMessage::Other(letter as char));
    }
    let bytes = unstuff(stuffed)?;
    if bytes.len() != 8 + 6 * 4 {
        return Err(MessageError::BinaryLength {
            len: bytes.len() + 1,
        });
    }
    let mut stamp = [0u8; 8];
    stamp.copy_from_slice(&bytes[..8]);
    let timestamp_us = u64::from_le_bytes(stamp);
    let v: [f64; 6] = std::array::from_fn(|k| {
        let at = 8 + 4 * k;
        f32::from_le_bytes([bytes[at], bytes[at + 1], bytes[at + 2], bytes[at + 3]]) as f64
    });
    inertial(timestamp_us, v)
}

/// Undoes the byte stuffing (SLIP with END = LF).
fn unstuff(bytes: &[u8]) -> Result<Vec<u8>, MessageError> {
    let mut out = Vec::with_capacity(bytes.len());
    let mut iter = bytes.iter();
    while let Some(&b) = iter.next() {
        out.push(match b {
            ESC => match iter.next() {
                Some(&ESC_END) => END,
                Some(&ESC_ESC) => ESC,
                _ => return Err(MessageError::BadEscape),
            },
            b => b,
        });
    }
    Ok(out)
}

/// The inertial message's values, in order.
const FIELDS: [&str; 6] = [
    "gyroscope x (°/s)",
    "gyroscope y (°/s)",
    "gyroscope z (°/s)",
    "accelerometer x (g)",
    "accelerometer y (g)",
    "accelerometer z (g)",
];

/// Gyroscope °/s and accelerometer g, in the order of the message. The
/// device sends no gaps: a value that is not finite, or beyond any
/// sensor's range, is a corrupt message.
fn inertial(timestamp_us: u64, v: [f64; 6]) -> Result<DataMessage, MessageError> {
    for (k, &value) in v.iter().enumerate() {
        let limit = if k < 3 { MAX_GYRO_DPS } else { MAX_ACC_G };
        let problem = if !value.is_finite() {
            "is not a number the device sends"
        } else if value.abs() > limit {
            "is beyond any sensor's range"
        } else {
            continue;
        };
        return Err(MessageError::Value {
            field: FIELDS[k],
            value,
            problem,
        });
    }
    let gyr = Vector3::new(v[0], v[1], v[2]).map(f64::to_radians);
    let acc = Vector3::new(v[3], v[4], v[5]) * STANDARD_GRAVITY;
    Ok(DataMessage::Inertial(ImuSample::new(
        timestamp_us as f64 * 1e-6,
        acc,
        gyr,
    )))
}

/// The ASCII inertial message of a sample (four decimals, as the device
/// writes them): for tests and device emulation.
pub fn ascii_inertial(sample: &ImuSample) -> String {
    let g = sample.gyr.map(f64::to_degrees);
    let a = sample.acc / STANDARD_GRAVITY;
    format!(
        "I,{},{:.4},{:.4},{:.4},{:.4},{:.4},{:.4}\r\n",
        (sample.time_s * 1e6).round() as u64,
        g.x,
        g.y,
        g.z,
        a.x,
        a.y,
        a.z
    )
}

/// The binary inertial message of a sample, stuffed and terminated.
pub fn binary_inertial(sample: &ImuSample) -> Vec<u8> {
    let g = sample.gyr.map(f64::to_degrees);
    let a = sample.acc / STANDARD_GRAVITY;
    let mut raw = ((sample.time_s * 1e6).round() as u64)
        .to_le_bytes()
        .to_vec();
    for v in [g.x, g.y, g.z, a.x, a.y, a.z] {
        raw.extend((v as f32).to_le_bytes());
    }
    let mut out = vec![0x80 + INERTIAL];
    for b in raw {
        match b {
            END => out.extend([ESC, ESC_END]),
            ESC => out.extend([ESC, ESC_ESC]),
            b => out.push(b),
        }
    }
    out.push(END);
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The manual's examples (section 8.2.2): 1 s, gyroscope 0, the
    /// accelerometer 1 g along z.
    #[test]
    fn the_manuals_inertial_examples_decode_to_one_g_up_at_one_second() {
        let ascii = b"I,1000000,0.0000,0.0000,0.0000,0.0000,0.0000,1.0000\r\n";
        let binary: Vec<u8> = [
            &[0xC9, 0x40, 0x42, 0x0F, 0x00, 0x00, 0x00, 0x00, 0x00][..],
            &[0x00; 20][..],
            &[0x00, 0x00, 0x80, 0x3F, 0x0A][..],
        ]
        .concat();
        for bytes in [&ascii[..], &binary[..]] {
            let (messages, rest) = split_messages(bytes);
            assert!(rest.is_empty());
            assert_eq!(messages.len(), 1);
            let DataMessage::Inertial(s) = decode(messages[0]).expect("decodes") else {
                panic!("not inertial");
            };
            assert_eq!(s.time_s, 1.0);
            assert_eq!(s.gyr, Vector3::zeros());
            assert_eq!(s.acc, Vector3::new(0.0, 0.0, STANDARD_GRAVITY));
        }
    }

    #[test]
    fn other_messages_are_named_and_stuffing_is_undone() {
        let (messages, rest) = split_messages(b"A,1000000,0.0000,0.0000,0.0000\r\nQ,1");
        assert_eq!(decode(messages[0]), Ok(DataMessage::Other('A')));
        assert_eq!(rest, b"Q,1");
        // 0xCD: the binary magnetometer message.
        assert_eq!(decode(&[0xCD, 1, 2]), Ok(DataMessage::Other('M')));
        // A timestamp of 10 µs holds an LF byte: stuffed, and back.
        let sample = ImuSample::new(10e-6, Vector3::new(0.0, 0.0, 9.0), Vector3::x());
        let bytes = binary_inertial(&sample);
        assert_eq!(&bytes[1..3], &[ESC, ESC_END]);
        let (messages, _) = split_messages(&bytes);
        let DataMessage::Inertial(back) = decode(messages[0]).expect("decodes") else {
            panic!("not inertial");
        };
        assert_eq!(back.time_s, 10.0 * 1e-6, "µs × 1e-6, as the logger reader");
        assert!((back.gyr - sample.gyr).norm() < 1e-6);
        assert!((back.acc - sample.acc).norm() < 1e-5);
    }

    #[test]
    fn broken_messages_say_what_is_wrong() {
        let err = |b: &[u8]| decode(b).expect_err("refused").to_string();
        assert!(err(b"I,12,0,0").contains("3 values after the letter, expected 7"));
        assert!(err(b"I,1.5,0,0,0,0,0,1").contains("timestamp \"1.5\" is not a whole number"));
        assert!(err(b"I,1,0,x,0,0,0,1").contains("value 2 \"x\" is not a number"));
        assert!(err(&[0xC9, 1, 2, 3]).contains("4 bytes after unstuffing, expected 33"));
        assert!(err(&[0xC9, ESC, 7]).contains("escape byte"));
    }

    #[test]
    fn values_no_device_sends_are_refused() {
        let err = |b: &[u8]| decode(b).expect_err("refused").to_string();
        let e = err(b"I,1,0,1e23,0,0,0,1");
        assert!(
            e.contains("gyroscope y (°/s) 1e23 is beyond any sensor's range"),
            "{e}"
        );
        assert!(err(b"I,1,0,0,0,0,0,inf").contains("accelerometer z (g) inf is not a number"));
        assert!(err(b"I,1,NaN,0,0,0,0,1").contains("gyroscope x (°/s) NaN"));
        let sample = ImuSample::new(1.0, Vector3::new(0.0, 0.0, 1e6), Vector3::zeros());
        let bytes = binary_inertial(&sample);
        let (messages, _) = split_messages(&bytes);
        assert!(err(messages[0]).contains("accelerometer z (g)"));
    }
}
