//! pipetrack-viewer: a live web page of a running pipetrack (`pipetrack
//! view`, or `pipetrack sim --view ADDR`), for watching the robot follow
//! the pipe from a browser on the robot's network.
//!
//! **Consumes** the topics of a running system (or of `pipetrack sim`) as
//! one more observer, like the recorder: `frames`, `detections`, `track`,
//! `commands`, `sim_truth` (simulation only) and every stage's
//! `heartbeat/<stage>`. It never publishes.
//!
//! **Produces** HTTP/1.1 on [`ViewOptions::bind`] (default
//! `127.0.0.1:8080`, so only the machine itself sees it unless told
//! otherwise), `GET` only, one request per connection:
//!
//! | path | what |
//! |---|---|
//! | `/` | the page: one self-contained HTML file (inline CSS and JS, no CDN) showing the camera with the detected edges (green), the filtered axis from the track state (magenta) and the image centre lines (yellow) drawn over it, live charts of angle, offset, commands and mode, each stage's health and rate |
//! | `/frame.jpg?after=N` | the newest JPEG once it is newer than number `N` (waits up to 1 s, then `204`); headers `X-Frame-Number`, `X-Frame-Key` (capture time, ns), `X-Frame-T` (seconds on the charts' axis) |
//! | `/stream.mjpg` | the same JPEGs pushed as `multipart/x-mixed-replace` (MJPEG, for a plain `<img>` or a video player) |
//! | `/data.json?since=REV` | chart points (one per frame: detection, track state, command, truth) changed after revision `REV`, stage health, the viewer's counters ([`model::Model::data_json`]) |
//!
//! Anything else is `404`, any other method `405`, a malformed request `400`.
//!
//! # Never slowing the pipeline
//! The viewer is one more subscriber with its own queues; every topic
//! overflows safely, so a slow viewer only loses its own samples. Frames are
//! turned into JPEG at most [`ViewOptions::max_fps`] times a second by one
//! encoder thread behind a queue of one frame (a frame arriving while it is
//! busy is skipped and counted); the newest JPEG is shared by every client,
//! and none is made while no client has asked for a frame in the last 3 s
//! (the idle viewer costs next to nothing).
//! HTTP runs in its own threads (one per connection, at most
//! [`MAX_CONNECTIONS`]) and never touches a topic.

pub mod http;
pub mod model;

use std::io::Write;
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::sync::atomic::{AtomicBool, AtomicU64, AtomicUsize, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::time::{Duration, Instant};

use pipetrack_common::ipc::{monotonic_ns, open_node, FrameInlet, Inlet};
use pipetrack_common::stage::TopicsConfig;
use pipetrack_common::topics::{
    heartbeat_service_name, node_name, Heartbeat, SimTruth, StageId, COMMANDS, DETECTIONS, FRAMES, HEARTBEAT,
    SIM_TRUTH, TRACK,
};
use pipetrack_common::{Detection, MotionCommand, PixelFormat, TrackState};

use crate::http::{HeadError, Response, Route};
use crate::model::Model;

/// The page (`/`).
pub const PAGE: &str = include_str!("page.html");

/// Connections served at once; more get `503`.
pub const MAX_CONNECTIONS: usize = 64;

/// How to serve.
#[derive(Clone, Debug)]
pub struct ViewOptions {
    /// Address to listen on, `host:port` (port 0: any free one, see the
    /// address given to `ready`). Default `127.0.0.1:8080`.
    pub bind: String,
    /// Where the topics live.
    pub topics: TopicsConfig,
    /// JPEGs made per second at most. Default 15.
    pub max_fps: f64,
    /// JPEG quality, 1–100. Default 70.
    pub jpeg_quality: u8,
    /// Chart points kept (one per frame): what a newly opened page gets.
    /// Default 1800 (a minute at 30 fps).
    pub history: usize,
    /// Stop after this long; `None`: until `stop` says so.
    pub duration: Option<Duration>,
}

impl Default for ViewOptions {
    fn default() -> Self {
        ViewOptions {
            bind: "127.0.0.1:8080".into(),
            topics: TopicsConfig::default(),
            max_fps: 15.0,
            jpeg_quality: 70,
            history: 1800,
            duration: None,
        }
    }
}

/// What a viewer did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ViewStats {
    /// Frames received from `frames`.
    pub frames_seen: u64,
    /// Frames turned into JPEG.
    pub frames_encoded: u64,
    /// Frames not encoded (above the rate bound, the encoder busy, or no
    /// client watching).
    pub frames_skipped: u64,
    /// Frames the viewer never got (sequence gaps).
    pub frames_missed: u64,
    /// State messages taken (detections, track states, commands, truth,
    /// heartbeats).
    pub messages: u64,
    /// HTTP requests answered.
    pub requests: u64,
}

