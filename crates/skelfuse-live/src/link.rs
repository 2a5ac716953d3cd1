//! One stream connection's framing and handshake: lines read with a cap on
//! their length (a longer line is skipped, not held), the `hello,TOKEN`
//! line that opens every connection and the receiver's one-line answer
//! (`ok`, or `error,WHY` before it closes), and the run's random token.
//!
//! Why a token: `skelfuse live` listens on a TCP port that every local
//! program can reach; without one, any of them could feed the session
//! samples (and, owning a sensor's stream first, lock the real bridge
//! out). Why the line cap is our own code: std's `read_until` holds a line
//! whole however long it is, and the crates that cap lines are async.

use std::io::{self, BufRead, Read, Write};
use std::net::TcpStream;
use std::path::Path;
use std::time::{Duration, Instant};

/// What opens a connection: `hello,` then the token.
pub const HELLO: &str = "hello,";
/// The receiver's answer to a good hello.
pub const ACCEPTED: &str = "ok";
/// The receiver's answer before it closes a connection it refuses.
pub const REFUSED: &str = "error,";

/// One line as read: its bytes (line end included), or how long it was
/// when longer than the cap (its bytes are gone).
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Line {
    /// A line within the cap: its bytes, line end included.
    Text(Vec<u8>),
    /// A line longer than the cap: its length in bytes (line end included); its bytes were skipped.
    TooLong {
        /// How long the line was when it was cut off, bytes.
        bytes: u64,
    },
}

/// Reads lines of at most `max_bytes` from `inner`, holding no more than
/// that (and the reader's buffer) whatever comes.
pub struct LineReader<R> {
    inner: R,
    max_bytes: usize,
}

impl<R: BufRead> LineReader<R> {
    /// A reader of lines of at most `max_bytes` bytes (line end included) from `inner`.
    pub fn new(inner: R, max_bytes: usize) -> Self {
        Self { inner, max_bytes }
    }

    /// The next line; `None` at the end of the stream. A last line without
    /// a line end is a line.
    pub fn next_line(&mut self) -> io::Result<Option<Line>> {
        let mut text = Vec::new();
        let mut skipped: Option<u64> = None;
        loop {
            let buffer = match self.inner.fill_buf() {
                Ok(b) => b,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => continue,
                Err(e) => return Err(e),
            };
            if buffer.is_empty() {
                return Ok(match skipped {
                    Some(bytes) => Some(Line::TooLong { bytes }),
                    None if text.is_empty() => None,
                    None => Some(Line::Text(text)),
                });
            }
            let (chunk, ended) = match buffer.iter().position(|&b| b == b'\n') {
                Some(end) => (&buffer[..=end], true),
                None => (buffer, false),
            };
            let taken = chunk.len();
            match &mut skipped {
                Some(bytes) => *bytes += taken as u64,
                None if text.len() + taken > self.max_bytes => {
                    skipped = Some((text.len() + taken) as u64);
                    text = Vec::new();
                }
                None => text.extend_from_slice(chunk),
            }
            self.inner.consume(taken);
            if ended {
                return Ok(Some(match skipped {
                    Some(bytes) => Line::TooLong { bytes },
                    None => Line::Text(text),
                }));
            }
        }
    }

    /// The underlying reader (e.g. to answer on the same stream).
    pub fn get_mut(&mut self) -> &mut R {
        &mut self.inner
    }
}

/// A connection's reads: each waits at most `idle`, and until
/// [`Self::clear_deadline`] all of them together end by a deadline. Why
/// both: a socket's read timeout is per read, so a client that trickles its
/// hello a byte at a time, each within `idle`, would hold one of the
/// receiver's few connection places forever without ever saying who it is
/// (and a few such clients keep every bridge out).
pub struct TimedStream {
    stream: TcpStream,
    idle: Duration,
    deadline: Option<Instant>,
}

impl TimedStream {
    /// `stream`, each read waiting at most `idle`, all of them ending by
    /// `deadline`.
    pub fn new(stream: TcpStream, idle: Duration, deadline: Instant) -> Self {
        Self {
            stream,
            idle,
            deadline: Some(deadline),
        }
    }

    /// From now on only each read's `idle` wait (once the hello came).
    pub fn clear_deadline(&mut self) -> io::Result<()> {
        self.deadline = None;
        self.stream.set_read_timeout(Some(self.idle))
    }

    /// The socket (e.g. to shut it down).
    pub fn get_ref(&self) -> &TcpStream {
        &self.stream
    }
}

impl Read for TimedStream {
    fn read(&mut self, out: &mut [u8]) -> io::Result<usize> {
        if let Some(deadline) = self.deadline {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Err(io::Error::new(
                    io::ErrorKind::TimedOut,
                    "the time to open the connection is over",
                ));
            }
            // Past the hello the socket keeps `idle` (clear_deadline).
            self.stream.set_read_timeout(Some(left.min(self.idle)))?;
        }
        self.stream.read(out)
    }
}

