//! The viewer's HTTP server (hyper on a single-threaded tokio runtime):
//! `GET /` is the page, `GET /three.module.min.js` and `GET
//! /OrbitControls.js` the three.js it draws with, `GET /session.json` what
//! it shows: for a replay the whole session at once (a
//! [`super::recording::Recording`]), so the page seeks anywhere; live,
//! `{"mode":"live","layout":...}`, telling it to follow `/frames`.
//! `GET /frames` is the Server-Sent Events stream: one `layout` event,
//! then one `frame` event per frame at the recorded pace (times `speed`),
//! over and over (`?once` for a single pass, which ends the stream). A
//! client that goes away ends only its stream. Live
//! ([`ViewServer::serve_live`]), `/frames` is the same `layout` event, the
//! latest `status` event (a JSON string: what the session is doing), then
//! every frame and status a [`LiveFeed`] publishes from when the client
//! connected; `POST /mark/NAME` passes an operator's mark the layout
//! offers (e.g. `calibrate`) to the session (204; 404 for any other).
//!
//! Why these limits ([`Limits`]): the server listens on the loopback, where
//! every local program and every page the browser opens can reach it. No
//! request has a body (a declared one is refused, 413, unread), headers are
//! capped in size and in the time they may take, the connections at once
//! are capped, the `Host` must be this machine's loopback name (a page on a
//! rebound DNS name is refused, 403) and a `POST` from a page of another
//! origin is refused (403). A viewer that falls behind skips frames rather
//! than holding them.

use std::convert::Infallible;
use std::net::SocketAddr;
use std::sync::mpsc::{sync_channel, Receiver, SyncSender, TrySendError};
use std::sync::{Arc, Mutex, PoisonError};
use std::time::Duration;

use bytes::Bytes;
use http_body_util::combinators::BoxBody;
use http_body_util::{BodyExt, Channel, Empty, Full};
use hyper::body::Incoming;
use hyper::header::{
    HeaderValue, CACHE_CONTROL, CONTENT_LENGTH, CONTENT_TYPE, HOST, ORIGIN, TRANSFER_ENCODING,
};
use hyper::{Method, Request, Response, StatusCode};
use hyper_util::rt::{TokioIo, TokioTimer};
use tokio::sync::{broadcast, Semaphore};

use super::protocol::Mark;
use super::recording::LiveDescription;
use super::{Pace, Replay, ViewLayout, ORBIT_CONTROLS_JS, THREE_JS, VIEWER_HTML};

/// Why the viewer could not start or serve.
#[derive(Debug, thiserror::Error)]
#[error("cannot listen on {addr}: {message}")]
pub struct ServeError {
    /// The address asked for (host:port).
    pub addr: String,
    /// Why it failed (the I/O error's text).
    pub message: String,
}

/// What one client may ask of the server.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limits {
    /// Connections served at once; one more is closed unanswered.
    pub max_connections: usize,
    /// The time a client has to send its request head.
    pub header_timeout: Duration,
    /// The request head's size, at most (hyper's floor is 8 KiB).
    pub max_header_bytes: usize,
}

impl Default for Limits {
    fn default() -> Self {
        Self {
            // A page, its event stream and a mark, for a few tabs.
            max_connections: 32,
            header_timeout: Duration::from_secs(10),
            max_header_bytes: 16 * 1024,
        }
    }
}

/// Events a viewer may fall behind by before it skips some.
const VIEWER_BACKLOG: usize = 256;

/// Statuses a viewer may fall behind by: many more than come while a
/// viewer reads one frame.
const STATUS_BACKLOG: usize = 64;

/// Marks from the page not yet taken by the session; past them, 503.
const MARK_BACKLOG: usize = 8;

/// A bound server, not yet serving.
pub struct ViewServer {
    listener: std::net::TcpListener,
    addr: SocketAddr,
    limits: Limits,
}

/// What the server serves.
enum Site {
    Replay {
        replay: Arc<Replay>,
        speed: f64,
        session: Bytes,
    },
    Live {
        feed: Arc<LiveFeed>,
        session: Bytes,
    },
}

type Body = BoxBody<Bytes, Infallible>;

