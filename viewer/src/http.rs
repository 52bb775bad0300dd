//! The viewer's minimal HTTP/1.1: one request per connection (`Connection:
//! close`), `GET` only, no request bodies, no chunked encoding.
//!
//! [`read_head`] reads a request's head (up to [`MAX_HEAD`] bytes),
//! [`parse_request`] parses it, [`route`] maps it to what the server does,
//! and [`Response`] writes an answer with its length.

use std::io::{Read, Write};

/// The longest request head accepted (request line and headers), bytes.
pub const MAX_HEAD: usize = 8192;

/// A parsed request line: `GET /data.json?since=3 HTTP/1.1`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Request {
    /// The method, as sent (`GET`, `POST`, ...).
    pub method: String,
    /// The path without the query (`/data.json`).
    pub path: String,
    /// The query's `key=value` pairs in order (no percent-decoding: the
    /// viewer's parameters are numbers).
    pub query: Vec<(String, String)>,
}

impl Request {
    /// The first value of query parameter `key`.
    pub fn param(&self, key: &str) -> Option<&str> {
        self.query.iter().find(|(k, _)| k == key).map(|(_, v)| v.as_str())
    }
}

/// Why a request head could not be read or parsed.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum HeadError {
    /// The head is longer than [`MAX_HEAD`].
    TooLarge,
    /// Not an HTTP/1.x request line, or not text.
    Malformed(&'static str),
    /// The connection closed or timed out before the head ended.
    Incomplete,
}

/// Parses a request head (everything before the blank line; the headers are
/// not needed and are only checked to be text).
///
/// Errors: [`HeadError::Malformed`] for anything but `METHOD TARGET
/// HTTP/1.x` with an origin-form target (`/...`).
pub fn parse_request(head: &[u8]) -> Result<Request, HeadError> {
    let text = std::str::from_utf8(head).map_err(|_| HeadError::Malformed("not UTF-8"))?;
    let line = text.split("\r\n").next().unwrap_or("");
    let mut parts = line.split(' ');
    let (Some(method), Some(target), Some(version), None) = (parts.next(), parts.next(), parts.next(), parts.next())
    else {
        return Err(HeadError::Malformed("the request line is not METHOD TARGET VERSION"));
    };
    if method.is_empty() || !method.bytes().all(|b| b.is_ascii_uppercase()) {
        return Err(HeadError::Malformed("bad method"));
    }
    if !matches!(version, "HTTP/1.0" | "HTTP/1.1") {
        return Err(HeadError::Malformed("not HTTP/1.0 or HTTP/1.1"));
    }
    if !target.starts_with('/') {
        return Err(HeadError::Malformed("the target is not a path"));
    }
    let (path, query) = match target.split_once('?') {
        Some((p, q)) => (p, q),
        None => (target, ""),
    };
    let query = query
        .split('&')
        .filter(|kv| !kv.is_empty())
        .map(|kv| match kv.split_once('=') {
            Some((k, v)) => (k.to_string(), v.to_string()),
            None => (kv.to_string(), String::new()),
        })
        .collect();
    Ok(Request {
        method: method.to_string(),
        path: path.to_string(),
        query,
    })
}

/// Reads from `r` until the blank line that ends a request head; returns
/// the head without it.
///
/// Errors: [`HeadError::TooLarge`] past [`MAX_HEAD`] bytes,
/// [`HeadError::Incomplete`] when the stream ends or times out first.
pub fn read_head(r: &mut impl Read) -> Result<Vec<u8>, HeadError> {
    let mut buf = Vec::with_capacity(1024);
    let mut chunk = [0u8; 1024];
    loop {
        if let Some(end) = find_blank_line(&buf) {
            if end > MAX_HEAD {
                return Err(HeadError::TooLarge);
            }
            buf.truncate(end);
            return Ok(buf);
        }
        if buf.len() > MAX_HEAD {
            return Err(HeadError::TooLarge);
        }
        match r.read(&mut chunk) {
            Ok(0) | Err(_) => return Err(HeadError::Incomplete),
            Ok(n) => buf.extend_from_slice(&chunk[..n]),
        }
    }
}

/// Where the head ends: the index of the first `\r\n\r\n` (or of a bare
/// `\n\n`, which some hand-typed clients send).
fn find_blank_line(buf: &[u8]) -> Option<usize> {
    let crlf = buf.windows(4).position(|w| w == b"\r\n\r\n");
    let lf = buf.windows(2).position(|w| w == b"\n\n");
    match (crlf, lf) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// What the server does for a request.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Route {
    /// `/` or `/index.html`: the page.
    Page,
    /// `/data.json?since=REV`: chart points changed after revision `since`
    /// (0: all kept), stage health, counters.
    Data {
        /// The last revision the client has.
        since: u64,
    },
    /// `/frame.jpg?after=N`: the newest JPEG once its number is above `N`
    /// (waits up to a second for one, then `204 No Content`); without
    /// `after`, the newest at once.
    Frame {
        /// The number of the JPEG the client has.
        after: Option<u64>,
    },
    /// `/stream.mjpg`: every new JPEG as `multipart/x-mixed-replace`.
    Stream,
    /// An unknown path: 404.
    NotFound,
    /// Not `GET`: 405.
    MethodNotAllowed,
    /// A parameter that is not a number: 400.
    BadRequest(String),
}

