//! The live web page (`pipetrack view`) of a real-time simulation, as
//! `pipetrack sim --realtime --view ADDR` runs it: the viewer is a separate
//! process on the run's topics, the page is fetched over HTTP and loaded in
//! a headless Chromium.
//!
//! - Over plain HTTP: the page, a JPEG frame with its headers, the chart
//!   data (points joined per frame, all four stages' heartbeats), the MJPEG
//!   stream's first part, 404 and 405.
//! - In Chromium (`--headless=new --dump-dom` after a virtual-time budget):
//!   the page's own counters say it drew frames (`frames-received`) and holds
//!   chart points (`points`); then a 1280×900 screenshot is saved as
//!   `target/test-artifacts/view.png`.
//! - The run ends by itself, stops the viewer (which prints its counters)
//!   and exits successfully.
//!
//! Without a `chromium` on the PATH the browser part says so and is skipped,
//! unless `PIPETRACK_REQUIRE_CHROMIUM=1` (set by `.ci/run`): then it fails.
//! The simulation runs in its own process group, stopped by a guard on drop
//! (SIGTERM, then SIGKILL), so a failing test leaves no stage behind.

use std::io::{Read, Write};
use std::net::{SocketAddr, TcpListener, TcpStream};
use std::os::unix::process::CommandExt;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, ExitStatus, Stdio};
use std::time::{Duration, Instant};

/// A process group (the child is its leader), stopped on drop: SIGTERM to
/// the group, SIGKILL after `grace`.
struct Group {
    child: Child,
    grace: Duration,
}

impl Group {
    fn spawn(cmd: &mut Command, grace: Duration) -> Group {
        let child = cmd
            .process_group(0)
            .spawn()
            .unwrap_or_else(|e| panic!("cannot start {cmd:?}: {e}"));
        Group { child, grace }
    }

    /// Waits up to `timeout` for the leader to exit.
    fn wait(&mut self, timeout: Duration) -> Option<ExitStatus> {
        let until = Instant::now() + timeout;
        loop {
            if let Some(s) = self.child.try_wait().expect("try_wait") {
                return Some(s);
            }
            if Instant::now() >= until {
                return None;
            }
            std::thread::sleep(Duration::from_millis(50));
        }
    }

    fn signal(&self, sig: libc::c_int) {
        // SAFETY: kill has no memory-safety preconditions; the group is ours.
        unsafe {
            libc::kill(-(self.child.id() as libc::pid_t), sig);
        }
    }
}

impl Drop for Group {
    fn drop(&mut self) {
        self.signal(libc::SIGTERM);
        let exited = self.wait(self.grace).is_some();
        // The rest of the group (stages, viewer, browser helpers) too.
        self.signal(libc::SIGKILL);
        if !exited {
            let _ = self.child.wait();
        }
    }
}

/// A port nobody listens on right now.
fn free_port() -> u16 {
    TcpListener::bind("127.0.0.1:0").unwrap().local_addr().unwrap().port()
}

/// One HTTP exchange: status, head, body (`None` if nothing answers).
fn http(addr: SocketAddr, method: &str, path: &str) -> Option<(u16, String, Vec<u8>)> {
    let mut s = TcpStream::connect_timeout(&addr, Duration::from_secs(2)).ok()?;
    s.set_read_timeout(Some(Duration::from_secs(5))).ok()?;
    write!(s, "{method} {path} HTTP/1.1\r\nHost: {addr}\r\n\r\n").ok()?;
    let mut all = Vec::new();
    s.read_to_end(&mut all).ok()?;
    let split = all.windows(4).position(|w| w == b"\r\n\r\n")?;
    let head = String::from_utf8_lossy(&all[..split]).into_owned();
    let status = head.split(' ').nth(1)?.parse().ok()?;
    Some((status, head, all[split + 4..].to_vec()))
}

/// `GET path` as JSON (`None` if nothing answers).
fn json(addr: SocketAddr, path: &str) -> Option<serde_json::Value> {
    let (status, _, body) = http(addr, "GET", path)?;
    assert_eq!(status, 200, "{path}");
    Some(serde_json::from_slice(&body).expect("JSON"))
}

/// The first JPEG part of `/stream.mjpg`, with its part headers.
fn first_mjpeg_part(addr: SocketAddr) -> String {
    let mut s = TcpStream::connect(addr).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    s.write_all(b"GET /stream.mjpg HTTP/1.1\r\n\r\n").unwrap();
    let mut got = Vec::new();
    let mut buf = [0u8; 16 * 1024];
    let until = Instant::now() + Duration::from_secs(10);
    // Head, boundary, part headers, and the JPEG's end marker.
    while !got.windows(2).any(|w| w == [0xff, 0xd9]) && Instant::now() < until {
        match s.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => got.extend_from_slice(&buf[..n]),
        }
    }
    let text = String::from_utf8_lossy(&got);
    let end = text.find("\u{fffd}").unwrap_or(text.len()).min(400);
    text[..end].to_string()
}