impl ViewServer {
    /// Binds `addr` (`127.0.0.1:0` picks a free port).
    pub fn bind(addr: &str) -> Result<Self, ServeError> {
        let fail = |e: std::io::Error| ServeError {
            addr: addr.to_string(),
            message: e.to_string(),
        };
        let listener = std::net::TcpListener::bind(addr).map_err(fail)?;
        let local = listener.local_addr().map_err(fail)?;
        Ok(Self {
            listener,
            addr: local,
            limits: Limits::default(),
        })
    }

    /// Serves within `limits` rather than the defaults.
    pub fn with_limits(mut self, limits: Limits) -> Self {
        self.limits = limits;
        self
    }

    /// The address it listens on.
    pub fn local_addr(&self) -> Option<SocketAddr> {
        Some(self.addr)
    }

    /// Serves `replay` at `speed` (`/frames`) and `session_json`, the
    /// whole session for the page (`/session.json`: a serialised
    /// [`super::recording::Recording`]), until the process ends.
    pub fn serve(
        self,
        replay: Arc<Replay>,
        session_json: Bytes,
        speed: f64,
    ) -> Result<(), ServeError> {
        self.run(Site::Replay {
            replay,
            speed,
            session: session_json,
        })
    }

    /// Serves the page, `feed` and the page's marks until the process ends.
    pub fn serve_live(self, feed: Arc<LiveFeed>) -> Result<(), ServeError> {
        // Names and indices: it always serialises.
        let session = serde_json::to_vec(&LiveDescription::new(&feed.layout)).unwrap_or_default();
        self.run(Site::Live {
            feed,
            session: Bytes::from(session),
        })
    }

    fn run(self, site: Site) -> Result<(), ServeError> {
        let fail = |e: std::io::Error| ServeError {
            addr: self.addr.to_string(),
            message: e.to_string(),
        };
        let runtime = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .map_err(fail)?;
        self.listener.set_nonblocking(true).map_err(fail)?;
        let site = Arc::new(site);
        let (addr, limits) = (self.addr, self.limits);
        runtime.block_on(async move {
            let listener = tokio::net::TcpListener::from_std(self.listener).map_err(fail)?;
            accept(listener, site, addr, limits).await;
            Ok(())
        })
    }
}

async fn accept(
    listener: tokio::net::TcpListener,
    site: Arc<Site>,
    addr: SocketAddr,
    limits: Limits,
) {
    let permits = Arc::new(Semaphore::new(limits.max_connections));
    loop {
        let tcp = match listener.accept().await {
            Ok((tcp, _)) => tcp,
            Err(_) => {
                // Out of descriptors, say: let the open connections end
                // rather than spin.
                tokio::time::sleep(Duration::from_millis(50)).await;
                continue;
            }
        };
        let Ok(permit) = Arc::clone(&permits).try_acquire_owned() else {
            drop(tcp);
            continue;
        };
        let site = Arc::clone(&site);
        tokio::spawn(async move {
            let service = hyper::service::service_fn(move |request: Request<Incoming>| {
                let response = respond(&site, &request, addr);
                async move { Ok::<_, Infallible>(response) }
            });
            // A client that breaks the limits or hangs up just goes.
            let _ = hyper::server::conn::http1::Builder::new()
                .timer(TokioTimer::new())
                .header_read_timeout(limits.header_timeout)
                .max_buf_size(limits.max_header_bytes)
                .keep_alive(false)
                .title_case_headers(true)
                .serve_connection(TokioIo::new(tcp), service)
                .await;
            drop(permit);
        });
    }
}