/// Maps a request to its route.
pub fn route(req: &Request) -> Route {
    if req.method != "GET" {
        return Route::MethodNotAllowed;
    }
    let number = |key: &str| -> Result<Option<u64>, Route> {
        match req.param(key) {
            None => Ok(None),
            Some(v) => v
                .parse::<u64>()
                .map(Some)
                .map_err(|_| Route::BadRequest(format!("{key}={v:?} is not a non-negative integer"))),
        }
    };
    match req.path.as_str() {
        "/" | "/index.html" => Route::Page,
        "/data.json" => match number("since") {
            Ok(since) => Route::Data {
                since: since.unwrap_or(0),
            },
            Err(r) => r,
        },
        "/frame.jpg" => match number("after") {
            Ok(after) => Route::Frame { after },
            Err(r) => r,
        },
        "/stream.mjpg" => Route::Stream,
        _ => Route::NotFound,
    }
}

/// A complete response (status, type, body), written with its length and
/// `Connection: close`.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Response {
    /// Status code.
    pub status: u16,
    /// `Content-Type`.
    pub content_type: &'static str,
    /// Extra header lines (`Name: value`, no CRLF).
    pub headers: Vec<String>,
    /// The body.
    pub body: Vec<u8>,
}

/// The reason phrase of the status codes the viewer sends.
pub fn reason(status: u16) -> &'static str {
    match status {
        200 => "OK",
        204 => "No Content",
        400 => "Bad Request",
        404 => "Not Found",
        405 => "Method Not Allowed",
        503 => "Service Unavailable",
        _ => "Error",
    }
}

impl Response {
    /// `200 OK` with `body`.
    pub fn ok(content_type: &'static str, body: Vec<u8>) -> Response {
        Response {
            status: 200,
            content_type,
            headers: Vec::new(),
            body,
        }
    }

    /// An error page: status and a one-line plain-text explanation.
    pub fn error(status: u16, message: &str) -> Response {
        Response {
            status,
            content_type: "text/plain; charset=utf-8",
            headers: if status == 405 {
                vec!["Allow: GET".to_string()]
            } else {
                Vec::new()
            },
            body: format!("{status} {}: {message}\n", reason(status)).into_bytes(),
        }
    }

    /// The response's bytes: status line, headers, blank line, body.
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut head = format!(
            "HTTP/1.1 {} {}\r\nContent-Type: {}\r\nContent-Length: {}\r\nCache-Control: no-store\r\nConnection: close\r\n",
            self.status,
            reason(self.status),
            self.content_type,
            self.body.len()
        );
        for h in &self.headers {
            head.push_str(h);
            head.push_str("\r\n");
        }
        head.push_str("\r\n");
        let mut out = head.into_bytes();
        out.extend_from_slice(&self.body);
        out
    }

    /// Writes the response to `w`.
    pub fn write_to(&self, w: &mut impl Write) -> std::io::Result<()> {
        w.write_all(&self.to_bytes())?;
        w.flush()
    }
}

/// The boundary between the parts of `/stream.mjpg`.
pub const MJPEG_BOUNDARY: &str = "pipetrackframe";

/// The head of the `/stream.mjpg` response.
pub fn mjpeg_head() -> Vec<u8> {
    format!(
        "HTTP/1.1 200 OK\r\nContent-Type: multipart/x-mixed-replace; boundary={MJPEG_BOUNDARY}\r\nCache-Control: no-store\r\nConnection: close\r\n\r\n"
    )
    .into_bytes()
}