/// A run's secret: 128 random bits from the system's CSPRNG, as hex.
#[derive(Clone, PartialEq, Eq)]
pub struct Token(String);

impl std::fmt::Debug for Token {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str("Token(…)")
    }
}

impl Token {
    /// A fresh token: 128 bits from the system's CSPRNG, as 32 lower-case hex digits.
    pub fn random() -> io::Result<Self> {
        let mut bytes = [0u8; 16];
        getrandom::fill(&mut bytes).map_err(|e| io::Error::other(e.to_string()))?;
        Ok(Self(bytes.iter().map(|b| format!("{b:02x}")).collect()))
    }

    /// The token as hex text, as a client sends it after `hello,`.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// Whether `given` is the token, in a time that does not depend on
    /// where they differ (a local process could otherwise time its
    /// guesses).
    pub fn matches(&self, given: &str) -> bool {
        let (a, b) = (self.0.as_bytes(), given.as_bytes());
        a.len() == b.len() && a.iter().zip(b).fold(0u8, |d, (x, y)| d | (x ^ y)) == 0
    }

    /// Writes the token to `path`, readable by its owner only (0600),
    /// whole or not at all.
    pub fn write_to(&self, path: &Path) -> io::Result<()> {
        let dir = match path.parent() {
            Some(p) if !p.as_os_str().is_empty() => p,
            _ => Path::new("."),
        };
        // tempfile makes its files 0600 on unix: the rename keeps that.
        let mut file = tempfile::Builder::new()
            .prefix(".skelfuse-token-")
            .tempfile_in(dir)?;
        writeln!(file, "{}", self.0)?;
        file.as_file().sync_all()?;
        file.persist(path).map_err(|e| e.error)?;
        Ok(())
    }
}

/// Why a connection's first line was refused.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum Refusal {
    /// The first line is an HTTP request line (shown): a browser or HTTP client on the stream port.
    #[error("an HTTP request ({0:?}) on the stream port: this port takes the stream protocol, not a browser (the viewer has its own address)")]
    Http(String),
    /// A token is required but the first line is not `hello,TOKEN`.
    #[error("the first line must be hello,TOKEN (the token skelfuse live printed; send and bridge read it from --token-file or SKELFUSE_TOKEN)")]
    NoHello,
    /// The first line is a hello with a token other than this run's.
    #[error("hello with a wrong token")]
    WrongToken,
}

/// Checks a connection's first line: `Ok(true)` when it is a good hello
/// (answered `ok`), `Ok(false)` when there is no hello and `token` is
/// `None` (no authentication: the line is the stream's first).
pub fn check_first_line(line: &[u8], token: Option<&Token>) -> Result<bool, Refusal> {
    let text = String::from_utf8_lossy(line);
    let text = text.trim_end_matches(['\r', '\n']);
    if let Some(request) = http_request_line(text) {
        return Err(Refusal::Http(request.to_string()));
    }
    match (text.strip_prefix(HELLO), token) {
        (Some(given), Some(token)) if token.matches(given) => Ok(true),
        (Some(_), Some(_)) => Err(Refusal::WrongToken),
        (Some(_), None) => Ok(true),
        (None, Some(_)) => Err(Refusal::NoHello),
        (None, None) => Ok(false),
    }
}

/// `line` when it reads as an HTTP request line (`METHOD TARGET
/// HTTP/x.y`): a browser or an HTTP client on the wrong port.
pub fn http_request_line(line: &str) -> Option<&str> {
    let mut parts = line.split(' ');
    let method = parts.next()?;
    let _target = parts.next()?;
    let version = parts.next()?;
    let is_method = !method.is_empty() && method.bytes().all(|b| b.is_ascii_uppercase());
    (is_method && version.starts_with("HTTP/") && parts.next().is_none()).then_some(line)
}

/// What an HTTP client on the stream port is answered, so a browser shows
/// why rather than a broken page.
pub fn http_refusal(refusal: &Refusal) -> String {
    let body = format!("skelfuse live: {refusal}\n");
    format!(
        "HTTP/1.1 400 Bad Request\r\nContent-Type: text/plain; charset=utf-8\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
        body.len()
    )
}

