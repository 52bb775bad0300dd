//! pipetrack-report: what a recording shows (`pipetrack report FILE.mcap`).
//! Not a stage: it reads an MCAP file made by `pipetrack record` (or
//! `pipetrack sim --record`) and produces
//! - a [`Summary`] (printed as a table, or JSON): frames, tracking, losses,
//!   detection rate and confidence, the latency from capture to each
//!   stage's output reaching the recorder, and, when the recording holds
//!   the simulator's ground truth, the cross-track and heading errors and
//!   the detection hit rate with the simulator's own rules;
//! - PNG plots ([`write_report`]): angle and offset over time (raw
//!   detection, filtered track, truth; scaled to the track and truth, raw
//!   values beyond drawn at the edge), the motion commands, the detection
//!   confidence, and a histogram of the per-stage latencies;
//! - one self-contained HTML page (`report.html`, the plots inlined) with
//!   the table and the plots.
//!
//! Rules:
//! - Every frame is keyed by its capture time (the log time of its
//!   detection, track state, command and truth). A frame counts when it has
//!   a detection.
//! - Latency of a stage = the message's publish time (when the recorder
//!   received it) − its capture time: what an observer beside the robot
//!   sees, transport included. Not given when any message arrived before
//!   its capture time (simulated capture times, `pipetrack sim --fast`).
//! - Tracking figures follow the simulator's table (`pipetrack sim`): a
//!   loss is a frame in which the track goes from having an estimate to
//!   lost; untracked time counts from the first frame the controller is in
//!   Follow, over consecutive frames not in Tracking. Unlike the simulator,
//!   the report does not know where the pipe ends, so a loss past its far
//!   end counts too.
//! - Ground-truth figures (simulation only) count from the first frame in
//!   Follow, like the simulator's; a detection is a hit within
//!   [`HIT_ANGLE_DEG`] and
//!   [`HIT_OFFSET_PX`] of the truth on
//!   frames where the pipe crosses the middle row.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use base64::Engine as _;
use pipetrack_common::geometry::angle_diff_deg;
use pipetrack_recorder::read::{Messages, DETECTION_TOPIC, TRACK_TOPIC};
use pipetrack_sim::plot::{legend, Axes, Canvas};
use pipetrack_sim::run::{HIT_ANGLE_DEG, HIT_OFFSET_PX};
use serde::Serialize;
use serde_json::Value;

type Rgb = image::Rgb<u8>;

/// One of a frame's values, if it has it.
type Pick = fn(&Row) -> Option<f64>;

/// Everything recorded about one frame.
#[derive(Clone, Debug, Default)]
struct Row {
    det: Option<Det>,
    track: Option<Track>,
    cmd: Option<Cmd>,
    truth: Option<Truth>,
    /// Capture → received by the recorder, ms.
    lat_det: Option<f64>,
    lat_track: Option<f64>,
    lat_cmd: Option<f64>,
}

#[derive(Clone, Copy, Debug)]
struct Det {
    found: bool,
    angle: f64,
    offset: f64,
    confidence: f64,
}

#[derive(Clone, Debug)]
struct Track {
    status: String,
    angle: f64,
    offset: f64,
}

impl Track {
    fn has_estimate(&self) -> bool {
        self.status == "tracking" || self.status == "coasting"
    }
}

#[derive(Clone, Debug)]
struct Cmd {
    mode: String,
    surge: f64,
    sway: f64,
    yaw_rate_deg: f64,
}

#[derive(Clone, Copy, Debug)]
struct Truth {
    x: f64,
    y: f64,
    heading: f64,
    ideal_heading: f64,
    cross_track: f64,
    angle: f64,
    offset: f64,
    visible: bool,
}

/// The recording, frame by frame in capture-time order.
pub struct Run {
    path: PathBuf,
    rows: BTreeMap<u64, Row>,
    images: u64,
    /// The file ended early, if so.
    truncated: Option<String>,
}

