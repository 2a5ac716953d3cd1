//! The stream port of `skelfuse live`: each connection opens with its
//! hello (the run's token), is read by its own thread (at most
//! `max_connections` at once), line by line with a cap on a line's length
//! and an idle time, and every connection's lines and the viewer's marks
//! are merged, in the order they came, into one bounded queue, so that a
//! fast or hostile sender waits instead of filling the memory. Which
//! connection a sensor's (or the camera's) stream is taken from is
//! [`Owners`]'.

use std::collections::HashMap;
use std::io::{BufReader, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc::{Receiver, SyncSender};
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::link::{
    check_first_line, http_refusal, Line, LineReader, Refusal, TimedStream, Token, ACCEPTED,
    REFUSED,
};
use crate::protocol::{Mark, Message};

/// Lines read but not yet taken by the session: past them, the readers
/// wait (and TCP makes the bridges wait). Bounds the memory a fast or
/// hostile sender can fill: 256 × the line cap at worst.
pub const QUEUE: usize = 256;

/// How long a connection's hello answer may take to be written.
pub const ANSWER_WAIT: Duration = Duration::from_secs(5);

/// A stream connection: a number for this run (an address may come back)
/// and its peer.
#[derive(Debug, Clone, Copy)]
pub struct Conn {
    /// Its number in this run.
    pub id: u64,
    /// Where it comes from.
    pub peer: SocketAddr,
}

/// How a connection ended.
pub enum Closing {
    /// The peer closed it.
    Closed,
    /// It broke.
    Lost(std::io::Error),
    /// It sent nothing for the idle time and was closed.
    Idle,
}

/// What the session's loop is handed, in the order it happened.
pub enum Input {
    /// After its hello (or its first line, without authentication).
    Connected(Conn),
    /// A connection that was not taken (no hello, a wrong token, too
    /// many), and why; it was never open.
    Refused(SocketAddr, String),
    /// A line of a connection.
    Line {
        /// Whose.
        conn: Conn,
        /// Its 1-based number in the connection.
        line: u64,
        /// Its bytes, without the line end.
        bytes: Vec<u8>,
    },
    /// A line longer than the cap, skipped: its length.
    TooLong {
        /// Whose.
        conn: Conn,
        /// Its 1-based number in the connection.
        line: u64,
        /// Its length, bytes.
        bytes: u64,
    },
    /// A connection ended.
    Closed(Conn, Closing),
    /// A mark from the viewer's page.
    Mark(Mark),
    /// The user stopped the run (Ctrl-C).
    Stop,
}

/// How stream connections are taken.
pub struct Link {
    /// The run's token, `None` without authentication.
    pub token: Option<Token>,
    /// A connection silent this long is closed; its hello must have come
    /// whole by then.
    pub idle: Duration,
    /// A longer line is skipped unheld, bytes.
    pub max_line_bytes: usize,
    /// Connections at once, at most.
    pub max_connections: usize,
    /// Connections taken so far, counted by their readers before they are
    /// handed to the session (and before a good hello is answered `ok`):
    /// the session does not end while one of them is still on its way.
    taken: AtomicUsize,
}

impl Link {
    /// How connections are taken, none yet.
    pub fn new(
        token: Option<Token>,
        idle: Duration,
        max_line_bytes: usize,
        max_connections: usize,
    ) -> Self {
        Self {
            token,
            idle,
            max_line_bytes,
            max_connections,
            taken: AtomicUsize::new(0),
        }
    }

    /// Counts a connection as taken; then it is handed to the session.
    fn take(&self, conn: Conn, tx: &SyncSender<Input>) -> bool {
        self.taken.fetch_add(1, Ordering::SeqCst);
        tx.send(Input::Connected(conn)).is_ok()
    }

    /// Whether every connection taken has reached the session (`seen`):
    /// else one, answered `ok`, is still on its way and may be sending.
    pub fn all_seen(&self, seen: usize) -> bool {
        self.taken.load(Ordering::SeqCst) == seen
    }
}

/// Which connection a sensor's samples (or the camera's frames) come
/// from: the first that sent one the session took, while it is open. The
/// viewer's marks and `mark` lines belong to no one.
#[derive(Default)]
pub struct Owners {
    sensors: HashMap<String, Conn>,
    camera: Option<Conn>,
}

impl Owners {
    fn owner(&self, message: &Message) -> Option<&Conn> {
        match message {
            Message::Imu { sensor, .. } => self.sensors.get(sensor),
            Message::Kinect(_) => self.camera.as_ref(),
            Message::Mark(_) => None,
        }
    }

    /// The peer of the connection that owns `message`'s stream, when that
    /// is not connection `id`.
    pub fn other_owner(&self, message: &Message, id: u64) -> Option<SocketAddr> {
        self.owner(message).filter(|o| o.id != id).map(|o| o.peer)
    }

    /// Makes `conn` the owner of `message`'s stream if it has none.
    pub fn claim(&mut self, message: &Message, conn: Conn) {
        match message {
            Message::Imu { sensor, .. } => {
                if !self.sensors.contains_key(sensor) {
                    self.sensors.insert(sensor.clone(), conn);
                }
            }
            Message::Kinect(_) => {
                self.camera.get_or_insert(conn);
            }
            Message::Mark(_) => {}
        }
    }

    /// Frees the streams connection `id` owned (it closed).
    pub fn release(&mut self, id: u64) {
        self.sensors.retain(|_, c| c.id != id);
        if self.camera.is_some_and(|c| c.id == id) {
            self.camera = None;
        }
    }
}

/// The stream `message` belongs to, in words.
pub fn stream_name(message: &Message) -> String {
    match message {
        Message::Imu { sensor, .. } => format!("sensor {sensor}"),
        Message::Kinect(_) => "the camera".into(),
        Message::Mark(_) => "the mark".into(),
    }
}

/// Every connection's lines (one reader thread each, at most
/// `max_connections`: a device bridge a connection, say) and the page's
/// marks, merged into `tx`; a connection's `Connected` comes before its
/// lines.
pub fn receive(
    listener: TcpListener,
    marks: Receiver<Mark>,
    tx: SyncSender<Input>,
    link: Arc<Link>,
) {
    let to_marks = tx.clone();
    std::thread::spawn(move || {
        for mark in marks {
            if to_marks.send(Input::Mark(mark)).is_err() {
                return;
            }
        }
    });
    std::thread::spawn(move || {
        let active = Arc::new(AtomicUsize::new(0));
        for id in 0u64.. {
            let Some(stream) = listener.incoming().next() else {
                return;
            };
            let Ok(mut stream) = stream else { continue };
            let Ok(peer) = stream.peer_addr() else {
                continue;
            };
            if active.load(Ordering::SeqCst) >= link.max_connections {
                let why = format!("more than {} connections at once", link.max_connections);
                answer(&mut stream, &format!("{REFUSED}{why}\n"));
                if tx.send(Input::Refused(peer, why)).is_err() {
                    return;
                }
                continue;
            }
            active.fetch_add(1, Ordering::SeqCst);
            let (tx, link, active) = (tx.clone(), Arc::clone(&link), Arc::clone(&active));
            std::thread::spawn(move || {
                read_connection(stream, Conn { id, peer }, &link, &tx);
                active.fetch_sub(1, Ordering::SeqCst);
            });
        }
    });
}

/// Writes `text` to a client, not waiting long: a refusal or an answer it
/// may not read.
fn answer(stream: &mut TcpStream, text: &str) {
    let _ = stream.set_write_timeout(Some(ANSWER_WAIT));
    let _ = stream.write_all(text.as_bytes());
}

/// One connection: the hello, then its lines, until it closes, breaks or
/// stays silent `link.idle`. The first line must have come whole within
/// `link.idle` of the connection (see [`TimedStream`]).
fn read_connection(stream: TcpStream, conn: Conn, link: &Link, tx: &SyncSender<Input>) {
    let Ok(mut writer) = stream.try_clone() else {
        return;
    };
    let timed = TimedStream::new(stream, link.idle, Instant::now() + link.idle);
    let mut lines = LineReader::new(BufReader::new(timed), link.max_line_bytes);
    let refuse = |why: String| {
        let _ = tx.send(Input::Refused(conn.peer, why));
    };
    let first = lines.next_line();
    if let Err(e) = lines.get_mut().get_mut().clear_deadline() {
        return refuse(format!("cannot time its reads: {e}"));
    }
    let first = match first {
        Ok(Some(Line::Text(bytes))) => bytes,
        Ok(Some(Line::TooLong { .. })) | Ok(None) if link.token.is_some() => {
            return refuse(Refusal::NoHello.to_string());
        }
        Ok(Some(Line::TooLong { bytes })) => {
            if link.take(conn, tx) {
                let _ = tx.send(Input::TooLong {
                    conn,
                    line: 1,
                    bytes,
                });
                read_lines(lines, conn, 2, tx);
            }
            return;
        }
        Ok(None) => {
            if link.take(conn, tx) {
                let _ = tx.send(Input::Closed(conn, Closing::Closed));
            }
            return;
        }
        Err(e) if is_timeout(&e) => {
            let why = format!(
                "no hello in time (its first line must come whole within {} s)",
                link.idle.as_secs_f64()
            );
            answer(&mut writer, &format!("{REFUSED}{why}\n"));
            return refuse(why);
        }
        Err(e) => return refuse(format!("broken before its hello: {e}")),
    };
    match check_first_line(&first, link.token.as_ref()) {
        Err(refusal) => {
            let text = match refusal {
                Refusal::Http(_) => http_refusal(&refusal),
                _ => format!("{REFUSED}{refusal}\n"),
            };
            answer(&mut writer, &text);
            refuse(refusal.to_string());
        }
        Ok(true) => {
            // Counted before the client hears `ok`: else another bridge
            // closing in between could end the session while this one,
            // taken, is about to send (and the queue may be full: the
            // answer does not wait for it).
            link.taken.fetch_add(1, Ordering::SeqCst);
            answer(&mut writer, &format!("{ACCEPTED}\n"));
            if tx.send(Input::Connected(conn)).is_ok() {
                read_lines(lines, conn, 2, tx);
            }
        }
        Ok(false) => {
            let first = Input::Line {
                conn,
                line: 1,
                bytes: first,
            };
            if link.take(conn, tx) && tx.send(first).is_ok() {
                read_lines(lines, conn, 2, tx);
            }
        }
    }
}

fn is_timeout(e: &std::io::Error) -> bool {
    matches!(
        e.kind(),
        std::io::ErrorKind::WouldBlock | std::io::ErrorKind::TimedOut
    )
}

/// The connection's lines from number `from` on, then how it ended.
fn read_lines(
    mut lines: LineReader<BufReader<TimedStream>>,
    conn: Conn,
    from: u64,
    tx: &SyncSender<Input>,
) {
    for line in from.. {
        let input = match lines.next_line() {
            Ok(Some(Line::Text(bytes))) => Input::Line { conn, line, bytes },
            Ok(Some(Line::TooLong { bytes })) => Input::TooLong { conn, line, bytes },
            Ok(None) => break,
            Err(e) => {
                let why = if is_timeout(&e) {
                    Closing::Idle
                } else {
                    Closing::Lost(e)
                };
                let socket = lines.get_mut().get_ref().get_ref();
                let _ = socket.shutdown(std::net::Shutdown::Both);
                let _ = tx.send(Input::Closed(conn, why));
                return;
            }
        };
        if tx.send(input).is_err() {
            return;
        }
    }
    let _ = tx.send(Input::Closed(conn, Closing::Closed));
}
