//! Scoring the live engine's frames against a session's reference, and
//! `skelfuse live` started and connected to as a bridge would, for the
//! live tests.

#![allow(dead_code)]

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::path::{Path, PathBuf};
use std::process::{ChildStdout, Command, Stdio};

use skelfuse::angles::FLEXION_COLUMNS;
use skelfuse::eval::angles::{score_column, ScoreOptions};
use skelfuse::live::engine::FusedFrame;
use skelfuse::pipeline::FuseOutput;
use skelfuse::session::Session;
use skelfuse::sim::{write_session, Preset, SimSettings};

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

/// Kills the child on drop, so a failing test leaves no server behind.
pub struct Child(pub std::process::Child);

impl Drop for Child {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Starts `skelfuse live` on `manifest`, recording to `record`, and
/// returns it with the stream's and the viewer's addresses and the token
/// file (read from its first lines) and its stdout.
pub fn start_live(manifest: &Path, record: &Path) -> (Child, Addresses, BufReader<ChildStdout>) {
    start_live_with(manifest, record, &[])
}

pub fn start_live_with(
    manifest: &Path,
    record: &Path,
    extra: &[&std::ffi::OsStr],
) -> (Child, Addresses, BufReader<ChildStdout>) {
    let token_file = record.with_extension("token");
    let auth = !extra.iter().any(|a| *a == "--no-auth");
    let mut command = Command::new(env!("CARGO_BIN_EXE_skelfuse"));
    command
        .args(["live", "--manifest"])
        .arg(manifest)
        .args(["--listen", "127.0.0.1:0", "--port", "0", "--record"])
        .arg(record);
    if auth {
        command.arg("--token-file").arg(&token_file);
    }
    let mut live = Child(
        command
            .args(extra)
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .expect("start skelfuse live"),
    );
    let mut out = BufReader::new(live.0.stdout.take().expect("stdout"));
    let mut printed = Vec::new();
    let (mut stream, mut viewer) = (None, None);
    // Without authentication there is no token to wait for.
    let mut token = (!auth).then(String::new);
    while stream.is_none() || viewer.is_none() || token.is_none() {
        let mut line = String::new();
        assert!(
            out.read_line(&mut line).expect("read stdout") > 0,
            "live ended before listening: {printed:?}"
        );
        printed.push(line.clone());
        let line = line.trim();
        if let Some(rest) = line.strip_prefix("stream: listening on ") {
            stream = Some(rest.to_string());
        }
        if let Some(rest) = line.strip_prefix("stream: token ") {
            token = rest.split(' ').next().map(str::to_string);
        }
        if let Some(rest) = line.strip_prefix("viewer: http://") {
            viewer = rest.split('/').next().map(str::to_string);
        }
    }
    let token = token.expect("seen");
    if auth {
        let written = std::fs::read_to_string(&token_file).expect("the token file");
        assert_eq!(written.trim(), token, "the file holds the printed token");
    }
    let addresses = Addresses {
        stream: stream.expect("seen"),
        viewer: viewer.expect("seen"),
        token,
        token_file,
    };
    (live, addresses, out)
}

pub struct Addresses {
    pub stream: String,
    pub viewer: String,
    pub token: String,
    pub token_file: PathBuf,
}

impl Addresses {
    /// A stream connection live has taken (its hello answered `ok`; no
    /// hello without authentication).
    pub fn connect(&self) -> TcpStream {
        let mut stream = TcpStream::connect(&self.stream).expect("connect");
        if self.token.is_empty() {
            return stream;
        }
        writeln!(stream, "hello,{}", self.token).expect("hello");
        let mut answer = [0u8; 3];
        stream.read_exact(&mut answer).expect("an answer");
        assert_eq!(&answer, b"ok\n", "live took the hello");
        stream
    }
}

/// A realistic simulated session of the synthetic clip (`clip_s` long,
/// looped over `duration_s` of motion) in `tmp/name`.
pub fn simulated(
    tmp: &Path,
    name: &str,
    seed: u64,
    duration_s: f64,
    clip_s: f64,
) -> std::path::PathBuf {
    let dir = tmp.join(name);
    let settings = SimSettings {
        preset: Preset::Realistic,
        seed,
        duration_s: Some(duration_s),
        ..SimSettings::default()
    };
    write_session(
        &crate::sim_support::synthetic_clip(clip_s),
        &settings,
        &dir,
        &|_| {},
    )
    .expect("simulate");
    dir
}

/// A manifest of two sensors (T, the clock, and RS) in `dir`: its path.
pub fn two_sensor_manifest(dir: &Path) -> PathBuf {
    let manifest = dir.join("session.toml");
    std::fs::write(
        &manifest,
        r#"format = "session/1"
[imu]
rate_hz = 256.0
clock = "T"
[imu.sensors.T]
file = "imu/T.csv"
segment = "torso"
[imu.sensors.RS]
file = "imu/RS.csv"
segment = "right_shank"
[calibration]
plank_to_kinect = [1.0, 0.0, 0.0, 0.0]
[sync]
method = "jumps"
jumps = 5
"#,
    )
    .expect("write manifest");
    manifest
}

/// A process's peak resident memory, kB (Linux: /proc's VmHWM).
pub fn peak_rss_kb(pid: u32) -> Option<u64> {
    let status = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    line.split_whitespace().nth(1)?.parse().ok()
}

/// How `skelfuse live` ended: its exit, stdout (the rest) and stderr.
pub struct Ended {
    pub success: bool,
    pub stdout: String,
    pub stderr: String,
}

/// Waits for `live` to end, up to `limit` (then it is killed and the test
/// fails).
pub fn wait_for_end(
    mut live: Child,
    out: BufReader<ChildStdout>,
    limit: std::time::Duration,
) -> Ended {
    let start = std::time::Instant::now();
    let status = loop {
        if let Some(status) = live.0.try_wait().expect("wait") {
            break status;
        }
        assert!(start.elapsed() < limit, "live did not end within {limit:?}");
        std::thread::sleep(std::time::Duration::from_millis(20));
    };
    let stdout: Vec<String> = out.lines().map(|l| l.expect("stdout")).collect();
    let mut stderr = String::new();
    if let Some(mut e) = live.0.stderr.take() {
        e.read_to_string(&mut stderr).expect("stderr");
    }
    Ended {
        success: status.success(),
        stdout: stdout.join("\n"),
        stderr,
    }
}