/// The number in `<… id="ID">N<` of a dumped DOM.
fn counter(dom: &str, id: &str) -> Option<f64> {
    let at = dom.find(&format!("id=\"{id}\">"))? + id.len() + 6;
    let rest = &dom[at..];
    rest[..rest.find('<')?].trim().parse().ok()
}

/// Chromium (Debian's `chromium`, or `chromium-browser`) on the PATH.
fn chromium() -> Option<PathBuf> {
    let path = std::env::var_os("PATH")?;
    std::env::split_paths(&path)
        .flat_map(|d| ["chromium", "chromium-browser"].map(|n| d.join(n)))
        .find(|p| p.is_file())
}

/// Runs headless Chromium on `url` with `args`, at most 90 s; its stdout.
fn headless(browser: &Path, profile: &Path, args: &[&str], url: &str) -> String {
    let out = profile.with_extension("out");
    let err = profile.with_extension("err");
    let mut g = Group::spawn(
        Command::new(browser)
            .args([
                "--headless=new",
                "--no-sandbox",
                "--disable-gpu",
                "--no-first-run",
                "--hide-scrollbars",
            ])
            .arg(format!("--user-data-dir={}", profile.display()))
            .args(args)
            .arg(url)
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(&out).unwrap())
            .stderr(std::fs::File::create(&err).unwrap()),
        Duration::from_secs(5),
    );
    let status = g.wait(Duration::from_secs(90));
    let stderr = std::fs::read_to_string(&err).unwrap_or_default();
    assert!(
        status.is_some_and(|s| s.success()),
        "chromium {args:?}: {status:?}\n{stderr}"
    );
    std::fs::read_to_string(&out).unwrap_or_default()
}

