//! What the page shows besides the pixels: one chart point per frame (its
//! detection, track state, command and, in simulation, truth, joined by
//! the frame's capture time), each stage's last heartbeat, and the
//! viewer's counters; [`Model::data_json`] is the body of `/data.json`.
//!
//! Every change to a point gives it a new revision; a client that sends the
//! last revision it has gets only the points changed since (a point is
//! typically sent twice: once with its detection, once complete).

use std::collections::VecDeque;
use std::time::Instant;

use pipetrack_common::geometry::Axis;
use pipetrack_common::topics::{Heartbeat, SafeReason, SimTruth, SkipReason, StageId, StageState};
use pipetrack_common::{Detection, MotionCommand, TrackState};
use serde_json::{json, Value};

/// One frame's chart point.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Point {
    /// Revision of the last change.
    pub rev: u64,
    /// The frame's capture time, `CLOCK_MONOTONIC` ns (the join key).
    pub timestamp_ns: u64,
    /// The frame's sequence number (from whichever message came first).
    pub seq: u64,
    /// Vision's detection.
    pub det: Option<Detection>,
    /// The tracker's state.
    pub track: Option<TrackState>,
    /// Motion's command.
    pub cmd: Option<MotionCommand>,
    /// The simulator's truth.
    pub truth: Option<SimTruth>,
}

/// The last heartbeat of a stage and when it arrived.
#[derive(Clone, Copy, Debug, Default)]
pub struct StageHealth {
    /// The last heartbeat.
    pub last: Option<Heartbeat>,
    /// When it arrived.
    pub at: Option<Instant>,
    /// Heartbeats received.
    pub beats: u64,
    /// Times the pid changed (the stage was restarted).
    pub restarts: u32,
}

/// How a stage looks from its heartbeats.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Health {
    /// No heartbeat yet.
    Unknown,
    /// Heartbeats stopped (none for [`Model::stale_after_s`]).
    Dead,
    /// Alive but not running (starting, idle, degraded, stopping).
    Warn,
    /// Running.
    Ok,
}

impl Health {
    /// Lower-case name, also the page's CSS class.
    pub const fn name(self) -> &'static str {
        match self {
            Health::Unknown => "unknown",
            Health::Dead => "dead",
            Health::Warn => "warn",
            Health::Ok => "ok",
        }
    }
}

/// Counters of the frame path, mirrored on the page.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct FrameCounters {
    /// Frames received from `frames`.
    pub seen: u64,
    /// Frames turned into JPEG.
    pub encoded: u64,
    /// Frames not encoded: above the rate bound, the encoder busy or no
    /// client watching.
    pub skipped: u64,
    /// Frames the viewer never got (gaps in the sequence numbers: the
    /// topic's queue replaced them while the viewer was busy).
    pub missed: u64,
    /// Sequence number of the last frame received.
    pub last_seq: u64,
}

/// The viewer's state for `/data.json`.
#[derive(Debug)]
pub struct Model {
    /// `t` = 0 on the charts: capture times are sent as seconds from this.
    pub origin_ns: u64,
    /// Points, oldest first (by capture time).
    pub points: VecDeque<Point>,
    /// How many points are kept.
    pub capacity: usize,
    /// The last revision given out.
    pub rev: u64,
    /// Per stage, in [`StageId::ALL`] order.
    pub stages: [StageHealth; 4],
    /// A stage is dead after this long without a heartbeat, seconds.
    pub stale_after_s: f64,
    /// The frame path's counters.
    pub frames: FrameCounters,
    /// Size of the last frame (for the axis of a point without detection).
    pub frame_size: (u32, u32),
    /// The topic prefix, shown on the page.
    pub prefix: String,
    /// HTTP requests served.
    pub requests: u64,
}

/// How many of the newest points a new message looks through for its
/// frame's point (messages of one frame arrive within a few frames).
const JOIN_WINDOW: usize = 64;

impl Model {
    /// An empty model keeping `capacity` points, with `t` = 0 at `origin_ns`.
    pub fn new(prefix: &str, origin_ns: u64, capacity: usize, heartbeat_ms: u64) -> Model {
        Model {
            origin_ns,
            points: VecDeque::with_capacity(capacity.max(1)),
            capacity: capacity.max(1),
            rev: 0,
            stages: [StageHealth::default(); 4],
            stale_after_s: (3.0 * heartbeat_ms as f64 / 1000.0).max(1.0),
            frames: FrameCounters::default(),
            frame_size: (0, 0),
            prefix: prefix.to_string(),
            requests: 0,
        }
    }