fn respond(site: &Site, request: &Request<Incoming>, addr: SocketAddr) -> Response<Body> {
    if let Some(refusal) = refuse(request, addr) {
        return refusal;
    }
    let path = request.uri().path();
    let query = request.uri().query().unwrap_or("");
    match (request.method(), path, site) {
        (&Method::POST, _, Site::Live { feed, .. }) if path.starts_with("/mark/") => {
            match feed.mark(&path["/mark/".len()..]) {
                Some(true) => empty(StatusCode::NO_CONTENT),
                Some(false) => text(
                    StatusCode::SERVICE_UNAVAILABLE,
                    "the session is busy: try again",
                ),
                None => text(StatusCode::NOT_FOUND, "not found"),
            }
        }
        (&Method::GET, "/" | "/index.html", _) => {
            content(VIEWER_HTML.as_bytes(), "text/html; charset=utf-8")
        }
        (&Method::GET, "/three.module.min.js", _) => {
            content(THREE_JS.as_bytes(), "text/javascript; charset=utf-8")
        }
        (&Method::GET, "/OrbitControls.js", _) => content(
            ORBIT_CONTROLS_JS.as_bytes(),
            "text/javascript; charset=utf-8",
        ),
        (
            &Method::GET,
            "/session.json",
            Site::Replay { session, .. } | Site::Live { session, .. },
        ) => {
            let mut response = Response::new(Full::new(session.clone()).boxed());
            response
                .headers_mut()
                .insert(CONTENT_TYPE, HeaderValue::from_static("application/json"));
            response
        }
        (&Method::GET, "/frames", Site::Live { feed, .. }) => event_stream(live_events(feed)),
        (&Method::GET, "/frames", Site::Replay { replay, speed, .. }) => {
            let once = query.split('&').any(|p| p == "once");
            event_stream(replay_events(Arc::clone(replay), *speed, once))
        }
        _ => text(StatusCode::NOT_FOUND, "not found"),
    }
}

/// The refusal a request earns before it is looked at, if any.
fn refuse(request: &Request<Incoming>, addr: SocketAddr) -> Option<Response<Body>> {
    let headers = request.headers();
    let declared = headers
        .get(CONTENT_LENGTH)
        .is_some_and(|v| v.as_bytes() != b"0");
    if declared || headers.contains_key(TRANSFER_ENCODING) {
        return Some(text(
            StatusCode::PAYLOAD_TOO_LARGE,
            "no request here has a body",
        ));
    }
    let host = headers.get(HOST).and_then(|h| h.to_str().ok());
    if !host.is_some_and(|h| is_local_authority(h, addr, false)) {
        return Some(text(
            StatusCode::FORBIDDEN,
            "the viewer answers only to its loopback address (Host)",
        ));
    }
    if request.method() != Method::GET {
        // A browser names the page that sends a POST; another program
        // names none.
        if let Some(origin) = headers.get(ORIGIN) {
            let same = origin
                .to_str()
                .ok()
                .and_then(|o| o.strip_prefix("http://"))
                .is_some_and(|o| is_local_authority(o, addr, true));
            if !same {
                return Some(text(
                    StatusCode::FORBIDDEN,
                    "marks come only from the viewer's own page (Origin)",
                ));
            }
        }
    }
    None
}

/// Whether `authority` (`host[:port]`) names this server on the loopback:
/// `localhost`, `127.0.0.1`, `[::1]` or the address it is bound to, and
/// its port (`port_required`: as an origin names it, unless 80).
fn is_local_authority(authority: &str, addr: SocketAddr, port_required: bool) -> bool {
    let (host, port) = match authority.rsplit_once(':') {
        // An IPv6 literal without a port has colons only inside brackets.
        Some((host, port)) if !port.contains(']') => (host, Some(port)),
        _ => (authority, None),
    };
    let port_ok = match port {
        Some(p) => p.parse::<u16>().ok() == Some(addr.port()),
        None => !port_required || addr.port() == 80,
    };
    let bound = match addr {
        SocketAddr::V4(a) => a.ip().to_string(),
        SocketAddr::V6(a) => format!("[{}]", a.ip()),
    };
    let host_ok = host.eq_ignore_ascii_case("localhost")
        || host == "127.0.0.1"
        || host == "[::1]"
        || host == bound;
    port_ok && host_ok
}

/// A 200 with a body compiled into the binary.
fn content(body: &'static [u8], content_type: &'static str) -> Response<Body> {
    let mut response = Response::new(Full::new(Bytes::from_static(body)).boxed());
    response
        .headers_mut()
        .insert(CONTENT_TYPE, HeaderValue::from_static(content_type));
    response
}

fn empty(status: StatusCode) -> Response<Body> {
    let mut response = Response::new(Empty::new().boxed());
    *response.status_mut() = status;
    response
}