/// Median and 99th percentile (nearest rank) of `v`, ms; zeros when empty.
fn p50_p99(v: &mut [f64]) -> (f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0);
    }
    v.sort_by(f64::total_cmp);
    let at = |q: f64| v[((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1];
    (at(0.5), at(0.99))
}

fn wrap_deg(a: f64) -> f64 {
    (a + 180.0).rem_euclid(360.0) - 180.0
}

impl Run {
    /// Reads `path` (streamed; images are counted, not decoded). A file
    /// that ends early is read up to where it ends (noted in the summary).
    ///
    /// Errors: the file cannot be opened, a message is not the JSON the
    /// recorder writes.
    pub fn read(path: &Path) -> Result<Run, String> {
        let mut run = Run {
            path: path.to_path_buf(),
            rows: BTreeMap::new(),
            images: 0,
            truncated: None,
        };
        for m in Messages::open(path)? {
            let m = match m {
                Ok(m) => m,
                Err(e) => {
                    run.truncated = Some(e);
                    break;
                }
            };
            if m.topic == pipetrack_recorder::read::IMAGE_TOPIC {
                run.images += 1;
                continue;
            }
            let known = [DETECTION_TOPIC, TRACK_TOPIC, "/pipetrack/command", "/pipetrack/truth"];
            if !known.contains(&m.topic.as_str()) {
                continue;
            }
            let v: Value = serde_json::from_slice(&m.data).map_err(|e| format!("{}: {e}", m.topic))?;
            let f = |v: &Value, k: &str| v[k].as_f64().unwrap_or(0.0);
            // Negative when capture times are simulated (`pipetrack sim --fast`).
            let lat = (m.publish_time as f64 - m.log_time as f64) * 1e-6;
            let row = run.rows.entry(m.log_time).or_default();
            match m.topic.as_str() {
                DETECTION_TOPIC => {
                    row.det = Some(Det {
                        found: v["found"].as_bool().unwrap_or(false),
                        angle: f(&v, "angle_deg"),
                        offset: f(&v, "offset_px"),
                        confidence: f(&v, "confidence"),
                    });
                    row.lat_det = Some(lat);
                }
                TRACK_TOPIC => {
                    row.track = Some(Track {
                        status: v["status"].as_str().unwrap_or("lost").to_string(),
                        angle: f(&v, "angle_deg"),
                        offset: f(&v, "offset_px"),
                    });
                    row.lat_track = Some(lat);
                }
                "/pipetrack/command" => {
                    let d = &v["demand"];
                    row.cmd = Some(Cmd {
                        mode: v["mode"].as_str().unwrap_or("").to_string(),
                        surge: f(d, "surge_mps"),
                        sway: f(d, "sway_mps"),
                        yaw_rate_deg: f(d, "yaw_rate_rps").to_degrees(),
                    });
                    row.lat_cmd = Some(lat);
                }
                _ => {
                    row.truth = Some(Truth {
                        x: f(&v, "robot_x_m"),
                        y: f(&v, "robot_y_m"),
                        heading: f(&v, "robot_heading_deg"),
                        ideal_heading: f(&v, "ideal_heading_deg"),
                        cross_track: f(&v, "cross_track_m"),
                        angle: f(&v, "angle_deg"),
                        offset: f(&v, "offset_px"),
                        visible: v["visible"].as_bool().unwrap_or(false),
                    });
                }
            }
        }
        // Only frames vision saw count.
        run.rows.retain(|_, r| r.det.is_some());
        Ok(run)
    }

    fn t0(&self) -> u64 {
        self.rows.keys().next().copied().unwrap_or(0)
    }

    /// Seconds since the first frame, for each frame.
    fn times(&self) -> impl Iterator<Item = (f64, &Row)> {
        let t0 = self.t0();
        self.rows.iter().map(move |(&t, r)| ((t - t0) as f64 * 1e-9, r))
    }

    /// The summary (module doc for the rules).
    pub fn summary(&self) -> Summary {
        let mut s = Summary {
            recording: self.path.display().to_string(),
            frames: self.rows.len() as u64,
            images: self.images,
            truncated: self.truncated.clone(),
            ..Default::default()
        };
        let times: Vec<(f64, &Row)> = self.times().collect();
        s.duration_s = times.last().map_or(0.0, |t| t.0);
        let dt = if times.len() > 1 {
            s.duration_s / (times.len() - 1) as f64
        } else {
            0.0
        };
        let (mut found, mut tracking, mut confidences) = (0u64, 0u64, Vec::new());
        let (mut had_estimate, mut lost_at, mut untracked_since) = (false, None::<f64>, None::<f64>);
        let mut follow_from = None;
        let (mut ct2, mut h2, mut n_err, mut visible, mut hits) = (0.0, 0.0, 0u64, 0u64, 0u64);
        let mut last_xy: Option<(f64, f64)> = None;
        for &(t, r) in &times {
            let det = r.det.expect("kept rows have a detection");
            if det.found {
                found += 1;
                confidences.push(det.confidence);
            }
            if follow_from.is_none() && r.cmd.as_ref().is_some_and(|c| c.mode == "follow") {
                follow_from = Some(t);
            }
            if let Some(tr) = &r.track {
                if tr.status == "tracking" {
                    tracking += 1;
                    if let Some(t0) = lost_at.take() {
                        s.longest_reacquire_s = s.longest_reacquire_s.max(t - t0);
                    }
                }
                if had_estimate && tr.status == "lost" {
                    s.lost_events += 1;
                    lost_at = Some(t);
                }
                had_estimate = tr.has_estimate();
                if follow_from.is_some() && tr.status != "tracking" {
                    let t0 = *untracked_since.get_or_insert(t);
                    s.longest_untracked_s = s.longest_untracked_s.max(t - t0 + dt);
                } else {
                    untracked_since = None;
                }
            }
            if let Some(tr) = &r.truth {
                if let Some((x, y)) = last_xy {
                    s.distance_travelled_m = Some(s.distance_travelled_m.unwrap_or(0.0) + (tr.x - x).hypot(tr.y - y));
                }
                last_xy = Some((tr.x, tr.y));
                if follow_from.is_some() {
                    ct2 += tr.cross_track * tr.cross_track;
                    let he = wrap_deg(tr.ideal_heading - tr.heading);
                    h2 += he * he;
                    n_err += 1;
                    let ct_max = s.cross_track_max_cm.get_or_insert(0.0);
                    *ct_max = ct_max.max(tr.cross_track.abs() * 100.0);
                }
                if tr.visible {
                    visible += 1;
                    hits += u64::from(
                        det.found
                            && angle_diff_deg(det.angle, tr.angle).abs() <= HIT_ANGLE_DEG
                            && (det.offset - tr.offset).abs() <= HIT_OFFSET_PX,
                    );
                }
            }
        }
        s.lost_not_reacquired = u32::from(lost_at.is_some());
        if s.frames > 0 {
            s.detection_found_percent = found as f64 / s.frames as f64 * 100.0;
            s.tracking_percent = tracking as f64 / s.frames as f64 * 100.0;
        }
        s.confidence_median = p50_p99(&mut confidences).0;
        s.follow_from_s = follow_from;
        if n_err > 0 {
            s.cross_track_rms_cm = Some((ct2 / n_err as f64).sqrt() * 100.0);
            s.heading_rms_deg = Some((h2 / n_err as f64).sqrt());
        }
        if visible > 0 {
            s.detection_hit_percent = Some(hits as f64 / visible as f64 * 100.0);
        }
        if self.latencies_real() {
            let lat = |pick: Pick| {
                let mut v: Vec<f64> = self.rows.values().filter_map(pick).collect();
                let (a, b) = p50_p99(&mut v);
                (Some(a), Some(b))
            };
            (s.latency_detection_p50_ms, s.latency_detection_p99_ms) = lat(|r| r.lat_det);
            (s.latency_track_p50_ms, s.latency_track_p99_ms) = lat(|r| r.lat_track);
            (s.latency_command_p50_ms, s.latency_command_p99_ms) = lat(|r| r.lat_cmd);
        }
        s
    }

    /// Whether capture times are on the recorder's clock: no message
    /// arrived before its capture time (with simulated capture times, as in
    /// `pipetrack sim --fast`, they do, and latencies mean nothing).
    fn latencies_real(&self) -> bool {
        self.rows
            .values()
            .flat_map(|r| [r.lat_det, r.lat_track, r.lat_cmd])
            .flatten()
            .all(|l| l >= 0.0)
    }
}

/// The figures of a recording (module doc for the rules). `None`: not in
/// the recording (ground truth outside simulation).
#[derive(Clone, Debug, Default, Serialize)]
pub struct Summary {
    pub recording: String,
    /// Frames with a detection, and the images the file holds.
    pub frames: u64,
    pub images: u64,
    /// First to last frame, seconds.
    pub duration_s: f64,
    pub detection_found_percent: f64,
    pub confidence_median: f64,
    pub tracking_percent: f64,
    pub lost_events: u32,
    pub lost_not_reacquired: u32,
    pub longest_reacquire_s: f64,
    pub longest_untracked_s: f64,
    /// First frame with the controller in Follow, seconds.
    pub follow_from_s: Option<f64>,
    pub cross_track_rms_cm: Option<f64>,
    pub cross_track_max_cm: Option<f64>,
    pub heading_rms_deg: Option<f64>,
    pub detection_hit_percent: Option<f64>,
    pub distance_travelled_m: Option<f64>,
    /// Capture → received by the recorder, ms; `None` when the capture
    /// times are simulated (`pipetrack sim --fast`).
    pub latency_detection_p50_ms: Option<f64>,
    pub latency_detection_p99_ms: Option<f64>,
    pub latency_track_p50_ms: Option<f64>,
    pub latency_track_p99_ms: Option<f64>,
    pub latency_command_p50_ms: Option<f64>,
    pub latency_command_p99_ms: Option<f64>,
    /// The file ended early (a recorder killed mid-run), if so.
    pub truncated: Option<String>,
}

impl Summary {
    /// The summary as (name, value) rows, values formatted; ground-truth
    /// rows only when present.
    pub fn rows(&self) -> Vec<(&'static str, String)> {
        let opt = |v: Option<f64>, digits: usize| v.map_or("–".to_string(), |v| format!("{v:.digits$}"));
        let mut rows = vec![
            ("frames (images recorded)", format!("{} ({})", self.frames, self.images)),
            ("duration", format!("{:.1} s", self.duration_s)),
            ("pipe found", format!("{:.1} %", self.detection_found_percent)),
            ("median confidence", format!("{:.2}", self.confidence_median)),
            ("tracking", format!("{:.1} %", self.tracking_percent)),
            (
                "lost events (not reacquired)",
                format!("{} ({})", self.lost_events, self.lost_not_reacquired),
            ),
            ("longest reacquisition", format!("{:.1} s", self.longest_reacquire_s)),
            ("longest untracked", format!("{:.1} s", self.longest_untracked_s)),
            ("following from", opt(self.follow_from_s, 1) + " s"),
        ];
        if self.cross_track_rms_cm.is_some() || self.detection_hit_percent.is_some() {
            rows.extend([
                (
                    "cross-track RMS / max (truth)",
                    format!(
                        "{} / {} cm",
                        opt(self.cross_track_rms_cm, 1),
                        opt(self.cross_track_max_cm, 1)
                    ),
                ),
                ("heading RMS (truth)", opt(self.heading_rms_deg, 1) + "°"),
                ("detection hits (truth)", opt(self.detection_hit_percent, 1) + " %"),
                ("distance travelled (truth)", opt(self.distance_travelled_m, 2) + " m"),
            ]);
        }
        let lat = |a: Option<f64>, b: Option<f64>| match (a, b) {
            (Some(a), Some(b)) => format!("{a:.2} / {b:.2} ms"),
            _ => "– (simulated capture times)".to_string(),
        };
        rows.extend([
            (
                "capture → detection p50 / p99",
                lat(self.latency_detection_p50_ms, self.latency_detection_p99_ms),
            ),
            (
                "capture → track p50 / p99",
                lat(self.latency_track_p50_ms, self.latency_track_p99_ms),
            ),
            (
                "capture → command p50 / p99",
                lat(self.latency_command_p50_ms, self.latency_command_p99_ms),
            ),
        ]);
        rows
    }

    /// The rows as a two-column text table.
    pub fn table(&self) -> String {
        let rows = self.rows();
        let w = rows.iter().map(|r| r.0.chars().count()).max().unwrap_or(0);
        let mut s = format!("{}\n", self.recording);
        for (k, v) in rows {
            s.push_str(&format!("  {k:<w$}  {v}\n"));
        }
        if let Some(t) = &self.truncated {
            s.push_str(&format!("  note: {t}\n"));
        }
        s
    }
}

const RAW: Rgb = image::Rgb([230, 120, 20]);
const FILTERED: Rgb = image::Rgb([40, 90, 200]);
const TRUTH: Rgb = image::Rgb([30, 150, 60]);
const MAGENTA: Rgb = image::Rgb([170, 40, 160]);

/// Axes over `[0, t1]` × the data range of `ys` (padded; at least ±`min_half`).
fn time_axes(area: [f64; 4], t1: f64, ys: impl Iterator<Item = f64>, min_half: f64) -> Axes {
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    for y in ys.filter(|y| y.is_finite()) {
        lo = lo.min(y);
        hi = hi.max(y);
    }
    if lo > hi {
        (lo, hi) = (0.0, 0.0);
    }
    let mid = (lo + hi) / 2.0;
    let half = ((hi - lo) / 2.0 * 1.08).max(min_half);
    Axes {
        area,
        x: [0.0, t1.max(1e-3)],
        y: [mid - half, mid + half],
        y_down: false,
    }
}

/// Draws `pts` as polylines broken where a point is `None`.
fn broken_line(axes: &Axes, c: &mut Canvas, pts: &[(f64, Option<f64>)], width: u32, col: Rgb) {
    let mut run: Vec<(f64, f64)> = Vec::new();
    for &(t, v) in pts {
        match v {
            Some(v) => run.push((t, v)),
            None => {
                if run.len() > 1 {
                    axes.polyline(c, run.iter().copied(), width, col);
                }
                run.clear();
            }
        }
    }
    if run.len() > 1 {
        axes.polyline(c, run, width, col);
    }
}

impl Run {
    /// Angle or offset over time: raw detection, filtered track, truth.
    fn plot_measure(
        &self,
        title: &str,
        unit: &str,
        pick: fn(&Row) -> [Option<f64>; 3],
        path: &Path,
    ) -> Result<(), String> {
        let series: Vec<(f64, [Option<f64>; 3])> = self.times().map(|(t, r)| (t, pick(r))).collect();
        let t1 = series.last().map_or(1.0, |s| s.0);
        let mut c = Canvas::new(1000, 560);
        // The range of the filtered track and the truth (the raw detections'
        // when there are neither): a wild raw detection would flatten the
        // rest; raw values beyond the range are drawn at its edge.
        let steady = series.iter().any(|s| s.1[1].is_some() || s.1[2].is_some());
        let axes = time_axes(
            [110.0, 70.0, 970.0, 480.0],
            t1,
            series.iter().flat_map(|s| {
                let k = if steady { 1 } else { 0 };
                s.1[k..].iter().flatten().copied()
            }),
            5.0,
        );
        axes.draw(&mut c, "t [s]", unit);
        let has_truth = series.iter().any(|s| s.1[2].is_some());
        let [lo, hi] = axes.y;
        let col = |k: usize| {
            series
                .iter()
                .map(|s| (s.0, s.1[k].map(|v| v.clamp(lo, hi))))
                .collect::<Vec<_>>()
        };
        if has_truth {
            broken_line(&axes, &mut c, &col(2), 4, TRUTH);
        }
        broken_line(&axes, &mut c, &col(0), 1, RAW);
        broken_line(&axes, &mut c, &col(1), 2, FILTERED);
        let mut entries = vec![("raw detection", RAW), ("filtered (track)", FILTERED)];
        if has_truth {
            entries.push(("truth", TRUTH));
        }
        legend(&mut c, &axes, &entries);
        c.text(110, 16, title, 2, image::Rgb([20, 20, 20]));
        c.save(path)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))
    }

    fn plot_commands(&self, path: &Path) -> Result<(), String> {
        let rows: Vec<(f64, &Cmd)> = self
            .times()
            .filter_map(|(t, r)| r.cmd.as_ref().map(|c| (t, c)))
            .collect();
        let t1 = rows.last().map_or(1.0, |s| s.0);
        let mut c = Canvas::new(1000, 800);
        let top = time_axes(
            [110.0, 70.0, 970.0, 330.0],
            t1,
            rows.iter().flat_map(|r| [r.1.surge, r.1.sway]),
            0.05,
        );
        top.draw(&mut c, "t [s]", "surge, sway [m/s]");
        top.polyline(&mut c, rows.iter().map(|r| (r.0, r.1.surge)), 2, FILTERED);
        top.polyline(&mut c, rows.iter().map(|r| (r.0, r.1.sway)), 2, RAW);
        legend(&mut c, &top, &[("surge", FILTERED), ("sway", RAW)]);
        let bottom = time_axes(
            [110.0, 430.0, 970.0, 690.0],
            t1,
            rows.iter().map(|r| r.1.yaw_rate_deg),
            5.0,
        );
        bottom.draw(&mut c, "t [s]", "yaw rate [deg/s]");
        bottom.polyline(&mut c, rows.iter().map(|r| (r.0, r.1.yaw_rate_deg)), 2, MAGENTA);
        // The mode along the bottom: green in Follow, grey otherwise.
        for w in rows.windows(2) {
            let (u0, _) = bottom.px(w[0].0, 0.0);
            let (u1, _) = bottom.px(w[1].0, 0.0);
            let col = if w[0].1.mode == "follow" {
                TRUTH
            } else {
                image::Rgb([170, 170, 170])
            };
            c.fill_rect(u0 as i64, 748, u1.ceil() as i64, 760, col);
        }
        c.text(
            110,
            770,
            "mode: green = follow, grey = search / hold / safe",
            2,
            image::Rgb([20, 20, 20]),
        );
        c.text(110, 16, "motion commands", 2, image::Rgb([20, 20, 20]));
        c.save(path)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))
    }

    fn plot_confidence(&self, path: &Path) -> Result<(), String> {
        let pts: Vec<(f64, Option<f64>)> = self
            .times()
            .map(|(t, r)| (t, r.det.filter(|d| d.found).map(|d| d.confidence)))
            .collect();
        let t1 = pts.last().map_or(1.0, |s| s.0);
        let mut c = Canvas::new(1000, 460);
        let axes = Axes {
            area: [110.0, 70.0, 970.0, 380.0],
            x: [0.0, t1.max(1e-3)],
            y: [0.0, 1.0],
            y_down: false,
        };
        axes.draw(&mut c, "t [s]", "confidence");
        broken_line(&axes, &mut c, &pts, 2, RAW);
        c.text(
            110,
            16,
            "detection confidence (gaps: no pipe found)",
            2,
            image::Rgb([20, 20, 20]),
        );
        c.save(path)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))
    }

    fn plot_latency(&self, path: &Path) -> Result<(), String> {
        if !self.latencies_real() {
            let mut c = Canvas::new(1000, 200);
            c.text(
                110,
                90,
                "no latencies: the capture times of this recording are simulated (pipetrack sim --fast)",
                2,
                image::Rgb([20, 20, 20]),
            );
            return c
                .save(path)
                .map_err(|e| format!("cannot write {}: {e}", path.display()));
        }
        let picks: [(&str, Pick, Rgb); 3] = [
            ("detection", |r| r.lat_det, RAW),
            ("track", |r| r.lat_track, FILTERED),
            ("command", |r| r.lat_cmd, MAGENTA),
        ];
        let all: Vec<Vec<f64>> = picks
            .iter()
            .map(|(_, p, _)| {
                let mut v: Vec<f64> = self.rows.values().filter_map(p).collect();
                v.sort_by(f64::total_cmp);
                v
            })
            .collect();
        // Up to the largest 99th percentile, 60 bins.
        let hi = all.iter().map(|v| p50_p99(&mut v.clone()).1).fold(1.0f64, f64::max) * 1.2;
        const BINS: usize = 60;
        let hist: Vec<Vec<f64>> = all
            .iter()
            .map(|v| {
                let mut h = vec![0.0; BINS];
                for &x in v {
                    h[((x / hi * BINS as f64) as usize).min(BINS - 1)] += 1.0;
                }
                h
            })
            .collect();
        let top = hist.iter().flatten().copied().fold(1.0, f64::max);
        let mut c = Canvas::new(1000, 520);
        let axes = Axes {
            area: [110.0, 70.0, 970.0, 440.0],
            x: [0.0, hi],
            y: [0.0, top * 1.1],
            y_down: false,
        };
        axes.draw(
            &mut c,
            "capture to received by the recorder [ms] (last bin: and above)",
            "frames",
        );
        for (h, (_, _, col)) in hist.iter().zip(&picks) {
            let step = hi / BINS as f64;
            let pts = h
                .iter()
                .enumerate()
                .flat_map(|(i, &n)| [(i as f64 * step, n), ((i + 1) as f64 * step, n)]);
            axes.polyline(&mut c, pts, 2, *col);
        }
        let entries: Vec<(&str, Rgb)> = picks.iter().map(|(n, _, c)| (*n, *c)).collect();
        legend(&mut c, &axes, &entries);
        c.text(110, 16, "latency by stage output", 2, image::Rgb([20, 20, 20]));
        c.save(path)
            .map_err(|e| format!("cannot write {}: {e}", path.display()))
    }
}