    /// The point of the frame captured at `timestamp_ns` (created in capture
    /// time order if new), with a new revision, for `f` to fill in.
    fn point(&mut self, timestamp_ns: u64, seq: u64, f: impl FnOnce(&mut Point)) {
        self.rev += 1;
        let rev = self.rev;
        let n = self.points.len();
        let window = n.saturating_sub(JOIN_WINDOW)..n;
        let found = window
            .clone()
            .rev()
            .find(|&i| self.points[i].timestamp_ns == timestamp_ns);
        let i = match found {
            Some(i) => i,
            None => {
                let at = window
                    .clone()
                    .rev()
                    .find(|&i| self.points[i].timestamp_ns < timestamp_ns)
                    .map_or(window.start, |i| i + 1);
                self.points.insert(
                    at,
                    Point {
                        timestamp_ns,
                        seq,
                        ..Point::default()
                    },
                );
                if self.points.len() <= self.capacity {
                    at
                } else if at == 0 {
                    // Older than every point kept: nothing to show it beside.
                    self.points.pop_front();
                    return;
                } else {
                    self.points.pop_front();
                    at - 1
                }
            }
        };
        let p = &mut self.points[i];
        p.rev = rev;
        f(p);
    }

    /// Adds a detection to its frame's point.
    pub fn detection(&mut self, d: Detection) {
        self.frame_size = (d.width, d.height);
        self.point(d.timestamp_ns, d.seq, |p| p.det = Some(d));
    }

    /// Adds a track state to its frame's point.
    pub fn track(&mut self, t: TrackState) {
        self.point(t.timestamp_ns, t.seq, |p| p.track = Some(t));
    }

    /// Adds a command to its frame's point.
    pub fn command(&mut self, c: MotionCommand) {
        self.point(c.timestamp_ns, c.seq, |p| p.cmd = Some(c));
    }

    /// Adds the simulator's truth to its frame's point.
    pub fn truth(&mut self, t: SimTruth) {
        self.point(t.timestamp_ns, t.seq, |p| p.truth = Some(t));
    }

    /// Takes a heartbeat received at `now` (unknown stages are ignored).
    pub fn heartbeat(&mut self, h: Heartbeat, now: Instant) {
        let Some(stage) = StageId::from_code(h.stage) else {
            return;
        };
        let s = &mut self.stages[stage as usize];
        if s.last.is_some_and(|l| l.pid != h.pid) {
            s.restarts += 1;
        }
        s.last = Some(h);
        s.at = Some(now);
        s.beats += 1;
    }

    /// How stage `k` ([`StageId::ALL`] order) looks at `now`.
    pub fn health(&self, k: usize, now: Instant) -> Health {
        let s = &self.stages[k];
        match (s.last, s.at) {
            (Some(h), Some(at)) => {
                if now.saturating_duration_since(at).as_secs_f64() > self.stale_after_s {
                    Health::Dead
                } else if h.stage_state() == Some(StageState::Running) {
                    Health::Ok
                } else {
                    Health::Warn
                }
            }
            _ => Health::Unknown,
        }
    }

    /// Seconds from the origin to `ns` (negative before it).
    fn t(&self, ns: u64) -> f64 {
        (ns as i128 - self.origin_ns as i128) as f64 / 1e9
    }

    /// One point as JSON.
    pub fn point_json(&self, p: &Point) -> Value {
        let (w, h) = p.det.map_or(self.frame_size, |d| (d.width, d.height));
        let det = p.det.map(|d| {
            json!({
                "found": d.found, "angle": d.angle_deg, "offset": d.offset_px, "width": d.width_px,
                "confidence": d.confidence, "ms": d.timings.total_ms(),
                "edges": if d.found {
                    json!(d.edges.iter().map(|e| [e.x1, e.y1, e.x2, e.y2]).collect::<Vec<_>>())
                } else {
                    Value::Null
                },
            })
        });
        let track = p.track.map(|t| {
            let axis = Axis {
                angle_deg: t.angle_deg as f64,
                offset_px: t.offset_px as f64,
            };
            let ends = (w > 0 && h > 0)
                .then(|| {
                    let (wu, hu) = (w as usize, h as usize);
                    let bottom = h as f64 - 1.0;
                    Some([axis.x_at_row(0.0, wu, hu)?, 0.0, axis.x_at_row(bottom, wu, hu)?, bottom])
                })
                .flatten();
            json!({
                "status": t.status.name(), "estimate": t.status.has_estimate(), "measured": t.measured,
                "angle": t.angle_deg, "offset": t.offset_px, "width": t.width_px,
                "axis": if t.status.has_estimate() { json!(ends) } else { Value::Null },
            })
        });
        let cmd = p.cmd.map(|c| {
            json!({
                "mode": c.mode.name(), "saturated": c.saturated, "surge": c.demand.surge_mps,
                "sway": c.demand.sway_mps, "yaw_rate": c.demand.yaw_rate_rps,
                "heading_error_deg": (c.heading_error_rad as f64).to_degrees(), "cross_track_m": c.cross_track_m,
            })
        });
        let truth = p.truth.map(|t| {
            json!({
                "visible": t.visible, "angle": t.angle_deg, "offset": t.offset_px, "cross_track_m": t.cross_track_m,
            })
        });
        json!({
            "rev": p.rev, "key": p.timestamp_ns.to_string(), "t": self.t(p.timestamp_ns), "seq": p.seq,
            "w": w, "h": h, "det": det, "track": track, "cmd": cmd, "truth": truth,
        })
    }