fn text(status: StatusCode, body: &'static str) -> Response<Body> {
    let mut response = Response::new(Full::new(Bytes::from_static(body.as_bytes())).boxed());
    *response.status_mut() = status;
    response.headers_mut().insert(
        CONTENT_TYPE,
        HeaderValue::from_static("text/plain; charset=utf-8"),
    );
    response
}

fn event_stream(body: Channel<Bytes>) -> Response<Body> {
    let mut response = Response::new(body.boxed());
    let headers = response.headers_mut();
    headers.insert(CONTENT_TYPE, HeaderValue::from_static("text/event-stream"));
    headers.insert(CACHE_CONTROL, HeaderValue::from_static("no-cache"));
    response
}

/// One Server-Sent Event: its name and its JSON data.
fn event(name: &str, json: &str) -> Bytes {
    Bytes::from(format!("event: {name}\ndata: {json}\n\n"))
}

fn layout_event(layout: &ViewLayout) -> Bytes {
    // A layout is names and indices: it always serialises.
    event("layout", &serde_json::to_string(layout).unwrap_or_default())
}

/// Frames of an event stream are sent one by one, each as it is made; the
/// client reads them at its pace.
const STREAM_BUFFER: usize = 16;

/// The live stream: the layout, the latest status, then what the feed
/// publishes: every status, and the frames this viewer keeps up with.
fn live_events(feed: &Arc<LiveFeed>) -> Channel<Bytes> {
    let (mut tx, body) = Channel::new(STREAM_BUFFER);
    // Subscribed now: what is published from here on reaches this viewer.
    let subscribed = feed.subscribe();
    let layout = layout_event(&feed.layout);
    tokio::spawn(async move {
        if tx.send_data(layout).await.is_err() {
            return;
        }
        let Some(Subscription {
            status,
            mut statuses,
            mut frames,
        }) = subscribed
        else {
            return;
        };
        if let Some(status) = status {
            if tx.send_data(status).await.is_err() {
                return;
            }
        }
        // Each stream is drained to its end: the feed closes both at once.
        let (mut statuses_open, mut frames_open) = (true, true);
        while statuses_open || frames_open {
            let (event, open) = tokio::select! {
                biased;
                status = statuses.recv(), if statuses_open => (status, &mut statuses_open),
                frame = frames.recv(), if frames_open => (frame, &mut frames_open),
            };
            match event {
                Ok(event) => {
                    if tx.send_data(event).await.is_err() {
                        return;
                    }
                }
                // Frames fell behind (a status hardly can: a few a second).
                Err(broadcast::error::RecvError::Lagged(_)) => {}
                Err(broadcast::error::RecvError::Closed) => *open = false,
            }
        }
    });
    body
}

/// The replay: the layout, then the frames at their pace, once or over and
/// over.
fn replay_events(replay: Arc<Replay>, speed: f64, once: bool) -> Channel<Bytes> {
    let (mut tx, body) = Channel::new(STREAM_BUFFER);
    tokio::spawn(async move {
        if tx.send_data(layout_event(&replay.layout)).await.is_err() {
            return;
        }
        let Some(first) = replay.frames.first() else {
            return;
        };
        loop {
            let pace = Pace::start(first.time_s, speed);
            for frame in &replay.frames {
                tokio::time::sleep_until(pace.due(frame.time_s).into()).await;
                let Ok(json) = serde_json::to_string(frame) else {
                    return;
                };
                if tx.send_data(event("frame", &json)).await.is_err() {
                    return;
                }
            }
            if once {
                return;
            }
        }
    });
    body
}

/// Frames fused live and the session's status, handed to every connected
/// viewer as they come; the operator's marks from the page, to whoever runs
/// the session.
pub struct LiveFeed {
    layout: ViewLayout,
    /// `None` once the feed has ended.
    events: Mutex<Option<Events>>,
    marks: Option<SyncSender<Mark>>,
}

/// Two streams: frames a viewer may skip when it falls behind (the next
/// one replaces them), statuses it must not (each says something new).
struct Events {
    frames: broadcast::Sender<Bytes>,
    statuses: broadcast::Sender<Bytes>,
    /// The latest status, for a viewer that connects after it was said.
    status: Option<Bytes>,
}

/// What a viewer gets: the status so far, then both streams.
struct Subscription {
    status: Option<Bytes>,
    statuses: broadcast::Receiver<Bytes>,
    frames: broadcast::Receiver<Bytes>,
}

