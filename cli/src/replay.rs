//! `pipetrack replay FILE.mcap`: vision and the tracker run again on a
//! recording, and each result is checked against what the live run
//! recorded.
//!
//! Rules:
//! - Parameters: `--config FILE`, else the configuration stored in the
//!   recording (`pipetrack record --config`, which `pipetrack sim` passes),
//!   else the defaults; its `[vision]` and `[tracker]` sections, as the
//!   stages read them.
//! - Vision: every recorded frame that has a recorded detection (same
//!   capture time) is detected again with the search hint recorded in that
//!   detection, and compared field by field (everything but the timings;
//!   floats exactly). A frame vision skipped live has no detection and is
//!   counted, not compared.
//! - Tracker: every recorded detection's frame, in capture-time order, goes
//!   through a fresh tracker with the replayed detection (or the recorded
//!   one where the recorder dropped the image: the live tracker had it);
//!   each state is compared with the recorded state of the same capture
//!   time (status, measured, angle, offset, width, exactly).
//! - Exact reproduction needs the exact pixels: a JPEG recording (the
//!   default of `pipetrack record`) is replayed, but its frames differ from
//!   what vision saw, and so may its results; record with `--raw`.
//! - The exit status is non-zero when anything differs or nothing could be
//!   compared.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use pipetrack_common::config::section_from_str_or_default;
use pipetrack_common::Detection;
use pipetrack_recorder::read::{self, Messages};
use pipetrack_tracker::{Tracker, TrackerConfig};
use pipetrack_vision::{PipeDetector, VisionParams};
use serde::Serialize;

/// Arguments of `pipetrack replay`.
#[derive(clap::Args, Debug)]
pub struct ReplayArgs {
    /// The recording (from `pipetrack record --raw` or `pipetrack sim --record F --record-raw`).
    #[arg(value_name = "FILE.mcap")]
    pub recording: PathBuf,
    /// Configuration (its [vision] and [tracker] sections); default: the one stored in the recording.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Print one JSON object instead of the summary.
    #[arg(long)]
    pub json: bool,
}

/// The outcome of a replay.
#[derive(Debug, Default, Serialize)]
pub struct ReplaySummary {
    pub recording: String,
    /// Where the parameters came from: "--config", "recording" or "defaults".
    pub parameters: String,
    /// Image encoding of the recording: "raw" or "jpeg".
    pub images: String,
    pub frames: u64,
    pub frames_without_detection: u64,
    /// Recorded detections whose frame the recorder dropped (they are fed
    /// to the tracker as recorded).
    pub detections_without_image: u64,
    pub undecodable_frames: u64,
    pub detections_compared: u64,
    pub detections_identical: u64,
    pub tracks_compared: u64,
    pub tracks_identical: u64,
    /// Up to 5 differences, described.
    pub first_differences: Vec<String>,
    /// The file's end was unreadable (a recorder killed mid-run), if so.
    pub truncated: Option<String>,
}

/// The recorded track state's compared fields.
#[derive(Debug, PartialEq)]
struct TrackFields {
    status: String,
    measured: bool,
    angle_deg: f32,
    offset_px: f32,
    width_px: f32,
}

fn track_fields(v: &serde_json::Value) -> Option<TrackFields> {
    let f = |k: &str| v[k].as_f64().map(|x| x as f32);
    Some(TrackFields {
        status: v["status"].as_str()?.to_string(),
        measured: v["measured"].as_bool()?,
        angle_deg: f("angle_deg")?,
        offset_px: f("offset_px")?,
        width_px: f("width_px")?,
    })
}

/// The detection without its timings (which differ run to run).
fn comparable(d: &Detection) -> Detection {
    // NaN (the offset of a horizontal pipe) compares equal to NaN.
    let canon = |x: f32| if x.is_nan() { f32::INFINITY } else { x };
    Detection {
        timings: Default::default(),
        angle_deg: canon(d.angle_deg),
        offset_px: canon(d.offset_px),
        width_px: canon(d.width_px),
        ..*d
    }
}