/// The newest JPEG.
#[derive(Clone, Debug, Default)]
struct Jpeg {
    /// 1, 2, ... (0: none yet).
    number: u64,
    data: Arc<Vec<u8>>,
    timestamp_ns: u64,
    seq: u64,
}

/// What the topic loop, the encoder and the connections share.
struct Shared {
    model: Mutex<Model>,
    jpeg: Mutex<Jpeg>,
    new_jpeg: Condvar,
    stop: AtomicBool,
    connections: AtomicUsize,
    /// Frames are encoded until this time (`CLOCK_MONOTONIC` ns): a client
    /// asking for one keeps the encoder going for [`WANTED_FOR`].
    wanted_until_ns: AtomicU64,
}

/// How long a request for a frame keeps the encoder going.
const WANTED_FOR: Duration = Duration::from_secs(3);

/// Locks `m`, also if a panicking thread poisoned it (the data stays usable:
/// every update is a plain assignment).
fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

impl Shared {
    /// A client wants frames: keep encoding for [`WANTED_FOR`].
    fn want_frames(&self) {
        self.wanted_until_ns
            .fetch_max(monotonic_ns() + WANTED_FOR.as_nanos() as u64, Ordering::Relaxed);
    }

    /// Whether a client asked for frames recently.
    fn frames_wanted(&self) -> bool {
        monotonic_ns() < self.wanted_until_ns.load(Ordering::Relaxed)
    }

    /// The newest JPEG once its number is above `after` (or any, for
    /// `None`), waiting up to `timeout`; `None` if there is none by then or
    /// the server stops. A client ahead of the server (the viewer was
    /// restarted) gets the newest at once.
    fn wait_jpeg(&self, after: Option<u64>, timeout: Duration) -> Option<Jpeg> {
        self.want_frames();
        let deadline = Instant::now() + timeout;
        let mut g = lock(&self.jpeg);
        loop {
            // Newer than the client's, or older (the client is ahead).
            if g.number > 0 && after.is_none_or(|a| g.number != a) {
                return Some(g.clone());
            }
            let now = Instant::now();
            if now >= deadline || self.stop.load(Ordering::Relaxed) {
                return None;
            }
            let wait = (deadline - now).min(Duration::from_millis(100));
            g = self.new_jpeg.wait_timeout(g, wait).unwrap_or_else(|e| e.into_inner()).0;
        }
    }
}

