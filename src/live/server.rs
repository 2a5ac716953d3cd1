//! The viewer's HTTP server (tiny_http): `GET /` is the page, `GET /frames`
//! the Server-Sent Events stream: one `layout` event, then one `frame`
//! event per frame at the recorded pace (times `speed`), over and over
//! (`?once` for a single pass, which ends the stream). Each client gets its
//! own thread; a client that goes away ends only its stream. Live
//! ([`ViewServer::serve_live`]), `/frames` is the same `layout` event, the
//! latest `status` event (a JSON string: what the session is doing), then
//! every frame and status a [`LiveFeed`] publishes from when the client
//! connected; `POST /mark/NAME` passes an operator's mark the layout
//! offers (e.g. `calibrate`) to the session (204; 404 for any other).

use std::io::Write;
use std::net::SocketAddr;
use std::sync::mpsc::{channel, Receiver, Sender};
use std::sync::{Arc, Mutex, PoisonError};

use super::protocol::Mark;
use super::{Pace, Replay, ViewFrame, ViewLayout, VIEWER_HTML};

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

/// One Server-Sent Event: its name and its JSON data.
struct Sse {
    name: &'static str,
    json: String,
}

/// Frames fused live and the session's status, handed to every connected
/// viewer as they come; the operator's marks from the page, to whoever runs
/// the session.
pub struct LiveFeed {
    layout: ViewLayout,
    /// `None` once the feed has ended.
    subscribers: Mutex<Option<Vec<Sender<Arc<Sse>>>>>,
    /// The latest status, for a viewer that connects after it was said.
    status: Mutex<Option<Arc<Sse>>>,
    marks: Option<Mutex<Sender<Mark>>>,
}

impl LiveFeed {
    pub fn new(layout: ViewLayout) -> Self {
        Self {
            layout,
            subscribers: Mutex::new(Some(Vec::new())),
            status: Mutex::new(None),
            marks: None,
        }
    }

    /// Lets the page send `marks` (`POST /mark/NAME`); they arrive on the
    /// receiver.
    pub fn with_marks(mut self, marks: &[Mark]) -> (Self, Receiver<Mark>) {
        let (tx, rx) = channel();
        self.layout.marks = marks.iter().map(|m| m.as_str()).collect();
        self.marks = Some(Mutex::new(tx));
        (self, rx)
    }

    /// Sends `frame` to every viewer connected now; a viewer that has gone
    /// is forgotten.
    pub fn publish(&self, frame: &ViewFrame) {
        if let Ok(json) = serde_json::to_string(frame) {
            self.send(Arc::new(Sse {
                name: "frame",
                json,
            }));
        }
    }

    /// Tells every viewer, now and later, what the session is doing.
    pub fn status(&self, text: &str) {
        let Ok(json) = serde_json::to_string(text) else {
            return;
        };
        let event = Arc::new(Sse {
            name: "status",
            json,
        });
        *lock(&self.status) = Some(Arc::clone(&event));
        self.send(event);
    }

    fn send(&self, event: Arc<Sse>) {
        if let Some(subscribers) = lock(&self.subscribers).as_mut() {
            subscribers.retain(|s| s.send(Arc::clone(&event)).is_ok());
        }
    }

    /// The viewers connected now.
    pub fn viewers(&self) -> usize {
        lock(&self.subscribers).as_ref().map_or(0, Vec::len)
    }

    /// Ends every viewer's stream, and those of viewers yet to come.
    pub fn close(&self) {
        *lock(&self.subscribers) = None;
    }

    fn subscribe(&self) -> Option<Receiver<Arc<Sse>>> {
        let (tx, rx) = channel();
        if let Some(status) = lock(&self.status).as_ref() {
            // The receiver is right here: this cannot fail.
            let _ = tx.send(Arc::clone(status));
        }
        lock(&self.subscribers).as_mut()?.push(tx);
        Some(rx)
    }