/// Replays `path`; see the module doc.
pub fn replay(path: &Path, config: Option<&Path>) -> Result<ReplaySummary, String> {
    let mut summary = ReplaySummary {
        recording: path.display().to_string(),
        ..Default::default()
    };
    let (text, origin) = match config {
        Some(c) => (
            std::fs::read_to_string(c).map_err(|e| format!("cannot read {}: {e}", c.display()))?,
            "--config",
        ),
        None => match read::config_text(path)? {
            Some(t) => (t, "recording"),
            None => (String::new(), "defaults"),
        },
    };
    summary.parameters = origin.into();
    let params: VisionParams = section_from_str_or_default(&text, "vision", origin).map_err(|e| e.to_string())?;
    let tracker_cfg: TrackerConfig =
        section_from_str_or_default(&text, "tracker", origin).map_err(|e| e.to_string())?;

    // Pass 1: the recorded detections and track states (small).
    let mut recorded: BTreeMap<u64, Detection> = BTreeMap::new();
    let mut tracks: BTreeMap<u64, TrackFields> = BTreeMap::new();
    for m in Messages::open(path)? {
        let m = match m {
            Ok(m) => m,
            Err(e) => {
                summary.truncated = Some(e);
                break;
            }
        };
        if m.topic == read::IMAGE_TOPIC && summary.images.is_empty() {
            summary.images = if m.schema == "foxglove.RawImage" { "raw" } else { "jpeg" }.into();
        }
        if m.topic != read::DETECTION_TOPIC && m.topic != read::TRACK_TOPIC {
            continue;
        }
        let v: serde_json::Value = serde_json::from_slice(&m.data).map_err(|e| format!("{}: {e}", m.topic))?;
        if m.topic == read::DETECTION_TOPIC {
            let d = read::detection_from_json(&v).map_err(|e| format!("a recorded detection: {e}"))?;
            recorded.insert(d.timestamp_ns, d);
        } else if let Some(t) = track_fields(&v) {
            tracks.insert(m.log_time, t);
        }
    }

    // Pass 2: every frame through vision.
    let mut detector = PipeDetector::new(&params);
    let mut replayed: Vec<Detection> = Vec::new();
    let differ = |summary: &mut ReplaySummary, what: String| {
        if summary.first_differences.len() < 5 {
            summary.first_differences.push(what);
        }
    };
    for frame in read::frames(path)? {
        let frame = match frame {
            Ok(f) => f,
            Err(read::FrameError::Unreadable(_)) => break,
            Err(read::FrameError::Image(_)) => {
                summary.undecodable_frames += 1;
                continue;
            }
        };
        summary.frames += 1;
        let Some(live) = recorded.get(&frame.meta.timestamp_ns) else {
            summary.frames_without_detection += 1;
            continue;
        };
        let hint = live.hint.valid.then_some(&live.hint);
        let mut det = detector.detect(&frame.view(), hint);
        det.seq = live.seq;
        det.timestamp_ns = live.timestamp_ns;
        summary.detections_compared += 1;
        if comparable(&det) == comparable(live) {
            summary.detections_identical += 1;
        } else {
            differ(
                &mut summary,
                format!(
                    "detection of frame {}: live found={} angle {:.3}° offset {:.2} px, replay found={} angle {:.3}° offset {:.2} px",
                    live.seq, live.found, live.angle_deg, live.offset_px, det.found, det.angle_deg, det.offset_px
                ),
            );
        }
        replayed.push(det);
    }

    // The tracker on every detection in capture-time order: the replayed
    // one where the frame was recorded, else the recorded one (the
    // recorder dropped that frame's image, the live tracker still had it).
    summary.detections_without_image = recorded.len() as u64 - replayed.len() as u64;
    let replayed: BTreeMap<u64, Detection> = replayed.into_iter().map(|d| (d.timestamp_ns, d)).collect();
    let mut tracker = Tracker::new(tracker_cfg).map_err(|e| format!("[tracker]: {e}"))?;
    for (ts, live_det) in &recorded {
        let det = replayed.get(ts).unwrap_or(live_det);
        let state = tracker.update(det);
        let Some(live) = tracks.get(&det.timestamp_ns) else {
            continue;
        };
        summary.tracks_compared += 1;
        let now = TrackFields {
            status: state.status.name().to_string(),
            measured: state.measured,
            angle_deg: state.angle_deg,
            offset_px: state.offset_px,
            width_px: state.width_px,
        };
        if &now == live {
            summary.tracks_identical += 1;
        } else {
            differ(
                &mut summary,
                format!("track state of frame {}: live {live:?}, replay {now:?}", det.seq),
            );
        }
    }
    Ok(summary)
}

/// Runs `pipetrack replay`.
pub fn run(args: &ReplayArgs) -> Result<(), String> {
    let s = replay(&args.recording, args.config.as_deref())?;
    if args.json {
        println!("{}", serde_json::to_string(&s).map_err(|e| e.to_string())?);
    } else {
        println!(
            "recording   {} ({} images; parameters: {})",
            s.recording, s.images, s.parameters
        );
        println!(
            "frames      {} ({} without a live detection, {} undecodable)",
            s.frames, s.frames_without_detection, s.undecodable_frames
        );
        println!(
            "detections  {} of {} identical ({} more without a recorded image)",
            s.detections_identical, s.detections_compared, s.detections_without_image
        );
        println!("track       {} of {} identical", s.tracks_identical, s.tracks_compared);
        for d in &s.first_differences {
            println!("differs: {d}");
        }
        if let Some(t) = &s.truncated {
            println!("note: {t}");
        }
    }
    let same = s.detections_identical == s.detections_compared && s.tracks_identical == s.tracks_compared;
    if s.detections_compared == 0 {
        Err("nothing to compare: the recording has no frames with detections".into())
    } else if !same {
        let hint = if s.images == "jpeg" {
            " (a JPEG recording: record with --raw to replay the exact pixels)"
        } else {
            ""
        };
        Err(format!("the replay differs from the recording{hint}"))
    } else {
        Ok(())
    }
}