/// Answers one connection.
fn handle(mut stream: TcpStream, shared: &Shared) {
    let _ = stream.set_read_timeout(Some(Duration::from_secs(5)));
    let _ = stream.set_write_timeout(Some(Duration::from_secs(5)));
    let _ = stream.set_nodelay(true);
    let head = match http::read_head(&mut stream) {
        Ok(h) => h,
        Err(HeadError::TooLarge) => {
            let _ = Response::error(400, "request head too large").write_to(&mut stream);
            return;
        }
        Err(_) => return,
    };
    let req = match http::parse_request(&head) {
        Ok(r) => r,
        Err(HeadError::Malformed(why)) => {
            let _ = Response::error(400, why).write_to(&mut stream);
            return;
        }
        Err(_) => return,
    };
    lock(&shared.model).requests += 1;
    let response = match http::route(&req) {
        Route::Page => Response::ok("text/html; charset=utf-8", PAGE.as_bytes().to_vec()),
        Route::Data { since } => {
            let body = lock(&shared.model)
                .data_json(since, Instant::now(), monotonic_ns())
                .to_string();
            Response::ok("application/json", body.into_bytes())
        }
        Route::Frame { after } => match shared.wait_jpeg(after, Duration::from_secs(1)) {
            Some(j) => {
                let t = {
                    let origin = lock(&shared.model).origin_ns;
                    (j.timestamp_ns as i128 - origin as i128) as f64 / 1e9
                };
                let mut r = Response::ok("image/jpeg", j.data.to_vec());
                r.headers = vec![
                    format!("X-Frame-Number: {}", j.number),
                    format!("X-Frame-Key: {}", j.timestamp_ns),
                    format!("X-Frame-Seq: {}", j.seq),
                    format!("X-Frame-T: {t}"),
                ];
                r
            }
            None => Response {
                status: 204,
                content_type: "image/jpeg",
                headers: Vec::new(),
                body: Vec::new(),
            },
        },
        Route::Stream => {
            stream_mjpeg(&mut stream, shared);
            return;
        }
        Route::NotFound => Response::error(404, &format!("nothing at {}; the page is at /", req.path)),
        Route::MethodNotAllowed => Response::error(405, &format!("{} is not supported, only GET", req.method)),
        Route::BadRequest(why) => Response::error(400, &why),
    };
    let _ = response.write_to(&mut stream);
}

/// `/stream.mjpg`: every new JPEG until the client goes or the server stops.
fn stream_mjpeg(stream: &mut TcpStream, shared: &Shared) {
    if stream.write_all(&http::mjpeg_head()).is_err() {
        return;
    }
    let mut last = 0;
    while !shared.stop.load(Ordering::Relaxed) {
        if let Some(j) = shared.wait_jpeg(Some(last), Duration::from_millis(500)) {
            last = j.number;
            if stream.write_all(&http::mjpeg_part(&j.data, j.number)).is_err() || stream.flush().is_err() {
                return;
            }
        }
    }
}

/// Accepts connections until the server stops; one thread each.
fn accept_loop(listener: TcpListener, shared: Arc<Shared>) {
    while !shared.stop.load(Ordering::Relaxed) {
        match listener.accept() {
            Ok((mut stream, _)) => {
                let _ = stream.set_nonblocking(false);
                if shared.connections.fetch_add(1, Ordering::SeqCst) >= MAX_CONNECTIONS {
                    shared.connections.fetch_sub(1, Ordering::SeqCst);
                    let _ = Response::error(503, "too many connections").write_to(&mut stream);
                    continue;
                }
                let s = Arc::clone(&shared);
                let spawned = std::thread::Builder::new().name("view-http".into()).spawn(move || {
                    handle(stream, &s);
                    s.connections.fetch_sub(1, Ordering::SeqCst);
                });
                if spawned.is_err() {
                    shared.connections.fetch_sub(1, Ordering::SeqCst);
                }
            }
            Err(e) if e.kind() == std::io::ErrorKind::WouldBlock => std::thread::sleep(Duration::from_millis(10)),
            Err(e) => {
                tracing::warn!("accept: {e}");
                std::thread::sleep(Duration::from_millis(50));
            }
        }
    }
}

/// One frame for the encoder: tightly packed pixels copied out of shared
/// memory (BGR already turned to RGB).
struct RawFrame {
    seq: u64,
    timestamp_ns: u64,
    width: u32,
    height: u32,
    gray: bool,
    pixels: Vec<u8>,
}