    /// Stage `k`'s health as JSON.
    fn stage_json(&self, k: usize, now: Instant) -> Value {
        let s = &self.stages[k];
        let mut v = json!({
            "stage": StageId::ALL[k].name(), "health": self.health(k, now).name(),
            "beats": s.beats, "restarts": s.restarts,
        });
        if let (Some(h), Some(at)) = (s.last, s.at) {
            let extra = json!({
                "state": h.stage_state().map_or("unknown", StageState::name),
                "safe_reason": SafeReason::from_code(h.safe_reason).map_or("unknown", SafeReason::name),
                "age_s": now.saturating_duration_since(at).as_secs_f64(),
                "rate_hz": h.rate_hz, "received": h.received, "published": h.published,
                "skipped": h.skipped.iter().sum::<u64>(),
                "skipped_by_reason": SkipReason::ALL.iter().map(|r| (r.name().to_string(), json!(h.skipped[*r as usize])))
                    .collect::<serde_json::Map<_, _>>(),
                "pid": h.pid, "uptime_s": h.timestamp_ns.saturating_sub(h.started_ns) as f64 / 1e9,
                "reconnects": h.reconnects, "last_seq": h.last_seq,
            });
            if let (Value::Object(m), Value::Object(e)) = (&mut v, extra) {
                m.extend(e);
            }
        }
        v
    }

    /// The body of `/data.json?since=REV`: the points changed after `since`
    /// (all kept ones for 0), oldest first, each stage's health, counters.
    pub fn data_json(&self, since: u64, now: Instant, now_ns: u64) -> Value {
        let points: Vec<Value> = self
            .points
            .iter()
            .filter(|p| p.rev > since)
            .map(|p| self.point_json(p))
            .collect();
        json!({
            "prefix": self.prefix, "rev": self.rev, "now_t": self.t(now_ns),
            "points": points,
            "stages": (0..StageId::ALL.len()).map(|k| self.stage_json(k, now)).collect::<Vec<_>>(),
            "frames": {"seen": self.frames.seen, "encoded": self.frames.encoded, "skipped": self.frames.skipped,
                       "missed": self.frames.missed, "last_seq": self.frames.last_seq},
            "requests": self.requests,
        })
    }
}

#[cfg(test)]
mod tests {
    use std::time::Duration;

    use pipetrack_common::{MotionMode, Segment, TrackStatus};

    use super::*;

    fn det(ts: u64, found: bool) -> Detection {
        Detection {
            seq: ts / 10,
            timestamp_ns: ts,
            width: 640,
            height: 480,
            found,
            edges: [
                Segment::from_array([300.0, 0.0, 300.0, 479.0]),
                Segment::from_array([340.0, 0.0, 340.0, 479.0]),
            ],
            angle_deg: 1.5,
            offset_px: 0.5,
            width_px: 40.0,
            confidence: 0.9,
            ..Detection::default()
        }
    }

    #[test]
    fn messages_of_one_frame_join_in_one_point() {
        let mut m = Model::new("p", 1_000_000_000, 100, 200);
        m.truth(SimTruth {
            seq: 1,
            timestamp_ns: 1_500_000_000,
            angle_deg: 2.0,
            visible: true,
            ..SimTruth::default()
        });
        m.detection(det(1_500_000_000, true));
        m.track(TrackState {
            seq: 1,
            timestamp_ns: 1_500_000_000,
            status: TrackStatus::Tracking,
            angle_deg: 0.0,
            offset_px: 10.0,
            ..TrackState::default()
        });
        m.command(MotionCommand {
            seq: 1,
            timestamp_ns: 1_500_000_000,
            mode: MotionMode::Follow,
            ..MotionCommand::default()
        });
        assert_eq!(m.points.len(), 1);
        assert_eq!(m.rev, 4);
        let v = m.data_json(0, Instant::now(), 2_000_000_000);
        let p = &v["points"][0];
        assert_eq!(p["rev"], 4);
        assert_eq!(p["key"], "1500000000");
        assert_eq!(p["t"], 0.5);
        assert_eq!(v["now_t"], 1.0);
        assert_eq!(p["det"]["found"], true);
        assert_eq!(p["det"]["edges"][1][0], 340.0);
        assert_eq!(p["track"]["status"], "tracking");
        assert_eq!(p["cmd"]["mode"], "follow");
        assert_eq!(p["truth"]["angle"], 2.0);
        // The axis at offset 10, vertical: x = 319.5 + 10 on every row.
        let axis = p["track"]["axis"].as_array().unwrap();
        assert_eq!(
            axis.iter().map(|x| x.as_f64().unwrap()).collect::<Vec<_>>(),
            [329.5, 0.0, 329.5, 479.0]
        );
        // Nothing changed since revision 4.
        assert!(m.data_json(4, Instant::now(), 0)["points"]
            .as_array()
            .unwrap()
            .is_empty());
    }