    /// Passes on the page's mark `name`; false when the page may not send
    /// it (or nobody listens any more).
    fn mark(&self, name: &str) -> bool {
        let allowed = self.layout.marks.contains(&name);
        let mark = Mark::ALL.into_iter().find(|m| m.as_str() == name);
        match (&self.marks, mark) {
            (Some(tx), Some(mark)) if allowed => lock(tx).send(mark).is_ok(),
            _ => false,
        }
    }
}

/// A poisoned lock still holds valid data here (senders, an event): the
/// holder that panicked changed nothing half-way.
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

impl ViewServer {
    /// Serves the page, `feed` and the page's marks until the process ends.
    pub fn serve_live(self, feed: Arc<LiveFeed>) {
        for request in self.server.incoming_requests() {
            let feed = Arc::clone(&feed);
            std::thread::spawn(move || {
                let mark = (request.method() == &tiny_http::Method::Post)
                    .then(|| request.url().strip_prefix("/mark/").map(str::to_string))
                    .flatten();
                match mark {
                    Some(name) => {
                        let status = if feed.mark(&name) { 204 } else { 404 };
                        let _ = request.respond(tiny_http::Response::empty(status));
                    }
                    None => respond_with(request, |out, _| stream_live(out, &feed)),
                }
            });
        }
    }
}

fn respond(request: tiny_http::Request, replay: &Replay, speed: f64) {
    respond_with(request, |out, query| {
        let once = query.split('&').any(|p| p == "once");
        stream(out, replay, speed, once)
    });
}

/// The page, or the event stream `frames` writes, or 404.
fn respond_with(
    request: tiny_http::Request,
    frames: impl FnOnce(&mut dyn Write, &str) -> std::io::Result<()>,
) {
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
            let query = query.to_string();
            let mut out = request.into_writer();
            // A write error is the client leaving: its stream just ends.
            let _ = frames(&mut out, &query);
        }
        _ => {
            let _ = request
                .respond(tiny_http::Response::from_string("not found").with_status_code(404));
        }
    }
}

fn write_head(out: &mut dyn Write, layout: &ViewLayout) -> std::io::Result<()> {
    write!(
        out,
        "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\nCache-Control: no-cache\r\nConnection: close\r\n\r\n"
    )?;
    let layout = serde_json::to_string(layout).map_err(std::io::Error::other)?;
    write!(out, "event: layout\ndata: {layout}\n\n")?;
    out.flush()
}

/// Writes the HTTP head and the feed's frames until the feed ends.
fn stream_live(out: &mut dyn Write, feed: &LiveFeed) -> std::io::Result<()> {
    write_head(out, &feed.layout)?;
    let Some(frames) = feed.subscribe() else {
        return Ok(());
    };
    for event in frames {
        write!(out, "event: {}\ndata: {}\n\n", event.name, event.json)?;
        out.flush()?;
    }
    Ok(())
}

fn header(name: &str, value: &str) -> tiny_http::Header {
    // Both are fixed ASCII strings of this module, which tiny_http accepts.
    tiny_http::Header::from_bytes(name.as_bytes(), value.as_bytes())
        .unwrap_or_else(|_| unreachable!("a fixed ASCII header"))
}