impl LiveFeed {
    /// A feed for viewers of `layout`, nothing sent yet and no marks taken (see [`LiveFeed::with_marks`]).
    pub fn new(layout: ViewLayout) -> Self {
        Self {
            layout,
            events: Mutex::new(Some(Events {
                frames: broadcast::channel(VIEWER_BACKLOG).0,
                statuses: broadcast::channel(STATUS_BACKLOG).0,
                status: None,
            })),
            marks: None,
        }
    }

    /// Lets the page send `marks` (`POST /mark/NAME`); they arrive on the
    /// receiver.
    pub fn with_marks(mut self, marks: &[Mark]) -> (Self, Receiver<Mark>) {
        let (tx, rx) = sync_channel(MARK_BACKLOG);
        self.layout.marks = marks.iter().map(|m| m.as_str()).collect();
        self.marks = Some(tx);
        (self, rx)
    }

    /// Sends `frame` to every viewer connected now.
    pub fn publish(&self, frame: &super::ViewFrame) {
        let Ok(json) = serde_json::to_string(frame) else {
            return;
        };
        if let Some(events) = lock(&self.events).as_ref() {
            // No viewer is no error.
            let _ = events.frames.send(event("frame", &json));
        }
    }

    /// Tells every viewer, now and later, what the session is doing.
    pub fn status(&self, text: &str) {
        let Ok(json) = serde_json::to_string(text) else {
            return;
        };
        let status = event("status", &json);
        if let Some(events) = lock(&self.events).as_mut() {
            events.status = Some(status.clone());
            let _ = events.statuses.send(status);
        }
    }

    /// The viewers connected now.
    pub fn viewers(&self) -> usize {
        lock(&self.events)
            .as_ref()
            .map_or(0, |e| e.frames.receiver_count())
    }

    /// Ends every viewer's stream, and those of viewers yet to come.
    pub fn close(&self) {
        *lock(&self.events) = None;
    }

    /// The latest status and the events from now on; `None` once ended.
    fn subscribe(&self) -> Option<Subscription> {
        let events = lock(&self.events);
        let events = events.as_ref()?;
        Some(Subscription {
            status: events.status.clone(),
            statuses: events.statuses.subscribe(),
            frames: events.frames.subscribe(),
        })
    }

    /// Passes on the page's mark `name`: `None` when the page may not send
    /// it (or nobody listens any more), `Some(false)` when the session has
    /// not taken the last ones yet.
    fn mark(&self, name: &str) -> Option<bool> {
        let allowed = self.layout.marks.contains(&name);
        let mark = Mark::ALL.into_iter().find(|m| m.as_str() == name)?;
        let marks = self.marks.as_ref().filter(|_| allowed)?;
        match marks.try_send(mark) {
            Ok(()) => Some(true),
            Err(TrySendError::Full(_)) => Some(false),
            Err(TrySendError::Disconnected(_)) => None,
        }
    }
}

