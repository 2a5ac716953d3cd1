//! The viewer's HTTP server (tiny_http): `GET /` is the page, `GET /frames`
//! the Server-Sent Events stream: one `layout` event, then one `frame`
//! event per frame at the recorded pace (times `speed`), over and over
//! (`?once` for a single pass, which ends the stream). Each client gets its
//! own thread; a client that goes away ends only its stream.

use std::io::Write;
use std::net::SocketAddr;
use std::sync::Arc;
use std::time::{Duration, Instant};

use super::{Replay, VIEWER_HTML};

/// Why the viewer could not start.
#[derive(Debug, thiserror::Error)]
#[error("cannot listen on {addr}: {message}")]
pub struct ServeError {
    pub addr: String,
    pub message: String,
}

/// A bound server, not yet serving.
pub struct ViewServer {
    server: tiny_http::Server,
}

impl ViewServer {
    /// Binds `addr` (`127.0.0.1:0` picks a free port).
    pub fn bind(addr: &str) -> Result<Self, ServeError> {
        tiny_http::Server::http(addr)
            .map(|server| Self { server })
            .map_err(|e| ServeError {
                addr: addr.to_string(),
                message: e.to_string(),
            })
    }

    /// The address it listens on.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        self.server.server_addr().to_ip()
    }

    /// Serves until the process ends.
    pub fn serve(self, replay: Arc<Replay>, speed: f64) {
        for request in self.server.incoming_requests() {
            let replay = Arc::clone(&replay);
            std::thread::spawn(move || respond(request, &replay, speed));
        }
    }
}

fn respond(request: tiny_http::Request, replay: &Replay, speed: f64) {
    let url = request.url().to_string();
    let (path, query) = url.split_once('?').unwrap_or((&url, ""));
    match path {
        "/" | "/index.html" => {
            let page = tiny_http::Response::from_string(VIEWER_HTML)
                .with_header(header("Content-Type", "text/html; charset=utf-8"));
            // A client that hangs up has nothing left to be told.
            let _ = request.respond(page);
        }
        "/frames" => {
            let once = query.split('&').any(|p| p == "once");
            let mut out = request.into_writer();
            // A write error is the client leaving: its stream just ends.
            let _ = stream(&mut out, replay, speed, once);
        }
        _ => {
            let _ = request
                .respond(tiny_http::Response::from_string("not found").with_status_code(404));
        }
    }
}

fn header(name: &str, value: &str) -> tiny_http::Header {
    // Both are fixed ASCII strings of this module, which tiny_http accepts.
    tiny_http::Header::from_bytes(name.as_bytes(), value.as_bytes())
        .unwrap_or_else(|_| unreachable!("a fixed ASCII header"))
}

/// Writes the HTTP head and the events; paced by the frames' times.
fn stream(out: &mut dyn Write, replay: &Replay, speed: f64, once: bool) -> std::io::Result<()> {
    write!(
        out,
        "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-cache\r\nConnection: close\r\n\r\n"
    )?;
    let layout = serde_json::to_string(&replay.layout).map_err(std::io::Error::other)?;
    write!(out, "event: layout\ndata: {layout}\n\n")?;
    out.flush()?;
    let Some(first) = replay.frames.first() else {
        return Ok(());
    };
    loop {
        let start = Instant::now();
        for frame in &replay.frames {
            let due = Duration::from_secs_f64(((frame.time_s - first.time_s) / speed).max(0.0));
            if let Some(wait) = due.checked_sub(start.elapsed()) {
                std::thread::sleep(wait);
            }
            let json = serde_json::to_string(frame).map_err(std::io::Error::other)?;
            write!(out, "event: frame\ndata: {json}\n\n")?;
            out.flush()?;
        }
        if once {
            return Ok(());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::live::{ViewFrame, ViewLayout};
    use crate::skeleton::{Joint, Pose};
    use nalgebra::Vector3;
    use std::io::Read;
    use std::net::TcpStream;

    fn get(addr: SocketAddr, path: &str) -> String {
        let mut s = TcpStream::connect(addr).unwrap();
        write!(
            s,
            "GET {path} HTTP/1.1\r\nHost: localhost\r\nConnection: close\r\n\r\n"
        )
        .unwrap();
        let mut text = String::new();
        s.read_to_string(&mut text).unwrap();
        text
    }

    #[test]
    fn the_page_and_one_pass_of_the_frames_at_their_pace() {
        let pose = Pose::from_positions(std::array::from_fn(|k| Vector3::new(k as f64, 1.0, 2.0)));
        // 2 s of frames at 10 Hz, replayed 10 times faster: 0.2 s.
        let frames: Vec<ViewFrame> = (0..20)
            .map(|k| ViewFrame::new(k as f64 * 0.1, &pose, &[k as f64]))
            .collect();
        let replay = Arc::new(Replay::new(
            ViewLayout::new(vec!["knee".into()]),
            frames,
            50.0,
        ));
        let server = ViewServer::bind("127.0.0.1:0").unwrap();
        let addr = server.local_addr().unwrap();
        let served = Arc::clone(&replay);
        std::thread::spawn(move || server.serve(served, 10.0));

        let page = get(addr, "/");
        assert!(page.starts_with("HTTP/1.1 200"), "{page}");
        assert!(page.contains("<canvas id=\"front\""));
        assert!(get(addr, "/nothing").starts_with("HTTP/1.1 404"));

        let start = Instant::now();
        let stream = get(addr, "/frames?once");
        let took = start.elapsed().as_secs_f64();
        assert!(
            stream.contains("Content-Type: text/event-stream"),
            "{stream}"
        );
        let data: Vec<&str> = stream
            .lines()
            .filter_map(|l| l.strip_prefix("data: "))
            .collect();
        assert_eq!(data.len(), 1 + replay.frames.len());
        let layout: serde_json::Value = serde_json::from_str(data[0]).unwrap();
        assert_eq!(layout["joints"][Joint::Torso.index()], "torso");
        for (line, frame) in data[1..].iter().zip(&replay.frames) {
            assert_eq!(*line, serde_json::to_string(frame).unwrap());
        }
        // The last frame is due 1.9 s / 10 after the first.
        assert!(took >= 0.18, "not paced: {took} s");
    }
}