/// One part of `/stream.mjpg`: boundary, part headers, the JPEG.
pub fn mjpeg_part(jpeg: &[u8], number: u64) -> Vec<u8> {
    let mut out = format!(
        "--{MJPEG_BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: {}\r\nX-Frame-Number: {number}\r\n\r\n",
        jpeg.len()
    )
    .into_bytes();
    out.extend_from_slice(jpeg);
    out.extend_from_slice(b"\r\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn get(target: &str) -> Request {
        parse_request(format!("GET {target} HTTP/1.1\r\nHost: x\r\nUser-Agent: t").as_bytes()).unwrap()
    }

    #[test]
    fn parses_the_request_line_and_query() {
        let r = get("/data.json?since=42&x");
        assert_eq!(r.method, "GET");
        assert_eq!(r.path, "/data.json");
        assert_eq!(r.param("since"), Some("42"));
        assert_eq!(r.param("x"), Some(""));
        assert_eq!(r.param("y"), None);
        assert_eq!(get("/").query, vec![]);
        let http10 = parse_request(b"GET /frame.jpg HTTP/1.0").unwrap();
        assert_eq!(http10.path, "/frame.jpg");
    }

    #[test]
    fn rejects_what_is_not_a_request_line() {
        for bad in [
            &b""[..],
            b"GET",
            b"GET /",
            b"GET / HTTP/2.0",
            b"GET  / HTTP/1.1",
            b"get / HTTP/1.1",
            b"GET http://host/ HTTP/1.1",
            b"GET / HTTP/1.1 extra",
            b"GET /\xff HTTP/1.1",
        ] {
            assert!(
                matches!(parse_request(bad), Err(HeadError::Malformed(_))),
                "{:?}",
                String::from_utf8_lossy(bad)
            );
        }
    }

    #[test]
    fn reads_a_head_up_to_the_blank_line_and_bounds_it() {
        let mut s: &[u8] = b"GET / HTTP/1.1\r\nHost: a\r\n\r\nbody";
        assert_eq!(read_head(&mut s).unwrap(), b"GET / HTTP/1.1\r\nHost: a");
        let mut lf: &[u8] = b"GET / HTTP/1.0\n\n";
        assert_eq!(read_head(&mut lf).unwrap(), b"GET / HTTP/1.0");
        let mut cut: &[u8] = b"GET / HTTP/1.1\r\nHost: a\r\n";
        assert_eq!(read_head(&mut cut), Err(HeadError::Incomplete));
        let long = format!("GET / HTTP/1.1\r\nX: {}\r\n\r\n", "a".repeat(MAX_HEAD + 10));
        assert!(matches!(read_head(&mut long.as_bytes()), Err(HeadError::TooLarge)));
        let endless = std::io::repeat(b'a');
        assert!(matches!(
            read_head(&mut endless.take(1 << 20)),
            Err(HeadError::TooLarge)
        ));
    }

    #[test]
    fn routes_paths_methods_and_parameters() {
        assert_eq!(route(&get("/")), Route::Page);
        assert_eq!(route(&get("/index.html")), Route::Page);
        assert_eq!(route(&get("/data.json")), Route::Data { since: 0 });
        assert_eq!(route(&get("/data.json?since=17")), Route::Data { since: 17 });
        assert_eq!(route(&get("/frame.jpg")), Route::Frame { after: None });
        assert_eq!(route(&get("/frame.jpg?after=3")), Route::Frame { after: Some(3) });
        assert_eq!(route(&get("/stream.mjpg")), Route::Stream);
        assert_eq!(route(&get("/favicon.ico")), Route::NotFound);
        assert_eq!(route(&get("/data.json/")), Route::NotFound);
        assert!(matches!(route(&get("/data.json?since=-1")), Route::BadRequest(_)));
        assert!(matches!(route(&get("/frame.jpg?after=x")), Route::BadRequest(_)));
        for m in ["POST", "HEAD", "PUT", "DELETE"] {
            let r = parse_request(format!("{m} / HTTP/1.1").as_bytes()).unwrap();
            assert_eq!(route(&r), Route::MethodNotAllowed, "{m}");
        }
    }

    #[test]
    fn responses_carry_their_length_and_close() {
        let r = Response::ok("application/json", b"{}".to_vec()).to_bytes();
        let text = String::from_utf8(r).unwrap();
        assert!(text.starts_with("HTTP/1.1 200 OK\r\n"), "{text}");
        assert!(text.contains("\r\nContent-Length: 2\r\n"));
        assert!(text.contains("\r\nConnection: close\r\n"));
        assert!(text.ends_with("\r\n\r\n{}"));
        let e = String::from_utf8(Response::error(405, "GET only").to_bytes()).unwrap();
        assert!(e.starts_with("HTTP/1.1 405 Method Not Allowed\r\n"));
        assert!(e.contains("\r\nAllow: GET\r\n"));
        assert!(e.ends_with("405 Method Not Allowed: GET only\n"));
        let n = String::from_utf8(Response::error(404, "no such page").to_bytes()).unwrap();
        assert!(n.starts_with("HTTP/1.1 404 Not Found\r\n") && !n.contains("Allow:"));
    }

    #[test]
    fn mjpeg_parts_are_delimited_and_sized() {
        let head = String::from_utf8(mjpeg_head()).unwrap();
        assert!(head.contains(&format!("multipart/x-mixed-replace; boundary={MJPEG_BOUNDARY}")));
        let part = mjpeg_part(&[0xff, 0xd8, 0xff, 0xd9], 5);
        let text = String::from_utf8_lossy(&part);
        assert!(text.starts_with(&format!(
            "--{MJPEG_BOUNDARY}\r\nContent-Type: image/jpeg\r\nContent-Length: 4\r\n"
        )));
        assert!(part.ends_with(&[0xff, 0xd8, 0xff, 0xd9, b'\r', b'\n']));
    }
}