/// Writes the HTTP head and the events; paced by the frames' times.
fn stream(out: &mut dyn Write, replay: &Replay, speed: f64, once: bool) -> std::io::Result<()> {
    write_head(out, &replay.layout)?;
    let Some(first) = replay.frames.first() else {
        return Ok(());
    };
    loop {
        let pace = Pace::start(first.time_s, speed);
        for frame in &replay.frames {
            pace.wait_for(frame.time_s);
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
    use std::time::{Duration, Instant};

    /// One request without a body; the whole response.
    fn request(addr: SocketAddr, method: &str, path: &str) -> String {
        let mut s = TcpStream::connect(addr).unwrap();
        write!(
            s,
            "{method} {path} HTTP/1.1\r\nHost: localhost\r\nContent-Length: 0\r\nConnection: close\r\n\r\n"
        )
        .unwrap();
        let mut text = String::new();
        s.read_to_string(&mut text).unwrap();
        text
    }

    fn get(addr: SocketAddr, path: &str) -> String {
        request(addr, "GET", path)
    }

    fn post(addr: SocketAddr, path: &str) -> String {
        request(addr, "POST", path)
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

    #[test]
    fn the_page_s_marks_reach_the_session_and_its_status_every_viewer() {
        let layout = ViewLayout::new(vec!["knee".into()]);
        let (feed, marks) = LiveFeed::new(layout).with_marks(&[Mark::Calibrate]);
        let feed = Arc::new(feed);
        let server = ViewServer::bind("127.0.0.1:0").unwrap();
        let addr = server.local_addr().unwrap();
        let served = Arc::clone(&feed);
        std::thread::spawn(move || server.serve_live(served));

        assert!(post(addr, "/mark/calibrate").starts_with("HTTP/1.1 204"));
        assert_eq!(
            marks.recv_timeout(Duration::from_secs(5)),
            Ok(Mark::Calibrate)
        );
        assert!(post(addr, "/mark/stand").starts_with("HTTP/1.1 404"));
        assert!(get(addr, "/mark/calibrate").starts_with("HTTP/1.1 404"));
        assert!(marks.try_recv().is_err(), "only the one mark");

        // Said before the viewer came: it still gets it, first.
        feed.status("recording; not calibrated yet");
        let client = std::thread::spawn(move || get(addr, "/frames"));
        let start = Instant::now();
        while feed.viewers() == 0 {
            assert!(start.elapsed() < Duration::from_secs(5), "no viewer");
            std::thread::sleep(Duration::from_millis(5));
        }
        feed.status("calibrated");
        feed.close();
        let text = client.join().unwrap();
        let events: Vec<&str> = text
            .lines()
            .filter_map(|l| l.strip_prefix("event: "))
            .collect();
        assert_eq!(events, ["layout", "status", "status"], "{text}");
        assert!(text.contains("\"marks\":[\"calibrate\"]"), "{text}");
        assert!(
            text.contains("data: \"recording; not calibrated yet\""),
            "{text}"
        );
        assert!(text.contains("data: \"calibrated\""), "{text}");
    }

    #[test]
    fn without_marks_the_page_may_send_none() {
        let feed = Arc::new(LiveFeed::new(ViewLayout::new(vec![])));
        let server = ViewServer::bind("127.0.0.1:0").unwrap();
        let addr = server.local_addr().unwrap();
        std::thread::spawn(move || server.serve_live(feed));
        assert!(post(addr, "/mark/calibrate").starts_with("HTTP/1.1 404"));
    }

    #[test]
    fn a_live_feed_reaches_the_viewer_connected_until_it_ends() {
        let pose = Pose::from_positions([Vector3::new(0.0, 1.0, 2.0); Joint::COUNT]);
        let feed = Arc::new(LiveFeed::new(ViewLayout::new(vec!["knee".into()])));
        let server = ViewServer::bind("127.0.0.1:0").unwrap();
        let addr = server.local_addr().unwrap();
        let served = Arc::clone(&feed);
        std::thread::spawn(move || server.serve_live(served));
        // Before anyone watches, frames go nowhere.
        feed.publish(&ViewFrame::new(0.0, &pose, &[1.0]));
        let client = std::thread::spawn(move || get(addr, "/frames"));
        let start = Instant::now();
        while feed.viewers() == 0 {
            assert!(start.elapsed() < Duration::from_secs(5), "no viewer");
            std::thread::sleep(Duration::from_millis(5));
        }
        let frames: Vec<ViewFrame> = (1..4)
            .map(|k| ViewFrame::new(k as f64, &pose, &[k as f64]))
            .collect();
        for f in &frames {
            feed.publish(f);
        }
        feed.close();
        let text = client.join().unwrap();
        let data: Vec<&str> = text
            .lines()
            .filter_map(|l| l.strip_prefix("data: "))
            .collect();
        assert_eq!(data.len(), 1 + frames.len(), "{text}");
        for (line, frame) in data[1..].iter().zip(&frames) {
            assert_eq!(*line, serde_json::to_string(frame).unwrap());
        }
        assert_eq!(feed.viewers(), 0);
    }
}
