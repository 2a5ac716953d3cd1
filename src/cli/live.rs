//! `skelfuse live`: a session streamed in over TCP (`live::protocol`),
//! recorded, calibrated on the protocol's prefix and fused as it comes,
//! the skeleton shown in the browser; `skelfuse send` is a device bridge
//! that streams a recorded session into it.

use std::net::{TcpListener, TcpStream};
use std::path::PathBuf;
use std::sync::Arc;

use anyhow::{bail, Context, Result};
use clap::Args as ClapArgs;

use skelfuse::live::ingest::LiveSession;
use skelfuse::live::intake::ANSWER_WAIT;
use skelfuse::live::link::{say_hello, Token};
use skelfuse::live::protocol::Mark;
use skelfuse::live::recorder::Recorder;
use skelfuse::live::run::{record, write_fused, Console, LiveRun, RunSettings};
use skelfuse::live::server::LiveFeed;
use skelfuse::live::ViewLayout;
use skelfuse::pipeline::FuseOptions;
use skelfuse::results::output_set::RunInfo;
use skelfuse::session::{read_manifest, MANIFEST_FILE, REFERENCE_COLUMNS};

/// Receive one session's stream, fuse it live and show it: send lines of
/// `imu,NAME,<IMU CSV row>`, `kinect,<kinect.csv row>` and, after the
/// jumps, `mark,calibrate` or press the viewer's Calibrate button (see the
/// README's "Live streaming"). Every connection opens with `hello,TOKEN`,
/// the token printed at the start (and written to --token-file). Several
/// bridges may connect (say, one for the sensors and one for the camera);
/// a sensor's (or the camera's) lines are taken from the connection that
/// sent it first while it is open. The session ends when every connection
/// that came has closed (an idle one is closed after --idle-s).
#[derive(ClapArgs)]
pub struct Args {
    /// The session's session.toml: its sensors, plank_to_kinect and stand
    /// pose. Windows are optional (found in the stream when absent).
    #[arg(long)]
    manifest: PathBuf,
    /// Address the stream is accepted on (port 0: any free one).
    #[arg(long, default_value = "127.0.0.1:9000")]
    listen: String,
    /// Viewer port on 127.0.0.1 (0: any free one).
    #[arg(long, default_value_t = 8080)]
    port: u16,
    /// Record the stream as a session folder here, written as it comes
    /// (for `fuse`; what came up to a second before is kept even if live
    /// is killed).
    #[arg(long)]
    record: Option<PathBuf>,
    /// Also write what was fused live here when the stream ends:
    /// angles.csv and skeleton.csv in `fuse`'s layout (for `skelfuse eval`).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Calibrate when the clock sensor reaches this time (its own clock,
    /// s), if no `mark,calibrate` came before.
    #[arg(long)]
    calibrate_at: Option<f64>,
    /// Frames sent to the viewer per second, at most.
    #[arg(long, default_value_t = 50.0)]
    rate_hz: f64,
    /// Write this run's token here, readable by you alone (0600), for
    /// `send` and `bridge` (their --token-file).
    #[arg(long, conflicts_with = "no_auth")]
    token_file: Option<PathBuf>,
    /// Take connections without a token: only where every local program
    /// and user is trusted.
    #[arg(long)]
    no_auth: bool,
    /// Close a stream connection that sends nothing for this long, s; its
    /// first line (the hello) must have come whole by then.
    #[arg(long, default_value_t = 30.0)]
    idle_s: f64,
    /// Stream connections at once, at most (one more is refused).
    #[arg(long, default_value_t = 16)]
    max_connections: usize,
    /// A stream line's length, at most, bytes: a longer one is a bad line,
    /// skipped without being held.
    #[arg(long, default_value_t = 64 * 1024)]
    max_line_bytes: usize,
}