    #[test]
    fn a_point_changed_later_is_sent_again_and_order_is_by_capture_time() {
        let mut m = Model::new("p", 0, 100, 200);
        m.detection(det(100, false));
        m.detection(det(300, true));
        m.detection(det(200, true)); // late: goes between
        let keys = |v: &Value| -> Vec<String> {
            v["points"]
                .as_array()
                .unwrap()
                .iter()
                .map(|p| p["key"].as_str().unwrap().to_string())
                .collect()
        };
        assert_eq!(keys(&m.data_json(0, Instant::now(), 0)), ["100", "200", "300"]);
        let rev = m.rev;
        m.command(MotionCommand {
            timestamp_ns: 100,
            ..MotionCommand::default()
        });
        let v = m.data_json(rev, Instant::now(), 0);
        assert_eq!(keys(&v), ["100"]);
        assert_eq!(v["points"][0]["det"]["edges"], Value::Null, "no edges without a pipe");
        assert_eq!(v["points"][0]["cmd"]["mode"], "stop");
        assert_eq!(v["points"][0]["track"], Value::Null);
    }

    #[test]
    fn keeps_at_most_its_capacity() {
        let mut m = Model::new("p", 0, 10, 200);
        for k in 0..25 {
            m.detection(det(1000 + k, true));
        }
        assert_eq!(m.points.len(), 10);
        assert_eq!(m.points.front().unwrap().timestamp_ns, 1015);
        assert!(m
            .points
            .iter()
            .zip(m.points.iter().skip(1))
            .all(|(a, b)| a.timestamp_ns < b.timestamp_ns));
        assert_eq!(
            m.data_json(0, Instant::now(), 0)["points"].as_array().unwrap().len(),
            10
        );
    }

    #[test]
    fn no_axis_without_an_estimate() {
        let mut m = Model::new("p", 0, 10, 200);
        m.track(TrackState {
            timestamp_ns: 5,
            status: TrackStatus::Acquiring,
            ..TrackState::default()
        });
        let v = m.data_json(0, Instant::now(), 0);
        assert_eq!(v["points"][0]["track"]["axis"], Value::Null);
        assert_eq!(v["points"][0]["track"]["estimate"], false);
    }

    #[test]
    fn stage_health_from_heartbeats() {
        let mut m = Model::new("p", 0, 10, 200);
        let t0 = Instant::now();
        assert_eq!(m.health(0, t0), Health::Unknown);
        let beat = |stage: StageId, state: StageState, pid: u32| Heartbeat {
            stage: stage as u8,
            state: state as u8,
            pid,
            rate_hz: 30.0,
            published: 99,
            skipped: [1, 0, 0, 2, 0],
            ..Heartbeat::default()
        };
        m.heartbeat(beat(StageId::Capture, StageState::Running, 10), t0);
        m.heartbeat(beat(StageId::Vision, StageState::Idle, 11), t0);
        m.heartbeat(beat(StageId::Vision, StageState::Idle, 12), t0);
        m.heartbeat(
            Heartbeat {
                stage: 9,
                ..Heartbeat::default()
            },
            t0,
        );
        assert_eq!(m.health(0, t0), Health::Ok);
        assert_eq!(m.health(1, t0), Health::Warn);
        assert_eq!(m.health(0, t0 + Duration::from_secs(2)), Health::Dead);
        let v = m.data_json(0, t0 + Duration::from_millis(100), 0);
        let s = &v["stages"];
        assert_eq!(s.as_array().unwrap().len(), 4);
        assert_eq!(s[0]["stage"], "capture");
        assert_eq!(s[0]["health"], "ok");
        assert_eq!(s[0]["state"], "running");
        assert_eq!(s[0]["rate_hz"], 30.0);
        assert_eq!(s[0]["skipped"], 3);
        assert_eq!(s[0]["skipped_by_reason"]["send_failed"], 2);
        assert!((s[0]["age_s"].as_f64().unwrap() - 0.1).abs() < 1e-9);
        assert_eq!(s[1]["restarts"], 1);
        assert_eq!(s[1]["beats"], 2);
        assert_eq!(s[2]["health"], "unknown");
        assert!(s[2].get("state").is_none());
    }
}