/// Why the receiver did not take a connection (the client's side).
#[derive(Debug, thiserror::Error)]
pub enum HelloError {
    /// The receiver did not answer `ok`: the text is its `error,WHY` reason, its other answer, or that it closed the connection.
    #[error("skelfuse live refused the connection: {0}")]
    Refused(String),
    /// The hello could not be sent, or no answer came within the wait.
    #[error("no answer to hello: {0}")]
    Io(#[from] io::Error),
}

/// Opens a connection with `token`: sends the hello and waits (up to
/// `wait`) for the answer.
pub fn say_hello(stream: &mut TcpStream, token: &str, wait: Duration) -> Result<(), HelloError> {
    stream.write_all(format!("{HELLO}{token}\n").as_bytes())?;
    stream.flush()?;
    stream.set_read_timeout(Some(wait))?;
    // Byte by byte: what follows the answer is not ours to take.
    let mut answer = Vec::new();
    let mut byte = [0u8; 1];
    while answer.len() < 4096 {
        match stream.read(&mut byte)? {
            0 => break,
            _ if byte[0] == b'\n' => break,
            _ => answer.push(byte[0]),
        }
    }
    let answer = String::from_utf8_lossy(&answer);
    let answer = answer.trim_end_matches('\r');
    if answer == ACCEPTED {
        stream.set_read_timeout(None)?;
        return Ok(());
    }
    stream.set_read_timeout(None)?;
    Err(HelloError::Refused(
        answer
            .strip_prefix(REFUSED)
            .unwrap_or(if answer.is_empty() {
                "it closed the connection"
            } else {
                answer
            })
            .to_string(),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::io::{BufReader, Cursor};

    fn lines(input: &[u8], max: usize, buffer: usize) -> Vec<Line> {
        let mut reader = LineReader::new(BufReader::with_capacity(buffer, Cursor::new(input)), max);
        std::iter::from_fn(|| reader.next_line().expect("in memory")).collect()
    }

    #[test]
    fn lines_past_the_cap_are_skipped_whole_and_said_by_their_length() {
        let mut input = b"imu,a\n".to_vec();
        input.extend(std::iter::repeat_n(b'x', 100));
        // At the cap (the line end counted) a line is taken; one byte more, not.
        input.extend(b"\nkinect,b\r\nexactly-11\nlast");
        for buffer in [1, 7, 64, 8192] {
            assert_eq!(
                lines(&input, 10, buffer),
                [
                    Line::Text(b"imu,a\n".to_vec()),
                    Line::TooLong { bytes: 101 },
                    Line::Text(b"kinect,b\r\n".to_vec()),
                    Line::TooLong { bytes: 11 },
                    Line::Text(b"last".to_vec()),
                ],
                "buffer {buffer}"
            );
        }
        assert_eq!(lines(b"abc", 2, 8), [Line::TooLong { bytes: 3 }]);
        assert_eq!(lines(b"", 2, 8), []);
    }

    #[test]
    fn a_gigabyte_line_is_read_through_without_being_held() {
        /// Endless bytes without a line end, then one.
        struct Flood(u64);
        impl Read for Flood {
            fn read(&mut self, out: &mut [u8]) -> io::Result<usize> {
                let n = (out.len() as u64).min(self.0) as usize;
                out[..n].fill(b'7');
                self.0 -= n as u64;
                if n == 0 && !out.is_empty() {
                    out[0] = b'\n';
                    self.0 = u64::MAX;
                    return Ok(1);
                }
                Ok(n)
            }
        }
        let mut reader = LineReader::new(BufReader::new(Flood(1 << 30)), 64 * 1024);
        assert_eq!(
            reader.next_line().expect("read"),
            Some(Line::TooLong {
                bytes: (1 << 30) + 1
            })
        );
    }

    #[test]
    fn the_first_line_is_a_hello_with_the_token() {
        let token = Token::random().expect("random");
        assert_eq!(token.as_str().len(), 32);
        assert_ne!(token, Token::random().expect("random"), "random per run");
        let hello = format!("hello,{}\r\n", token.as_str());
        assert_eq!(check_first_line(hello.as_bytes(), Some(&token)), Ok(true));
        assert_eq!(
            check_first_line(b"hello,0123\n", Some(&token)),
            Err(Refusal::WrongToken)
        );
        assert_eq!(
            check_first_line(b"imu,RS,1,0,0,9.8,0,0,0\n", Some(&token)),
            Err(Refusal::NoHello)
        );
        assert_eq!(
            check_first_line(b"POST /mark/calibrate HTTP/1.1\r\n", Some(&token)),
            Err(Refusal::Http("POST /mark/calibrate HTTP/1.1".into()))
        );
        // Without authentication: a hello is taken, a data line is data,
        // an HTTP request still refused.
        assert_eq!(check_first_line(b"hello,x\n", None), Ok(true));
        assert_eq!(check_first_line(b"mark,calibrate\n", None), Ok(false));
        assert!(check_first_line(b"GET / HTTP/1.1\r\n", None).is_err());
    }

    #[cfg(unix)]
    #[test]
    fn the_token_file_is_its_owner_s_alone() {
        use std::os::unix::fs::PermissionsExt;
        let dir = tempfile::tempdir().expect("temp dir");
        let path = dir.path().join("token");
        let token = Token::random().expect("random");
        token.write_to(&path).expect("write");
        let mode = std::fs::metadata(&path)
            .expect("written")
            .permissions()
            .mode();
        assert_eq!(mode & 0o777, 0o600);
        let text = std::fs::read_to_string(&path).expect("read");
        assert_eq!(text.trim(), token.as_str());
    }
}