pub fn run(args: Args) -> Result<()> {
    if !(args.rate_hz.is_finite() && args.rate_hz > 0.0) {
        bail!("--rate-hz must be > 0, got {}", args.rate_hz);
    }
    if !(args.idle_s.is_finite() && args.idle_s > 0.0) {
        bail!("--idle-s must be > 0, got {}", args.idle_s);
    }
    if args.max_connections == 0 || args.max_line_bytes < 1024 {
        bail!("--max-connections must be ≥ 1 and --max-line-bytes ≥ 1024");
    }
    let manifest = read_manifest(&args.manifest)?;
    if let Some(dir) = &args.record {
        if dir.join(MANIFEST_FILE).exists() {
            bail!(
                "{} already holds a session: record into a new folder",
                dir.display()
            );
        }
    }
    let token = if args.no_auth {
        None
    } else {
        Some(Token::random().context("drawing the run's token")?)
    };
    let listener =
        TcpListener::bind(&args.listen).with_context(|| format!("listening on {}", args.listen))?;
    println!("stream: listening on {}", listener.local_addr()?);
    match (&token, &args.token_file) {
        (Some(token), Some(path)) => {
            token
                .write_to(path)
                .with_context(|| format!("writing the token to {}", path.display()))?;
            println!("stream: token {} (in {})", token.as_str(), path.display());
        }
        (Some(token), None) => println!("stream: token {}", token.as_str()),
        (None, _) => println!("stream: no authentication (--no-auth)"),
    }
    let layout = ViewLayout::new(REFERENCE_COLUMNS.iter().map(|c| c.to_string()).collect());
    let (feed, marks) = LiveFeed::new(layout).with_marks(&Mark::ALL);
    let feed = Arc::new(feed);
    let server = super::view::bind(args.port)?;
    super::view::serve_live_in_background(server, Arc::clone(&feed));

    let dir = args.record.clone().unwrap_or_else(|| PathBuf::from("live"));
    let mut live = LiveSession::new(manifest, &dir, FuseOptions::default()).forgetting_fused();
    if let Some(dir) = &args.record {
        let comments = ["Recorded live by skelfuse live".to_string()];
        let recorder = Recorder::create(dir, live.recording(), &comments)
            .with_context(|| format!("recording to {}", dir.display()))?;
        live = live.record_to(recorder);
    }
    if let Some(at) = args.calibrate_at {
        live = live.calibrate_at(at);
    }

    let settings = RunSettings {
        idle_s: args.idle_s,
        max_line_bytes: args.max_line_bytes,
        max_connections: args.max_connections,
        rate_hz: args.rate_hz,
        keep_fused: args.out.is_some(),
    };
    let run = LiveRun::start(listener, marks, token, &settings);
    // Ctrl-C ends the session as a closed stream would: the recording and
    // the outputs are still written (the viewer says to stop that way).
    let stopper = run.stopper();
    ctrlc::set_handler(move || stopper.stop()).context("setting the Ctrl-C handler")?;
    // What was written up to a failure stays for `fuse`.
    let fused = run.run(&mut live, &feed, &Terminal)?;
    // The recording first: a failing --out must not cost it.
    let recorded = record(&mut live, &Terminal).map_err(anyhow::Error::from);
    if let Some(out) = &args.out {
        let run = RunInfo {
            input: args.manifest.clone(),
            options: serde_json::json!({
                "listen": args.listen,
                "record": args.record,
                "calibrate_at": args.calibrate_at,
                "no_auth": args.no_auth,
            }),
        };
        if let Err(e) = write_fused(&fused, out, &run, &Terminal) {
            if let Err(r) = &recorded {
                eprintln!("error: {r:#}");
            }
            return Err(e.into());
        }
    }
    if live.calibration().is_none() {
        // Both failures are the user's to know.
        if let Err(e) = &recorded {
            eprintln!("error: {e:#}");
        }
        bail!("the stream ended before a calibration: send mark,calibrate after the jumps, or give --calibrate-at");
    }
    recorded
}

/// `skelfuse live` says what happens on the terminal.
pub(super) struct Terminal;

impl Console for Terminal {
    fn say(&self, text: &str) {
        println!("{text}");
    }

    fn warn(&self, text: &str) {
        eprintln!("{text}");
    }
}

/// How a bridge (`send`, `bridge`) opens its connection to `skelfuse live`.
#[derive(ClapArgs)]
pub(super) struct ClientAuth {
    /// A file holding the token of the `skelfuse live` run (its
    /// --token-file); without it, the SKELFUSE_TOKEN environment variable;
    /// with neither, no hello is sent (for `live --no-auth`).
    #[arg(long)]
    token_file: Option<PathBuf>,
}

impl ClientAuth {
    fn token(&self) -> Result<Option<String>> {
        let token = match &self.token_file {
            Some(path) => Some(
                std::fs::read_to_string(path)
                    .with_context(|| format!("reading the token from {}", path.display()))?,
            ),
            None => std::env::var("SKELFUSE_TOKEN").ok(),
        };
        Ok(token
            .map(|t| t.trim().to_string())
            .filter(|t| !t.is_empty()))
    }

    /// Connects to `to` and, with a token, says hello and waits for live
    /// to take it.
    pub(super) fn connect(&self, to: &str) -> Result<TcpStream> {
        let token = self.token()?;
        let mut stream = TcpStream::connect(to).with_context(|| format!("connecting to {to}"))?;
        if let Some(token) = token {
            say_hello(&mut stream, &token, ANSWER_WAIT)
                .with_context(|| format!("opening the stream to {to}"))?;
        }
        Ok(stream)
    }
}
