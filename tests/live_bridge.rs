//! `skelfuse bridge ximu3`: a real x-IMU3 recording (the excerpt in
//! tests/fixtures/devices, logged by the x-IMU3 GUI from a device on the
//! shank) sent back over UDP as the device streams it, half in ASCII and
//! half in binary messages, with other message types and a broken one
//! mixed in, reaches a `skelfuse live` listener as the protocol's lines:
//! the same samples `import ximu3` reads from the log, to the messages'
//! precision.

use std::io::{BufRead, BufReader};
use std::net::{TcpListener, UdpSocket};
use std::path::Path;
use std::process::{Command, Stdio};

use skelfuse::devices::ximu3::read_ximu3_device;
use skelfuse::devices::ximu3_stream::{ascii_inertial, binary_inertial};
use skelfuse::live::protocol::{parse_line, Message};

#[test]
fn an_x_imu3_streaming_over_udp_reaches_live_as_its_logged_samples() {
    let fixture = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/fixtures/devices/ximu3/Right Lower Leg 64F61B2A (UDP)");
    let logged = read_ximu3_device(&fixture).expect("the fixture log");
    let samples = &logged.series.samples;
    assert!(samples.len() > 900);

    let listener = TcpListener::bind("127.0.0.1:0").expect("a stand-in for skelfuse live");
    let to = listener.local_addr().expect("address").to_string();
    let mut bridge = Command::new(env!("CARGO_BIN_EXE_skelfuse"))
        .args(["bridge", "ximu3", "--device", "127.0.0.1:0=RS", "--to", &to])
        .args(["--idle-s", "1"])
        // No token: the stand-in takes the lines without a hello.
        .env_remove("SKELFUSE_TOKEN")
        .stdout(Stdio::piped())
        .spawn()
        .expect("start the bridge");
    let mut out = BufReader::new(bridge.stdout.take().expect("stdout"));
    let mut first = String::new();
    out.read_line(&mut first)
        .expect("the bridge says where it listens");
    let device_addr = first
        .trim()
        .strip_prefix("ximu3: RS on ")
        .unwrap_or_else(|| panic!("{first:?}"))
        .to_string();
    let (link, _) = listener.accept().expect("the bridge connects");

    let device = UdpSocket::bind("127.0.0.1:0").expect("the device's socket");
    let half = samples.len() / 2;
    for (k, sample) in samples.iter().enumerate() {
        let datagram = if k < half {
            ascii_inertial(sample).into_bytes()
        } else {
            binary_inertial(sample)
        };
        device.send_to(&datagram, &device_addr).expect("send");
        if k % 100 == 0 {
            // What else a device sends: left out, or named when broken.
            device
                .send_to(b"Q,1000000,1.0000,0.0000,0.0000,0.0000\r\n", &device_addr)
                .expect("send");
            // Loopback drops nothing unless the receiver falls behind.
            std::thread::sleep(std::time::Duration::from_millis(2));
        }
    }
    device
        .send_to(b"I,12,not,a,message\r\n", &device_addr)
        .expect("send");

    let lines: Vec<String> = BufReader::new(link)
        .lines()
        .map(|l| l.expect("a line"))
        .collect();
    assert!(bridge.wait().expect("the bridge ends when idle").success());
    let summary: Vec<String> = out.lines().map(|l| l.expect("stdout")).collect();
    assert!(
        summary.iter().any(|l| l.contains(&format!(
            "forwarded RS {} inertial samples; 10 other messages left out, 1 unreadable",
            samples.len()
        ))),
        "{summary:?}"
    );
    assert_eq!(lines.len(), samples.len());
    for (k, (line, want)) in lines.iter().zip(samples).enumerate() {
        let Ok(Some(Message::Imu { sensor, sample, .. })) = parse_line(line, k as u64 + 1) else {
            panic!("line {k}: {line}");
        };
        assert_eq!(sensor, "RS");
        // The same microsecond (the row has 1 µs; µs × 1e-6 rounds).
        assert!((sample.time_s - want.time_s).abs() < 1e-9, "line {k}");
        // ASCII has four decimals (°/s, g); binary is f32; the protocol's
        // row 1e-6 rad/s and 1e-5 m/s².
        let (gyr_tol, acc_tol) = if k < half {
            (0.5e-4f64.to_radians() + 1e-6, 0.5e-4 * 9.81 + 1e-5)
        } else {
            (1e-6 + 1e-6, 1e-5 + 1e-5)
        };
        assert!(
            (sample.gyr - want.gyr).amax() <= gyr_tol,
            "line {k}: {line}"
        );
        assert!(
            (sample.acc - want.acc).amax() <= acc_tol,
            "line {k}: {line}"
        );
    }
}