/// A poisoned lock still holds valid data here (a sender, an event): the
/// holder that panicked changed nothing half-way.
fn lock<T>(m: &Mutex<T>) -> std::sync::MutexGuard<'_, T> {
    m.lock().unwrap_or_else(PoisonError::into_inner)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{ViewFrame, ViewLayout};
    use nalgebra::Vector3;
    use skelfuse_core::skeleton::{Joint, Pose};
    use std::io::{Read, Write};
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

    /// `head` sent as it is (it ends the head itself); the whole response.
    fn raw(addr: SocketAddr, head: &str) -> String {
        let mut s = TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(20))).unwrap();
        s.write_all(head.as_bytes()).unwrap();
        let mut text = Vec::new();
        // A server that closes on a request it refuses may reset the
        // connection: what came before is the answer.
        let _ = s.read_to_end(&mut text);
        String::from_utf8_lossy(&text).into_owned()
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
        std::thread::spawn(move || server.serve(served, Bytes::from_static(b"{}"), 10.0));

        let page = get(addr, "/");
        assert!(page.starts_with("HTTP/1.1 200"), "{page}");
        for id in ["play", "scrub", "time", "show-kinect"] {
            assert!(page.contains(&format!("id=\"{id}\"")), "#{id}");
        }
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
        let addr = serve_feed(Arc::clone(&feed), Limits::default());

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
        let addr = serve_feed(feed, Limits::default());
        assert!(post(addr, "/mark/calibrate").starts_with("HTTP/1.1 404"));
    }

    #[test]
    fn a_live_feed_reaches_the_viewer_connected_until_it_ends() {
        let pose = Pose::from_positions([Vector3::new(0.0, 1.0, 2.0); Joint::COUNT]);
        let feed = Arc::new(LiveFeed::new(ViewLayout::new(vec!["knee".into()])));
        let addr = serve_feed(Arc::clone(&feed), Limits::default());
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

    fn live_server(limits: Limits) -> (SocketAddr, Receiver<Mark>) {
        let layout = ViewLayout::new(vec!["knee".into()]);
        let (feed, marks) = LiveFeed::new(layout).with_marks(&[Mark::Calibrate]);
        (serve_feed(Arc::new(feed), limits), marks)
    }

    /// `feed` served live on a free loopback port, on its own thread.
    fn serve_feed(feed: Arc<LiveFeed>, limits: Limits) -> SocketAddr {
        let server = ViewServer::bind("127.0.0.1:0").unwrap().with_limits(limits);
        let addr = server.local_addr().unwrap();
        std::thread::spawn(move || server.serve_live(feed));
        addr
    }

    #[test]
    fn a_declared_body_is_refused_unread_and_the_server_goes_on() {
        let (addr, marks) = live_server(Limits::default());
        for head in [
            "GET / HTTP/1.1\r\nHost: localhost\r\nContent-Length: 1000000000000\r\n\r\n",
            "POST /mark/calibrate HTTP/1.1\r\nHost: localhost\r\nContent-Length: 1000000000000\r\n\r\n",
            "POST /mark/calibrate HTTP/1.1\r\nHost: localhost\r\nTransfer-Encoding: chunked\r\n\r\n",
        ] {
            let start = Instant::now();
            let reply = raw(addr, head);
            assert!(reply.starts_with("HTTP/1.1 413"), "{head:?}: {reply}");
            assert!(start.elapsed() < Duration::from_secs(5));
        }
        assert!(marks.try_recv().is_err(), "no mark from a refused request");
        assert!(get(addr, "/").starts_with("HTTP/1.1 200"));
    }

    #[test]
    fn marks_only_from_the_page_s_own_origin_and_only_to_a_loopback_host() {
        let (addr, marks) = live_server(Limits::default());
        let post = |host: &str, origin: &str| {
            raw(
                addr,
                &format!("POST /mark/calibrate HTTP/1.1\r\nHost: {host}\r\n{origin}Content-Length: 0\r\n\r\n"),
            )
        };
        let port = addr.port();
        let here = format!("127.0.0.1:{port}");
        assert!(post(&here, "Origin: http://evil.example\r\n").starts_with("HTTP/1.1 403"));
        assert!(
            post(&here, &format!("Origin: http://evil.example:{port}\r\n"))
                .starts_with("HTTP/1.1 403")
        );
        assert!(post(&here, "Origin: http://localhost:1\r\n").starts_with("HTTP/1.1 403"));
        assert!(post(&here, "Origin: null\r\n").starts_with("HTTP/1.1 403"));
        // DNS rebinding: the attacker's name, resolved to the loopback.
        assert!(post(&format!("evil.example:{port}"), "").starts_with("HTTP/1.1 403"));
        assert!(get_with_host(addr, &format!("evil.example:{port}")).starts_with("HTTP/1.1 403"));
        assert!(get_with_host(addr, "localhost:1").starts_with("HTTP/1.1 403"));
        assert!(marks.try_recv().is_err(), "no mark from a refused request");
        for (host, origin) in [
            (here.clone(), format!("Origin: http://{here}\r\n")),
            (
                format!("localhost:{port}"),
                format!("Origin: http://localhost:{port}\r\n"),
            ),
            (here.clone(), String::new()),
        ] {
            assert!(
                post(&host, &origin).starts_with("HTTP/1.1 204"),
                "{host} {origin}"
            );
            assert_eq!(
                marks.recv_timeout(Duration::from_secs(5)),
                Ok(Mark::Calibrate)
            );
        }
    }

    fn get_with_host(addr: SocketAddr, host: &str) -> String {
        raw(addr, &format!("GET / HTTP/1.1\r\nHost: {host}\r\n\r\n"))
    }

    #[test]
    fn slow_or_oversized_heads_and_connections_past_the_cap_are_closed() {
        let limits = Limits {
            max_connections: 2,
            header_timeout: Duration::from_millis(500),
            max_header_bytes: 8 * 1024,
        };
        let (addr, _marks) = live_server(limits);
        let huge = format!(
            "GET / HTTP/1.1\r\nHost: localhost\r\nX-Big: {}\r\n\r\n",
            "a".repeat(64 * 1024)
        );
        let reply = raw(addr, &huge);
        assert!(!reply.contains("200 OK"), "{reply}");
        // Two idle clients hold both places: a third is closed at once.
        let idle: Vec<TcpStream> = (0..2).map(|_| TcpStream::connect(addr).unwrap()).collect();
        std::thread::sleep(Duration::from_millis(100));
        let start = Instant::now();
        assert_eq!(raw(addr, "GET / HTTP/1.1\r\nHost: localhost\r\n\r\n"), "");
        assert!(start.elapsed() < Duration::from_millis(400));
        // Past the head's time the idle ones are closed, and the places
        // free again.
        for mut s in idle {
            let mut rest = Vec::new();
            let _ = s.read_to_end(&mut rest);
            assert!(start.elapsed() < Duration::from_secs(5), "not timed out");
        }
        std::thread::sleep(Duration::from_millis(100));
        assert!(get(addr, "/").starts_with("HTTP/1.1 200"));
    }

    #[test]
    fn a_viewer_that_falls_behind_skips_frames_but_no_status() {
        let pose = Pose::from_positions([Vector3::new(0.0, 1.0, 2.0); Joint::COUNT]);
        let feed = Arc::new(LiveFeed::new(ViewLayout::new(vec!["knee".into()])));
        let addr = serve_feed(Arc::clone(&feed), Limits::default());
        let mut s = TcpStream::connect(addr).unwrap();
        write!(s, "GET /frames HTTP/1.1\r\nHost: localhost\r\n\r\n").unwrap();
        let start = Instant::now();
        while feed.viewers() == 0 {
            assert!(start.elapsed() < Duration::from_secs(5), "no viewer");
            std::thread::sleep(Duration::from_millis(5));
        }
        // Published faster than anyone reads: the viewer reads nothing yet.
        let sent = 20 * VIEWER_BACKLOG;
        for k in 0..sent {
            feed.publish(&ViewFrame::new(k as f64, &pose, &[k as f64]));
            if k % 1000 == 0 {
                feed.status(&format!("status {k}"));
            }
        }
        feed.close();
        let mut text = String::new();
        s.read_to_string(&mut text).unwrap();
        let frames = text.matches("event: frame").count();
        let statuses: Vec<&str> = text
            .lines()
            .filter_map(|l| l.strip_prefix("data: \"status "))
            .collect();
        assert!(frames < sent, "{frames} of {sent}: none skipped");
        assert!(frames >= VIEWER_BACKLOG, "{frames}");
        assert_eq!(statuses.len(), sent.div_ceil(1000), "{statuses:?}");
    }

    /// The head of a response and its body.
    fn split(response: &str) -> (&str, &str) {
        response.split_once("\r\n\r\n").unwrap_or((response, ""))
    }

    #[test]
    fn three_js_is_served_from_here_as_javascript() {
        let feed = Arc::new(LiveFeed::new(ViewLayout::new(vec![])));
        let addr = serve_feed(feed, Limits::default());
        for (path, body) in [
            ("/three.module.min.js", THREE_JS),
            ("/OrbitControls.js", ORBIT_CONTROLS_JS),
        ] {
            let response = get(addr, path);
            let (head, served) = split(&response);
            assert!(head.starts_with("HTTP/1.1 200"), "{path}: {head}");
            assert!(
                head.contains("Content-Type: text/javascript"),
                "{path}: {head}"
            );
            assert_eq!(served.len(), body.len(), "{path}");
        }
        assert!(THREE_JS.contains("const t=\"170\""), "three.js 0.170");
        // The page asks for nothing elsewhere: three through the import
        // map, every other URL its own.
        let page = get(addr, "/");
        assert!(
            page.contains(r#""three": "./three.module.min.js""#),
            "{page}"
        );
        for outside in ["http://", "https://", "//cdn", "unpkg", "jsdelivr"] {
            assert!(!VIEWER_HTML.contains(outside), "{outside}");
        }
        let response = get(addr, "/session.json");
        let (head, body) = split(&response);
        assert!(head.contains("Content-Type: application/json"), "{head}");
        let live: serde_json::Value = serde_json::from_str(body).unwrap();
        assert_eq!(live["mode"], "live");
        assert_eq!(live["layout"]["joints"].as_array().map(Vec::len), Some(15));
    }

    #[test]
    fn a_replay_serves_the_whole_session_once() {
        use crate::recording::{FusedOutput, RecordingOptions};
        let dir = tempfile::tempdir().unwrap();
        // 4 s at 100 Hz, the fuse output files.
        let times: Vec<f64> = (0..400).map(|k| 20.0 + k as f64 / 100.0).collect();
        let pose = Pose::from_positions([Vector3::new(0.1, 1.0, 2.0); Joint::COUNT]);
        skelfuse_io::results::skeleton_csv::write_skeleton_csv(
            &dir.path().join("skeleton.csv"),
            &times,
            &vec![pose; times.len()],
        )
        .unwrap();
        let columns = skelfuse_io::session::REFERENCE_COLUMNS
            .iter()
            .flat_map(|c| {
                [
                    (c.to_string(), vec![12.34; times.len()]),
                    (c.replace("_deg", "_velocity_dps"), vec![-5.0; times.len()]),
                ]
            })
            .collect();
        let series = skelfuse_core::eval::angles::AngleSeries {
            time_s: times.clone(),
            columns,
        };
        skelfuse_io::results::angles_csv::write_angles_csv(&dir.path().join("angles.csv"), &series)
            .unwrap();
        std::fs::write(dir.path().join("report.json"), r#"{"motion_s":[21.5,24]}"#).unwrap();
        let options = RecordingOptions {
            from_s: 21.0,
            ..RecordingOptions::default()
        };
        let output = FusedOutput::read(dir.path(), &options).unwrap();
        let layout = ViewLayout::new(vec!["knee".into()]);
        let json = serde_json::to_vec(&output.recording(layout.clone(), 0.5, 50.0)).unwrap();
        let replay = Arc::new(Replay::new(layout, output.frames(), 50.0));
        let server = ViewServer::bind("127.0.0.1:0").unwrap();
        let addr = server.local_addr().unwrap();
        std::thread::spawn(move || server.serve(replay, json.into(), 1.0));

        let response = get(addr, "/session.json");
        let (head, body) = split(&response);
        assert!(head.starts_with("HTTP/1.1 200"), "{head}");
        assert!(head.contains("Content-Type: application/json"), "{head}");
        let session: serde_json::Value = serde_json::from_str(body).unwrap();
        let frames = 150; // 21..24 s at 50 Hz
        let length = |v: &serde_json::Value| v.as_array().map_or(0, Vec::len);
        assert_eq!(session["mode"], "replay");
        assert_eq!(session["speed"], 0.5);
        assert_eq!(session["start_s"], 21.5, "report.json's motion");
        assert_eq!(length(&session["fused"]["time_s"]), frames);
        assert_eq!(session["fused"]["time_s"][1], 21.02);
        assert_eq!(length(&session["fused"]["joints_mm"]), frames * 45);
        assert_eq!(session["fused"]["joints_mm"][0], 100);
        for k in 0..4 {
            assert_eq!(length(&session["angles"]["deg"][k]), frames);
            assert_eq!(session["angles"]["deg"][k][0], 12.3);
            assert_eq!(length(&session["angles"]["velocity_dps"][k]), frames);
        }
        assert!(session["kinect"].is_null());
        assert_eq!(
            session["kinect_note"],
            "the fuse output has no kinect_skeleton.csv"
        );
        assert_eq!(length(&session["events"]), 0);
        assert_eq!(length(&session["layout"]["links"]), 14);
    }
}