#[test]
fn the_live_page_shows_frames_and_charts_in_a_headless_browser() {
    let browser = chromium();
    if browser.is_none() {
        assert!(
            std::env::var_os("PIPETRACK_REQUIRE_CHROMIUM").is_none(),
            "PIPETRACK_REQUIRE_CHROMIUM is set but no chromium is on the PATH (apt-get install chromium)"
        );
        eprintln!(
            "SKIPPING the browser part: no chromium on the PATH (apt-get install chromium); \
             set PIPETRACK_REQUIRE_CHROMIUM=1 to require it. The HTTP checks still run."
        );
    }
    let bin = pipetrack_tests::stage_bin_dir();
    let artifacts = bin.parent().expect("target/").join("test-artifacts");
    std::fs::create_dir_all(&artifacts).unwrap();
    let dir = std::env::temp_dir().join(format!("pipetrack-viewtest-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let addr: SocketAddr = format!("127.0.0.1:{}", free_port()).parse().unwrap();
    let (out, err) = (dir.join("sim.out"), dir.join("sim.err"));
    let started = Instant::now();
    let mut sim = Group::spawn(
        Command::new(bin.join("pipetrack"))
            .args(["sim", "--realtime", "--duration", "25", "--json", "--view"])
            .arg(addr.to_string())
            .arg("--bin-dir")
            .arg(bin)
            .stdin(Stdio::null())
            .stdout(std::fs::File::create(&out).unwrap())
            .stderr(std::fs::File::create(&err).unwrap()),
        Duration::from_secs(10),
    );
    let log = || std::fs::read_to_string(&err).unwrap_or_default();

    // The page answers once the stages are up and the viewer subscribed.
    let until = Instant::now() + Duration::from_secs(60);
    let page = loop {
        if let Some((200, head, body)) = http(addr, "GET", "/") {
            break (head, body);
        }
        assert!(
            sim.wait(Duration::ZERO).is_none(),
            "the simulation ended early:\n{}",
            log()
        );
        assert!(
            Instant::now() < until,
            "the page did not answer within 60 s:\n{}",
            log()
        );
        std::thread::sleep(Duration::from_millis(200));
    };
    eprintln!("page up after {:.1} s", started.elapsed().as_secs_f64());
    assert!(page.0.contains("Content-Type: text/html"), "{}", page.0);
    assert!(String::from_utf8_lossy(&page.1).contains("id=\"frames-received\""));

    // Chart points arrive; 5 s of them, so that the screenshot shows
    // something of the run. (No JPEG is made until a client asks for one.)
    let until = Instant::now() + Duration::from_secs(30);
    let mut last = serde_json::Value::Null;
    let data = loop {
        let t = Instant::now();
        let Some(d) = json(addr, "/data.json?since=0") else {
            let ended = sim.wait(Duration::ZERO);
            panic!(
                "the viewer stopped answering after {:.1} s (simulation: {ended:?}); last data {last}\n{}",
                t.elapsed().as_secs_f64(),
                log()
            );
        };
        let complete = d["points"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|p| !p["det"].is_null() && !p["track"].is_null() && !p["cmd"].is_null())
            .count();
        if complete >= 150 {
            break d;
        }
        last = serde_json::json!({"points": d["points"].as_array().unwrap().len(), "complete": complete,
            "frames": d["frames"], "stages": d["stages"], "after_s": started.elapsed().as_secs_f64()});
        assert!(
            Instant::now() < until,
            "not enough chart data within 30 s: {d}\n{}",
            log()
        );
        std::thread::sleep(Duration::from_millis(200));
    };
    for s in data["stages"].as_array().unwrap() {
        assert!(s["beats"].as_u64().unwrap() > 0, "no heartbeat from {s}");
    }
    let truth = data["points"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| !p["truth"].is_null())
        .count();
    assert!(truth > 0, "no simulator truth on the charts");
    assert_eq!(data["frames"]["encoded"], 0, "JPEGs made while nobody watched");
    let (status, head, jpeg) = http(addr, "GET", "/frame.jpg").unwrap();
    assert_eq!(status, 200, "{head}");
    assert!(
        head.contains("Content-Type: image/jpeg") && head.contains("X-Frame-Key: "),
        "{head}"
    );
    assert_eq!(&jpeg[..2], &[0xff, 0xd8], "not a JPEG");
    let part = first_mjpeg_part(addr);
    assert!(part.contains("multipart/x-mixed-replace"), "{part}");
    assert!(part.contains("Content-Type: image/jpeg"), "{part}");
    assert_eq!(http(addr, "GET", "/nothing-here").unwrap().0, 404);
    assert_eq!(http(addr, "POST", "/data.json").unwrap().0, 405);

    if let Some(browser) = &browser {
        let url = format!("http://{addr}/");
        let t = Instant::now();
        let dom = headless(
            browser,
            &dir.join("profile-dom"),
            &["--virtual-time-budget=3000", "--dump-dom"],
            &url,
        );
        let frames = counter(&dom, "frames-received");
        let points = counter(&dom, "points");
        let polls = counter(&dom, "data-polls");
        eprintln!(
            "chromium --dump-dom: {:.1} s, frames-received {frames:?}, points {points:?}, data-polls {polls:?}, stages-ok {:?}",
            t.elapsed().as_secs_f64(),
            counter(&dom, "stages-ok")
        );
        assert!(frames.is_some_and(|n| n > 0.0), "the page drew no frame");
        assert!(points.is_some_and(|n| n > 0.0), "the page holds no chart point");

        let png = artifacts.join("view.png");
        let _ = std::fs::remove_file(&png);
        let t = Instant::now();
        headless(
            browser,
            &dir.join("profile-shot"),
            &[
                "--virtual-time-budget=3000",
                "--window-size=1280,900",
                &format!("--screenshot={}", png.display()),
            ],
            &url,
        );
        let bytes = std::fs::read(&png).unwrap_or_else(|e| panic!("no screenshot at {}: {e}", png.display()));
        assert!(
            bytes.starts_with(b"\x89PNG") && bytes.len() > 20_000,
            "{} bytes",
            bytes.len()
        );
        eprintln!(
            "chromium --screenshot: {:.1} s, {} ({} kB)",
            t.elapsed().as_secs_f64(),
            png.display(),
            bytes.len() / 1024
        );
    }

    // The run ends by itself (the pipe's end or 25 s) and stops the viewer.
    let status = sim.wait(Duration::from_secs(60));
    let stderr = log();
    assert!(
        status.is_some_and(|s| s.success()),
        "pipetrack sim: {status:?}\n{stderr}"
    );
    assert!(
        stderr.contains("pipetrack view: frames"),
        "the viewer did not stop cleanly:\n{stderr}"
    );
    let report: serde_json::Value = serde_json::from_str(
        std::fs::read_to_string(&out)
            .unwrap()
            .lines()
            .next()
            .expect("a JSON line"),
    )
    .unwrap();
    let frames = report["frames"].as_u64().unwrap();
    let unanswered = report["frames_without_command"].as_u64().unwrap();
    eprintln!(
        "sim: {frames} frames, {unanswered} without command, {:.1} s",
        started.elapsed().as_secs_f64()
    );
    assert!(frames >= 300, "{report}");
    assert!((unanswered as f64) < 0.02 * frames as f64, "{report}");
    let _ = std::fs::remove_dir_all(&dir);
}