/// The files [`write_report`] writes into its folder, in page order, with
/// their captions.
pub const PLOTS: [(&str, &str); 5] = [
    ("angle.png", "Axis angle: raw detection, filtered track, truth"),
    ("offset.png", "Axis offset: raw detection, filtered track, truth"),
    ("commands.png", "Motion commands and mode"),
    ("confidence.png", "Detection confidence"),
    ("latency.png", "Latency from capture to each stage's output"),
];

/// Writes the plots of [`PLOTS`] and `report.html` (the table and the plots,
/// inlined) into `dir` (created if missing); returns the page's path.
pub fn write_report(run: &Run, summary: &Summary, dir: &Path) -> Result<PathBuf, String> {
    std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    run.plot_measure(
        "axis angle",
        "angle [deg]",
        |r| {
            [
                r.det.filter(|d| d.found).map(|d| d.angle),
                r.track.as_ref().filter(|t| t.has_estimate()).map(|t| t.angle),
                r.truth.filter(|t| t.visible).map(|t| t.angle),
            ]
        },
        &dir.join(PLOTS[0].0),
    )?;
    run.plot_measure(
        "axis offset",
        "offset [px]",
        |r| {
            [
                r.det.filter(|d| d.found).map(|d| d.offset),
                r.track.as_ref().filter(|t| t.has_estimate()).map(|t| t.offset),
                r.truth.filter(|t| t.visible).map(|t| t.offset),
            ]
        },
        &dir.join(PLOTS[1].0),
    )?;
    run.plot_commands(&dir.join(PLOTS[2].0))?;
    run.plot_confidence(&dir.join(PLOTS[3].0))?;
    run.plot_latency(&dir.join(PLOTS[4].0))?;
    let esc = |s: &str| s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;");
    let mut html = String::from(
        "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>pipetrack report</title>\n<style>\
         body{font-family:sans-serif;margin:2em;max-width:1040px;color:#222}\
         table{border-collapse:collapse}td{padding:3px 12px;border-bottom:1px solid #ddd}\
         td:first-child{color:#555}figure{margin:1.5em 0}img{max-width:100%;border:1px solid #ccc}\
         </style></head><body>\n",
    );
    html.push_str(&format!(
        "<h1>pipetrack report</h1>\n<p>{}</p>\n<table>\n",
        esc(&summary.recording)
    ));
    for (k, v) in summary.rows() {
        html.push_str(&format!("<tr><td>{}</td><td>{}</td></tr>\n", esc(k), esc(&v)));
    }
    html.push_str("</table>\n");
    if let Some(t) = &summary.truncated {
        html.push_str(&format!("<p><b>Note:</b> {}</p>\n", esc(t)));
    }
    for (file, caption) in PLOTS {
        let png = std::fs::read(dir.join(file)).map_err(|e| format!("cannot read back {file}: {e}"))?;
        let b64 = base64::engine::general_purpose::STANDARD.encode(png);
        html.push_str(&format!(
            "<figure><img alt=\"{caption}\" src=\"data:image/png;base64,{b64}\"><figcaption>{caption}</figcaption></figure>\n"
        ));
    }
    html.push_str("</body></html>\n");
    let page = dir.join("report.html");
    std::fs::write(&page, html).map_err(|e| format!("cannot write {}: {e}", page.display()))?;
    Ok(page)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;
    use std::collections::BTreeMap as Map;

    /// A recording of 10 frames at 10 Hz: found on all but frame 4; the
    /// track is tracking except lost on frames 5–6; in Follow from frame 1;
    /// truth: cross-track 0.03 m, heading error 4° on every frame, visible,
    /// the detection within the hit window except on frame 9. Messages
    /// arrive 2 ms (detection), 3 ms (track) and 4 ms (command) after capture.
    fn recording(path: &Path) {
        let mut w = mcap::WriteOptions::new()
            .create(std::io::BufWriter::new(std::fs::File::create(path).unwrap()))
            .unwrap();
        let mut ch = Map::new();
        for topic in [DETECTION_TOPIC, TRACK_TOPIC, "/pipetrack/command", "/pipetrack/truth"] {
            let s = w.add_schema("x", "jsonschema", b"{}").unwrap();
            ch.insert(topic, w.add_channel(s, topic, "json", &Map::new()).unwrap());
        }
        for k in 0..10u64 {
            let t = 1_000_000_000 + k * 100_000_000;
            let mut put = |topic: &str, after_ms: u64, v: Value| {
                let header = mcap::records::MessageHeader {
                    channel_id: ch[topic],
                    sequence: k as u32,
                    log_time: t,
                    publish_time: t + after_ms * 1_000_000,
                };
                w.write_to_known_channel(&header, v.to_string().as_bytes()).unwrap();
            };
            let off = if k == 9 { 40.0 } else { 10.0 };
            put(
                DETECTION_TOPIC,
                2,
                json!({"found": k != 4, "angle_deg": 1.0, "offset_px": off, "confidence": 0.5 + k as f64 * 0.01}),
            );
            let status = match k {
                5 | 6 => "lost",
                _ => "tracking",
            };
            put(
                TRACK_TOPIC,
                3,
                json!({"status": status, "angle_deg": 1.0, "offset_px": 10.0}),
            );
            let mode = if k == 0 { "search" } else { "follow" };
            put(
                "/pipetrack/command",
                4,
                json!({"mode": mode, "demand": {"surge_mps": 0.1, "sway_mps": 0.0, "yaw_rate_rps": 0.0}}),
            );
            put(
                "/pipetrack/truth",
                1,
                json!({"robot_x_m": 0.01 * k as f64, "robot_y_m": 0.0, "robot_heading_deg": 0.0,
                       "ideal_heading_deg": 4.0, "cross_track_m": 0.03, "angle_deg": 0.0,
                       "offset_px": 12.0, "visible": true}),
            );
        }
        w.finish().unwrap();
    }

    #[test]
    fn the_summary_follows_its_rules() {
        let dir = std::env::temp_dir().join(format!("pipetrack-report-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("run.mcap");
        recording(&path);
        let run = Run::read(&path).unwrap();
        let s = run.summary();
        assert_eq!(s.frames, 10);
        assert!((s.duration_s - 0.9).abs() < 1e-9);
        assert!((s.detection_found_percent - 90.0).abs() < 1e-9);
        assert!((s.tracking_percent - 80.0).abs() < 1e-9);
        assert_eq!((s.lost_events, s.lost_not_reacquired), (1, 0));
        // Lost at frame 5 (t = 0.5), tracking again at frame 7 (t = 0.7).
        assert!((s.longest_reacquire_s - 0.2).abs() < 1e-9, "{}", s.longest_reacquire_s);
        // Frames 5 and 6 untracked: 2 frames of 0.1 s.
        assert!((s.longest_untracked_s - 0.2).abs() < 1e-9, "{}", s.longest_untracked_s);
        assert_eq!(s.follow_from_s, Some(0.1));
        assert!((s.cross_track_rms_cm.unwrap() - 3.0).abs() < 1e-9);
        assert!((s.heading_rms_deg.unwrap() - 4.0).abs() < 1e-9);
        // Hits: not frame 4 (not found) nor 9 (offset 28 px off).
        assert!((s.detection_hit_percent.unwrap() - 80.0).abs() < 1e-9);
        assert!((s.distance_travelled_m.unwrap() - 0.09).abs() < 1e-9);
        assert_eq!(s.latency_detection_p50_ms, Some(2.0));
        assert_eq!(s.latency_command_p99_ms, Some(4.0));
        let page = write_report(&run, &s, &dir.join("out")).unwrap();
        let html = std::fs::read_to_string(&page).unwrap();
        assert_eq!(html.matches("data:image/png;base64,").count(), PLOTS.len());
        assert!(html.contains("80.0 %"), "the table is on the page");
        for (file, _) in PLOTS {
            assert!(
                std::fs::metadata(dir.join("out").join(file)).unwrap().len() > 1000,
                "{file}"
            );
        }
        let _ = std::fs::remove_dir_all(&dir);
    }
}