/// Encodes frames to JPEG until the channel closes; each one becomes the
/// newest JPEG.
fn encode_loop(rx: crossbeam::channel::Receiver<RawFrame>, shared: Arc<Shared>, quality: u8) {
    while let Ok(f) = rx.recv() {
        let colour = if f.gray {
            image::ExtendedColorType::L8
        } else {
            image::ExtendedColorType::Rgb8
        };
        let mut data = Vec::with_capacity(f.pixels.len() / 8);
        match image::codecs::jpeg::JpegEncoder::new_with_quality(&mut data, quality)
            .encode(&f.pixels, f.width, f.height, colour)
        {
            Ok(()) => {
                {
                    let mut j = lock(&shared.jpeg);
                    *j = Jpeg {
                        number: j.number + 1,
                        data: Arc::new(data),
                        timestamp_ns: f.timestamp_ns,
                        seq: f.seq,
                    };
                }
                shared.new_jpeg.notify_all();
                lock(&shared.model).frames.encoded += 1;
            }
            Err(e) => tracing::warn!("frame {}: cannot encode: {e}", f.seq),
        }
    }
}

/// The pixels of `payload` (rows `stride` apart) packed, as RGB or gray.
fn pack(payload: &[u8], meta: &pipetrack_common::FrameMeta) -> Vec<u8> {
    let row = meta.row_bytes();
    let mut out = Vec::with_capacity(row * meta.height as usize);
    for y in 0..meta.height as usize {
        let s = y * meta.stride as usize;
        let line = &payload[s..s + row];
        if meta.format == PixelFormat::Bgr8 {
            for px in line.chunks_exact(3) {
                out.extend_from_slice(&[px[2], px[1], px[0]]);
            }
        } else {
            out.extend_from_slice(line);
        }
    }
    out
}

/// Stops the HTTP and encoder threads when `serve` returns, also on an
/// early error.
struct Threads {
    shared: Arc<Shared>,
    acceptor: Option<std::thread::JoinHandle<()>>,
    encoder_tx: Option<crossbeam::channel::Sender<RawFrame>>,
    encoder: Option<std::thread::JoinHandle<()>>,
}

impl Drop for Threads {
    fn drop(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        self.shared.new_jpeg.notify_all();
        if let Some(t) = self.acceptor.take() {
            let _ = t.join();
        }
        self.encoder_tx = None;
        if let Some(t) = self.encoder.take() {
            let _ = t.join();
        }
        // Connections notice the stop within 0.5 s (MJPEG) or finish their
        // one answer.
        let until = Instant::now() + Duration::from_secs(2);
        while self.shared.connections.load(Ordering::SeqCst) > 0 && Instant::now() < until {
            std::thread::sleep(Duration::from_millis(10));
        }
    }
}

/// Serves until `stop()` returns true, the duration has passed or a
/// termination signal arrives; calls `ready(address)` once the port listens
/// and every subscription exists.
///
/// Errors: the address cannot be bound, a topic cannot be subscribed to.
pub fn serve(
    opts: &ViewOptions,
    ready: &mut dyn FnMut(SocketAddr),
    stop: &dyn Fn() -> bool,
) -> Result<ViewStats, String> {
    let listener = TcpListener::bind(&opts.bind).map_err(|e| format!("cannot listen on {}: {e}", opts.bind))?;
    let addr = listener.local_addr().map_err(|e| e.to_string())?;
    listener.set_nonblocking(true).map_err(|e| e.to_string())?;
    let origin_ns = monotonic_ns();
    let shared = Arc::new(Shared {
        model: Mutex::new(Model::new(
            &opts.topics.prefix,
            origin_ns,
            opts.history,
            opts.topics.heartbeat_ms,
        )),
        jpeg: Mutex::new(Jpeg::default()),
        new_jpeg: Condvar::new(),
        stop: AtomicBool::new(false),
        connections: AtomicUsize::new(0),
        wanted_until_ns: AtomicU64::new(0),
    });
    let (tx, rx) = crossbeam::channel::bounded::<RawFrame>(1);
    let quality = opts.jpeg_quality.clamp(1, 100);
    let mut threads = Threads {
        shared: Arc::clone(&shared),
        acceptor: None,
        encoder_tx: Some(tx),
        encoder: None,
    };
    let s = Arc::clone(&shared);
    threads.encoder = Some(
        std::thread::Builder::new()
            .name("view-jpeg".into())
            .spawn(move || encode_loop(rx, s, quality))
            .map_err(|e| format!("cannot start the encoder thread: {e}"))?,
    );

    let iox = opts.topics.iceoryx2().map_err(|e| e.to_string())?;
    let own = format!("viewer-{}", std::process::id());
    let (node, _) = open_node(&node_name(&opts.topics.prefix, &own), iox.as_ref()).map_err(|e| e.to_string())?;
    let ie = |e: pipetrack_common::ipc::IpcError| e.to_string();
    let t = &opts.topics;
    let frames = FrameInlet::create(&node, &t.service(&FRAMES), &FRAMES).map_err(ie)?;
    let dets = Inlet::<Detection>::create(&node, &t.service(&DETECTIONS), &DETECTIONS).map_err(ie)?;
    let tracks = Inlet::<TrackState>::create(&node, &t.service(&TRACK), &TRACK).map_err(ie)?;
    let cmds = Inlet::<MotionCommand>::create(&node, &t.service(&COMMANDS), &COMMANDS).map_err(ie)?;
    let truth = Inlet::<SimTruth>::create(&node, &t.service(&SIM_TRUTH), &SIM_TRUTH).map_err(ie)?;
    let beats = StageId::ALL
        .iter()
        .map(|s| Inlet::<Heartbeat>::create(&node, &heartbeat_service_name(&t.prefix, *s), &HEARTBEAT))
        .collect::<Result<Vec<_>, _>>()
        .map_err(ie)?;

    let s = Arc::clone(&shared);
    threads.acceptor = Some(
        std::thread::Builder::new()
            .name("view-accept".into())
            .spawn(move || accept_loop(listener, s))
            .map_err(|e| format!("cannot start the HTTP thread: {e}"))?,
    );
    ready(addr);

    let interval = Duration::from_secs_f64(1.0 / opts.max_fps.clamp(0.1, 1000.0));
    let mut next_due = Instant::now();
    let mut last_seq: Option<u64> = None;
    let mut messages = 0u64;
    let started = Instant::now();
    loop {
        if stop() || node.wait(Duration::ZERO).is_err() || opts.duration.is_some_and(|d| started.elapsed() >= d) {
            break;
        }
        let mut idle = true;
        frames.drain_events();
        if let Ok(Some(sample)) = frames.receive() {
            idle = false;
            let h = *sample.user_header();
            let now = Instant::now();
            let mut raw = None;
            if now >= next_due && shared.frames_wanted() && !threads.encoder_tx.as_ref().is_some_and(|tx| tx.is_full())
            {
                if let Ok(meta) = h.meta(sample.payload().len()) {
                    raw = Some(RawFrame {
                        seq: h.seq,
                        timestamp_ns: h.timestamp_ns,
                        width: meta.width,
                        height: meta.height,
                        gray: meta.format == PixelFormat::Gray8,
                        pixels: pack(sample.payload(), &meta),
                    });
                }
            }
            drop(sample);
            let sent = raw.is_some_and(|r| threads.encoder_tx.as_ref().is_some_and(|tx| tx.try_send(r).is_ok()));
            if sent {
                next_due = (next_due + interval).max(now);
            }
            let mut m = lock(&shared.model);
            m.frames.seen += 1;
            if let Some(last) = last_seq {
                m.frames.missed += h.seq.saturating_sub(last + 1);
            }
            last_seq = Some(h.seq);
            m.frames.last_seq = h.seq;
            if !sent {
                m.frames.skipped += 1;
            }
        }
        // Small messages: take everything queued, under one lock.
        {
            let mut m = lock(&shared.model);
            let now = Instant::now();
            let before = messages;
            while let Ok(Some(x)) = truth.receive() {
                m.truth(x);
                messages += 1;
            }
            while let Ok(Some(x)) = dets.receive() {
                m.detection(x);
                messages += 1;
            }
            while let Ok(Some(x)) = tracks.receive() {
                m.track(x);
                messages += 1;
            }
            while let Ok(Some(x)) = cmds.receive() {
                m.command(x);
                messages += 1;
            }
            for b in &beats {
                while let Ok(Some(x)) = b.receive() {
                    m.heartbeat(x, now);
                    messages += 1;
                }
            }
            idle &= messages == before;
        }
        if idle {
            frames.wait(Duration::from_millis(2));
        }
    }
    drop(threads);
    let m = lock(&shared.model);
    Ok(ViewStats {
        frames_seen: m.frames.seen,
        frames_encoded: m.frames.encoded,
        frames_skipped: m.frames.skipped,
        frames_missed: m.frames.missed,
        messages,
        requests: m.requests,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packs_rows_and_turns_bgr_to_rgb() {
        let meta = pipetrack_common::FrameMeta {
            seq: 0,
            timestamp_ns: 0,
            width: 2,
            height: 2,
            stride: 7,
            format: PixelFormat::Bgr8,
        };
        let payload = [1, 2, 3, 4, 5, 6, 99, 7, 8, 9, 10, 11, 12];
        assert_eq!(pack(&payload, &meta), [3, 2, 1, 6, 5, 4, 9, 8, 7, 12, 11, 10]);
        let gray = pipetrack_common::FrameMeta {
            format: PixelFormat::Gray8,
            width: 3,
            stride: 4,
            ..meta
        };
        assert_eq!(pack(&[1, 2, 3, 0, 4, 5, 6], &gray), [1, 2, 3, 4, 5, 6]);
    }

    #[test]
    fn the_page_is_self_contained_and_has_its_counters() {
        for id in ["frames-received", "points", "camera", "stages"] {
            assert!(PAGE.contains(&format!("id=\"{id}\"")), "{id}");
        }
        assert!(
            !PAGE.contains("http://") && !PAGE.contains("https://"),
            "no external resources"
        );
        assert!(!PAGE.contains("<script src"));
    }

    fn shared() -> Shared {
        Shared {
            model: Mutex::new(Model::new("p", 0, 10, 200)),
            jpeg: Mutex::new(Jpeg::default()),
            new_jpeg: Condvar::new(),
            stop: AtomicBool::new(false),
            connections: AtomicUsize::new(0),
            wanted_until_ns: AtomicU64::new(0),
        }
    }

    /// Sends `request` to `addr`, returns the whole answer.
    fn ask(addr: SocketAddr, request: &str) -> Vec<u8> {
        use std::io::Read;
        let mut s = TcpStream::connect(addr).unwrap();
        s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
        s.write_all(request.as_bytes()).unwrap();
        let mut out = Vec::new();
        let _ = s.read_to_end(&mut out);
        out
    }

    #[test]
    fn answers_over_tcp() {
        let listener = TcpListener::bind("127.0.0.1:0").unwrap();
        let addr = listener.local_addr().unwrap();
        listener.set_nonblocking(true).unwrap();
        let shared = Arc::new(shared());
        lock(&shared.model).detection(Detection {
            timestamp_ns: 7,
            width: 4,
            height: 4,
            ..Detection::default()
        });
        *lock(&shared.jpeg) = Jpeg {
            number: 1,
            data: Arc::new(vec![0xff, 0xd8, 0xff, 0xd9]),
            timestamp_ns: 7,
            seq: 3,
        };
        let s = Arc::clone(&shared);
        let acceptor = std::thread::spawn(move || accept_loop(listener, s));
        let text = |b: Vec<u8>| String::from_utf8_lossy(&b).into_owned();

        let page = text(ask(addr, "GET / HTTP/1.1\r\nHost: x\r\n\r\n"));
        assert!(
            page.starts_with("HTTP/1.1 200 OK\r\n") && page.contains("text/html"),
            "{page}"
        );
        assert!(page.ends_with(PAGE));
        let data = text(ask(addr, "GET /data.json?since=0 HTTP/1.1\r\n\r\n"));
        let body = data.split_once("\r\n\r\n").unwrap().1;
        let v: serde_json::Value = serde_json::from_str(body).unwrap();
        assert_eq!(v["points"][0]["key"], "7");
        assert_eq!(v["requests"], 2);
        let frame = ask(addr, "GET /frame.jpg?after=0 HTTP/1.1\r\n\r\n");
        let head = text(frame[..frame.len() - 4].to_vec());
        assert!(head.starts_with("HTTP/1.1 200 OK\r\nContent-Type: image/jpeg\r\nContent-Length: 4\r\n"));
        assert!(head.contains("X-Frame-Number: 1\r\n") && head.contains("X-Frame-Key: 7\r\n"));
        assert!(frame.ends_with(&[0xff, 0xd8, 0xff, 0xd9]));
        let none = text(ask(addr, "GET /frame.jpg?after=1 HTTP/1.1\r\n\r\n"));
        assert!(none.starts_with("HTTP/1.1 204 No Content\r\n"), "{none}");
        let missing = text(ask(addr, "GET /nope HTTP/1.1\r\n\r\n"));
        assert!(missing.starts_with("HTTP/1.1 404 Not Found\r\n"), "{missing}");
        let post = text(ask(addr, "POST / HTTP/1.1\r\nContent-Length: 0\r\n\r\n"));
        assert!(post.starts_with("HTTP/1.1 405 Method Not Allowed\r\n") && post.contains("Allow: GET"));
        let bad = text(ask(addr, "HELLO\r\n\r\n"));
        assert!(bad.starts_with("HTTP/1.1 400 Bad Request\r\n"), "{bad}");

        // The MJPEG stream: the head, then the current JPEG as a part.
        {
            use std::io::Read;
            let mut s = TcpStream::connect(addr).unwrap();
            s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
            s.write_all(b"GET /stream.mjpg HTTP/1.1\r\n\r\n").unwrap();
            let mut got = Vec::new();
            let mut buf = [0u8; 512];
            while !got.ends_with(&[0xff, 0xd9, b'\r', b'\n']) {
                let n = s.read(&mut buf).unwrap();
                assert!(n > 0, "the stream ended: {}", String::from_utf8_lossy(&got));
                got.extend_from_slice(&buf[..n]);
            }
            let got = text(got);
            assert!(
                got.contains("multipart/x-mixed-replace; boundary=pipetrackframe"),
                "{got}"
            );
            assert!(got.contains("--pipetrackframe\r\nContent-Type: image/jpeg\r\nContent-Length: 4\r\n"));
        }
        shared.stop.store(true, Ordering::SeqCst);
        acceptor.join().unwrap();
    }

    #[test]
    fn waits_for_a_newer_jpeg() {
        let shared = shared();
        assert!(!shared.frames_wanted());
        assert!(shared.wait_jpeg(None, Duration::from_millis(10)).is_none());
        assert!(shared.frames_wanted(), "asking for a frame starts the encoder");
        *lock(&shared.jpeg) = Jpeg {
            number: 3,
            ..Jpeg::default()
        };
        assert_eq!(shared.wait_jpeg(None, Duration::ZERO).unwrap().number, 3);
        assert_eq!(shared.wait_jpeg(Some(2), Duration::ZERO).unwrap().number, 3);
        assert!(shared.wait_jpeg(Some(3), Duration::from_millis(10)).is_none());
        // A client from before a restart of the viewer.
        assert_eq!(shared.wait_jpeg(Some(50), Duration::ZERO).unwrap().number, 3);
    }
}
