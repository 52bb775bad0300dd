//! pipetrack-recorder: records what the robot saw and decided to an MCAP
//! file (`pipetrack record`), readable by Foxglove and by the `mcap`
//! libraries. Not a stage: an observer that subscribes to the topics of a
//! running system (or of `pipetrack sim`) and never publishes.
//!
//! # What is written (channel ← topic, schema)
//! | channel | from | encoding |
//! |---|---|---|
//! | `/camera/image` | `frames` | `foxglove.CompressedImage` (JPEG, quality in [`RecordOptions::jpeg_quality`]) or, with [`RecordOptions::raw_images`], `foxglove.RawImage` (the exact pixels, for replays that must reproduce a run), as JSON, data base64 |
//! | `/camera/annotations` | `detections` + `track` | `foxglove.ImageAnnotations` as JSON: the detected edges (green), the filtered axis (magenta), the image centre lines (yellow) |
//! | `/pipetrack/detection` | `detections` | `pipetrack.Detection` JSON |
//! | `/pipetrack/track` | `track` | `pipetrack.TrackState` JSON |
//! | `/pipetrack/command` | `commands` | `pipetrack.MotionCommand` JSON |
//! | `/pipetrack/legs` | `legs` | `pipetrack.LegStatus` JSON |
//! | `/pipetrack/heartbeat/<stage>` | `heartbeat/<stage>` | `pipetrack.Heartbeat` JSON |
//! | `/pipetrack/truth` | `sim_truth` (simulation only) | `pipetrack.SimTruth` JSON |
//!
//! Every schema is a JSON Schema (`jsonschema` encoding), every message JSON.
//! **Log time** is the frame's capture time (`CLOCK_MONOTONIC` ns) for
//! everything that belongs to a frame (image, annotations, detection, track
//! state, command, truth); the message's own timestamp for legs and
//! heartbeats. Publish time is when the recorder received it.
//!
//! # Never slowing the pipeline
//! The recorder is one more subscriber: a slow one only loses its own
//! samples (every topic overflows safely). A frame is copied out of shared
//! memory at once but encoded only when its detection has arrived (vision
//! is done with that frame; after 50 ms, or when the next frame comes,
//! anyway), so the encoder does not compete with vision for the CPU on the
//! same frame. JPEG (or raw-image) encoding runs in its own thread behind a
//! queue of one frame: a frame handed over while the previous one is still
//! encoding is dropped and counted
//! ([`RecordStats::frames_dropped`]); state messages are small and never
//! dropped by the recorder: the loop that takes them off the topics (their
//! queues hold 4 samples; it polls every millisecond) only stamps them and
//! hands them on, and a writer thread of its own writes the file and
//! compresses its chunks.
//!
//! # A file that survives a kill
//! Chunks (zstd) are closed at least every second ([`RecordOptions::flush_every`]),
//! so a recorder killed mid-run leaves every message up to the last flush
//! readable by a streaming reader (`mcap.stream_reader`, Foxglove); the
//! summary (index, statistics) is written when it stops cleanly, with a
//! `pipetrack.recorder` metadata record of its counters. The configuration
//! the system ran with, when given, is the attachment `config.toml`. `mcap recover
//! IN -o OUT` (the mcap CLI) rewrites such a file with a full summary.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::PathBuf;
use std::time::{Duration, Instant};

use base64::Engine as _;
use pipetrack_common::ipc::{monotonic_ns, open_node, FrameInlet, Inlet};
use pipetrack_common::stage::TopicsConfig;
use pipetrack_common::topics::{
    heartbeat_service_name, node_name, Heartbeat, LegStatus, SimTruth, StageId, COMMANDS, DETECTIONS, FRAMES,
    HEARTBEAT, LEGS, SIM_TRUTH, TRACK,
};
use pipetrack_common::{Detection, MotionCommand, PixelFormat, Stage, TrackState};
use serde_json::{json, Value};

pub mod read;
pub mod schemas;

/// How to record.
#[derive(Clone, Debug)]
pub struct RecordOptions {
    /// The MCAP file to write (replaced if it exists).
    pub out: PathBuf,
    /// Where the topics live.
    pub topics: TopicsConfig,
    /// Which topics to record (names as in `deploy/pipetrack.toml`:
    /// `frames`, `detections`, `track`, `commands`, `legs`, `heartbeat`,
    /// `sim_truth`); empty: all of them.
    pub only: Vec<String>,
    /// JPEG quality of the recorded frames, 1–100. Default 80.
    pub jpeg_quality: u8,
    /// Record frames as `foxglove.RawImage` (lossless, about 1.2 MB of
    /// JSON per 640×480 frame before compression) instead of JPEG.
    /// Default false.
    pub raw_images: bool,
    /// Close the current chunk at least this often. Default 1 s.
    pub flush_every: Duration,
    /// Stop after this long; `None`: until `stop` says so.
    pub duration: Option<Duration>,
    /// The configuration the recorded system runs with (TOML text), stored
    /// in the file as the attachment [`read::CONFIG_ATTACHMENT`] so that a
    /// replay uses the same parameters. Default none.
    pub config_text: Option<String>,
}

impl RecordOptions {
    /// Defaults for everything but the file.
    pub fn new(out: PathBuf) -> Self {
        RecordOptions {
            out,
            topics: TopicsConfig::default(),
            only: Vec::new(),
            jpeg_quality: 80,
            raw_images: false,
            flush_every: Duration::from_secs(1),
            duration: None,
            config_text: None,
        }
    }

    fn wants(&self, topic: &str) -> bool {
        self.only.is_empty() || self.only.iter().any(|t| t == topic)
    }
}

/// What a recording did.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct RecordStats {
    /// Frames received from `frames`.
    pub frames_seen: u64,
    /// Frames written as images.
    pub frames_written: u64,
    /// Frames the recorder dropped because the encoder was busy, plus those
    /// the topic's sequence numbers show it never got (it fell behind).
    pub frames_dropped: u64,
    /// Messages written, all channels.
    pub messages: u64,
}

/// The topics every recording knows, in the order their channels are created.
pub const TOPICS: [&str; 7] = [
    "frames",
    "detections",
    "track",
    "commands",
    "legs",
    "heartbeat",
    "sim_truth",
];

/// Nanoseconds as foxglove's `{sec, nsec}`.
fn stamp(ns: u64) -> Value {
    json!({"sec": ns / 1_000_000_000, "nsec": ns % 1_000_000_000})
}

/// A detection as JSON (every field of `pipetrack.Detection`).
pub fn detection_json(d: &Detection) -> Value {
    let timings: serde_json::Map<String, Value> = Stage::ALL
        .iter()
        .map(|s| (s.name().to_string(), json!(d.timings.us[*s as usize])))
        .collect();
    json!({
        "seq": d.seq, "timestamp_ns": d.timestamp_ns, "width": d.width, "height": d.height,
        "found": d.found,
        "edges": d.edges.iter().map(|e| json!([e.x1, e.y1, e.x2, e.y2])).collect::<Vec<_>>(),
        "angle_deg": d.angle_deg, "offset_px": d.offset_px, "width_px": d.width_px,
        "confidence": d.confidence, "timings_us": timings,
        "hint": {"valid": d.hint.valid, "angle_deg": d.hint.angle_deg, "offset_px": d.hint.offset_px,
                 "width_px": d.hint.width_px, "angle_tol_deg": d.hint.angle_tol_deg,
                 "offset_tol_px": d.hint.offset_tol_px},
    })
}

/// A track state as JSON.
pub fn track_json(t: &TrackState) -> Value {
    json!({
        "seq": t.seq, "timestamp_ns": t.timestamp_ns, "status": t.status.name(), "measured": t.measured,
        "frames_since_measurement": t.frames_since_measurement,
        "seconds_since_measurement": t.seconds_since_measurement, "rejected_total": t.rejected_total,
        "angle_deg": t.angle_deg, "offset_px": t.offset_px, "width_px": t.width_px,
        "angle_rate_dps": t.angle_rate_dps, "offset_rate_pxps": t.offset_rate_pxps,
        "width_rate_pxps": t.width_rate_pxps, "covariance_diag": t.covariance_diag.to_vec(),
        "innovation": t.innovation.to_vec(), "mahalanobis_d2": t.mahalanobis_d2,
        "hint": {"valid": t.hint.valid, "angle_deg": t.hint.angle_deg, "offset_px": t.hint.offset_px,
                 "width_px": t.hint.width_px, "angle_tol_deg": t.hint.angle_tol_deg},
    })
}

/// A motion command as JSON.
pub fn command_json(c: &MotionCommand) -> Value {
    json!({
        "seq": c.seq, "timestamp_ns": c.timestamp_ns, "mode": c.mode.name(), "saturated": c.saturated,
        "wrench_scale": c.wrench_scale, "heading_error_rad": c.heading_error_rad,
        "cross_track_m": c.cross_track_m,
        "demand": {"surge_mps": c.demand.surge_mps, "sway_mps": c.demand.sway_mps,
                   "yaw_rate_rps": c.demand.yaw_rate_rps},
        "legs": c.legs.iter().map(|l| json!({"hip_yaw_rad": l.hip_yaw_rad,
            "nozzle_pitch_rad": l.nozzle_pitch_rad, "thrust_n": l.thrust_n})).collect::<Vec<_>>(),
    })
}

/// The motion stage's leg status as JSON.
pub fn legs_json(l: &LegStatus) -> Value {
    json!({
        "timestamp_ns": l.timestamp_ns, "link_up": l.link_up, "safe": l.safe,
        "safe_reason": l.reason().map(|r| r.name()).unwrap_or("unknown"),
        "leak": l.leak, "faults": l.faults, "joints_rad": l.joints_rad.iter().map(|j| j.to_vec()).collect::<Vec<_>>(),
        "battery_v": l.battery_v, "crc_errors": l.crc_errors, "bad_frames": l.bad_frames,
        "status_replies": l.status_replies, "commands_sent": l.commands_sent,
        "last_command_seq": l.last_command_seq, "last_command_capture_ns": l.last_command_capture_ns,
        "last_command_write_ns": l.last_command_write_ns,
    })
}

/// A heartbeat as JSON.
pub fn heartbeat_json(h: &Heartbeat) -> Value {
    json!({
        "stage": StageId::from_code(h.stage).map(StageId::name).unwrap_or("unknown"),
        "state": h.stage_state().map(|s| s.name()).unwrap_or("unknown"),
        "pid": h.pid, "seq": h.seq, "timestamp_ns": h.timestamp_ns, "started_ns": h.started_ns,
        "received": h.received, "published": h.published, "skipped": h.skipped.to_vec(),
        "reconnects": h.reconnects, "rate_hz": h.rate_hz, "last_seq": h.last_seq,
    })
}

/// The simulator's truth as JSON.
pub fn truth_json(t: &SimTruth) -> Value {
    json!({
        "seq": t.seq, "timestamp_ns": t.timestamp_ns, "sim_time_s": t.sim_time_s,
        "robot_x_m": t.robot_x_m, "robot_y_m": t.robot_y_m, "robot_heading_deg": t.robot_heading_deg,
        "cross_track_m": t.cross_track_m, "ideal_heading_deg": t.ideal_heading_deg,
        "angle_deg": t.angle_deg, "offset_px": t.offset_px, "visible": t.visible,
    })
}

/// The annotations of one frame: the detection's edges (if found), the
/// tracked axis (if the track has an estimate) across the whole image, and
/// the image centre lines.
pub fn annotations_json(det: &Detection, track: Option<&TrackState>) -> Value {
    let (w, h) = (det.width as f64, det.height as f64);
    let colour = |r: f64, g: f64, b: f64| json!({"r": r, "g": g, "b": b, "a": 1.0});
    let lines = |pts: Vec<[f64; 2]>, c: Value, thickness: f64| {
        json!({
            "timestamp": stamp(det.timestamp_ns), "type": 4,
            "points": pts.iter().map(|p| json!({"x": p[0], "y": p[1]})).collect::<Vec<_>>(),
            "outline_color": c, "outline_colors": [], "fill_color": {"r": 0, "g": 0, "b": 0, "a": 0},
            "thickness": thickness,
        })
    };
    let mut points = vec![lines(
        vec![[w / 2.0, 0.0], [w / 2.0, h], [0.0, h / 2.0], [w, h / 2.0]],
        colour(1.0, 0.9, 0.0),
        1.0,
    )];
    if det.found {
        let e = &det.edges;
        points.push(lines(
            vec![
                [e[0].x1 as f64, e[0].y1 as f64],
                [e[0].x2 as f64, e[0].y2 as f64],
                [e[1].x1 as f64, e[1].y1 as f64],
                [e[1].x2 as f64, e[1].y2 as f64],
            ],
            colour(0.1, 0.9, 0.2),
            2.0,
        ));
    }
    if let Some(t) = track.filter(|t| t.status.has_estimate()) {
        let axis = pipetrack_common::geometry::Axis {
            angle_deg: t.angle_deg as f64,
            offset_px: t.offset_px as f64,
        };
        if let (Some(x0), Some(x1)) = (
            axis.x_at_row(0.0, det.width as usize, det.height as usize),
            axis.x_at_row(h - 1.0, det.width as usize, det.height as usize),
        ) {
            points.push(lines(vec![[x0, 0.0], [x1, h - 1.0]], colour(1.0, 0.2, 0.9), 2.0));
        }
    }
    json!({"circles": [], "points": points, "texts": []})
}

type Mcap = mcap::Writer<BufWriter<File>>;

struct Channels {
    image: u16,
    annotations: u16,
    detection: u16,
    track: u16,
    command: u16,
    legs: u16,
    heartbeat: [u16; 4],
    truth: u16,
}

fn channels(w: &mut Mcap, raw_images: bool) -> Result<Channels, String> {
    let e = |e: mcap::McapError| e.to_string();
    let mut channel = |schema: &str, body: &str, topic: &str| -> Result<u16, String> {
        let id = w.add_schema(schema, "jsonschema", body.as_bytes()).map_err(e)?;
        w.add_channel(id, topic, "json", &BTreeMap::new()).map_err(e)
    };
    let image = if raw_images {
        channel("foxglove.RawImage", schemas::RAW_IMAGE, "/camera/image")?
    } else {
        channel("foxglove.CompressedImage", schemas::COMPRESSED_IMAGE, "/camera/image")?
    };
    let annotations = channel(
        "foxglove.ImageAnnotations",
        schemas::IMAGE_ANNOTATIONS,
        "/camera/annotations",
    )?;
    let detection = channel("pipetrack.Detection", schemas::DETECTION, "/pipetrack/detection")?;
    let track = channel("pipetrack.TrackState", schemas::TRACK_STATE, "/pipetrack/track")?;
    let command = channel("pipetrack.MotionCommand", schemas::MOTION_COMMAND, "/pipetrack/command")?;
    let legs = channel("pipetrack.LegStatus", schemas::LEG_STATUS, "/pipetrack/legs")?;
    let mut heartbeat = [0u16; 4];
    for (slot, stage) in heartbeat.iter_mut().zip(StageId::ALL) {
        *slot = channel(
            "pipetrack.Heartbeat",
            schemas::HEARTBEAT,
            &format!("/pipetrack/heartbeat/{}", stage.name()),
        )?;
    }
    let truth = channel("pipetrack.SimTruth", schemas::SIM_TRUTH, "/pipetrack/truth")?;
    Ok(Channels {
        image,
        annotations,
        detection,
        track,
        command,
        legs,
        heartbeat,
        truth,
    })
}

/// A message for the writer thread.
type Job = (mcap::records::MessageHeader, Vec<u8>);

/// The writer thread: owns the file, writes what it is sent in order,
/// closes a chunk at least every `flush_every` (zstd compression runs here,
/// never in the loop that takes messages off the topics). Returns the file
/// (for its summary) and the messages written, or the first write error.
fn spawn_writer(
    mut w: Mcap,
    jobs: crossbeam::channel::Receiver<Job>,
    flush_every: Duration,
) -> std::thread::JoinHandle<Result<(Mcap, u64), String>> {
    std::thread::Builder::new()
        .name("mcap-writer".into())
        .spawn(move || {
            let mut written = 0u64;
            let mut last_flush = Instant::now();
            loop {
                match jobs.recv_timeout(flush_every / 4) {
                    Ok((header, data)) => {
                        w.write_to_known_channel(&header, &data)
                            .map_err(|e| format!("cannot write a message: {e}"))?;
                        written += 1;
                    }
                    Err(crossbeam::channel::RecvTimeoutError::Timeout) => {}
                    Err(crossbeam::channel::RecvTimeoutError::Disconnected) => return Ok((w, written)),
                }
                if last_flush.elapsed() >= flush_every {
                    w.flush().map_err(|e| format!("cannot write a chunk: {e}"))?;
                    last_flush = Instant::now();
                }
            }
        })
        .expect("cannot start the MCAP writer thread")
}

/// The recording loop's side of the file: numbers each channel's messages,
/// stamps their receive time and hands them to the writer thread.
struct Out {
    tx: crossbeam::channel::Sender<Job>,
    seqs: BTreeMap<u16, u32>,
    stats: RecordStats,
    image: u16,
}

impl Out {
    /// Writes `v` on `channel` at `log_time`.
    fn put(&mut self, channel: u16, log_time: u64, v: &Value) {
        self.put_bytes(channel, log_time, v.to_string().into_bytes());
    }

    /// Writes the message `data` on `channel` at `log_time` (publish time:
    /// now, when the recorder received it). A writer that has stopped (its
    /// error is reported at the end) takes nothing more.
    fn put_bytes(&mut self, channel: u16, log_time: u64, data: Vec<u8>) {
        let seq = self.seqs.entry(channel).or_insert(0);
        *seq += 1;
        let header = mcap::records::MessageHeader {
            channel_id: channel,
            sequence: *seq,
            log_time,
            publish_time: monotonic_ns(),
        };
        let _ = self.tx.send((header, data));
    }

    /// Writes an encoded frame (the image message's JSON).
    fn image(&mut self, (seq, ts, r): (u64, u64, Result<Vec<u8>, String>)) {
        match r {
            Ok(json) => {
                self.put_bytes(self.image, ts, json);
                self.stats.frames_written += 1;
            }
            Err(err) => {
                tracing::warn!("frame {seq}: cannot encode: {err}");
                self.stats.frames_dropped += 1;
            }
        }
    }
}

/// One frame for the encoder thread: pixels copied out of shared memory.
pub(crate) struct RawFrame {
    pub(crate) seq: u64,
    pub(crate) timestamp_ns: u64,
    pub(crate) width: u32,
    pub(crate) height: u32,
    pub(crate) format: PixelFormat,
    pub(crate) pixels: Vec<u8>,
}

/// Encodes frames in a thread (JPEG in a `foxglove.CompressedImage`, or a
/// `foxglove.RawImage`, as the message's JSON); `send` hands it one if it is
/// idle.
struct Encoder {
    tx: Option<crossbeam::channel::Sender<RawFrame>>,
    rx: crossbeam::channel::Receiver<(u64, u64, Result<Vec<u8>, String>)>,
    thread: Option<std::thread::JoinHandle<()>>,
}

/// The `foxglove.CompressedImage` (JPEG at `quality`) or, with `raw`, the
/// `foxglove.RawImage` message of `f`, as JSON bytes.
pub(crate) fn image_message(f: &RawFrame, quality: u8, raw: bool) -> Result<Vec<u8>, String> {
    let b64 = |data: &[u8]| base64::engine::general_purpose::STANDARD.encode(data);
    let v = if raw {
        let encoding = match f.format {
            PixelFormat::Rgb8 => "rgb8",
            PixelFormat::Bgr8 => "bgr8",
            PixelFormat::Gray8 => "mono8",
        };
        json!({
            "timestamp": stamp(f.timestamp_ns), "frame_id": "camera",
            "width": f.width, "height": f.height, "encoding": encoding,
            "step": f.width as usize * f.format.bytes_per_pixel(), "data": b64(&f.pixels),
        })
    } else {
        let colour = match f.format {
            PixelFormat::Gray8 => image::ExtendedColorType::L8,
            _ => image::ExtendedColorType::Rgb8,
        };
        // JPEG knows RGB, not BGR.
        let swapped: Vec<u8>;
        let pixels = if f.format == PixelFormat::Bgr8 {
            swapped = f.pixels.chunks_exact(3).flat_map(|p| [p[2], p[1], p[0]]).collect();
            &swapped
        } else {
            &f.pixels
        };
        let mut jpeg = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, quality)
            .encode(pixels, f.width, f.height, colour)
            .map_err(|e| e.to_string())?;
        json!({"timestamp": stamp(f.timestamp_ns), "frame_id": "camera", "format": "jpeg", "data": b64(&jpeg)})
    };
    Ok(v.to_string().into_bytes())
}

impl Encoder {
    fn new(quality: u8, raw: bool) -> Encoder {
        let (tx, in_rx) = crossbeam::channel::bounded::<RawFrame>(1);
        let (out_tx, rx) = crossbeam::channel::unbounded();
        let thread = std::thread::Builder::new()
            .name("image-encoder".into())
            .spawn(move || {
                while let Ok(f) = in_rx.recv() {
                    let r = image_message(&f, quality, raw);
                    if out_tx.send((f.seq, f.timestamp_ns, r)).is_err() {
                        break;
                    }
                }
            })
            .expect("cannot start the image encoder thread");
        Encoder {
            tx: Some(tx),
            rx,
            thread: Some(thread),
        }
    }

    /// Hands `f` to the encoder; `false` (dropped) when it is busy.
    fn send(&self, f: RawFrame) -> bool {
        self.tx.as_ref().is_some_and(|tx| tx.try_send(f).is_ok())
    }

    /// Waits for the frames handed over to be encoded, then stops the thread.
    fn finish(&mut self) {
        self.tx = None;
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

/// Writes `frames` as a recording holding only `/camera/image` (raw or
/// JPEG at quality 90), each at its `meta.timestamp_ns`: for tests, and
/// for making a replayable file out of frames from elsewhere.
///
/// Errors: the file cannot be written, a frame cannot be encoded.
pub fn write_frames(path: &std::path::Path, frames: &[pipetrack_common::FrameBuf], raw: bool) -> Result<(), String> {
    let e = |e: mcap::McapError| format!("{}: {e}", path.display());
    let file = File::create(path).map_err(|err| format!("cannot create {}: {err}", path.display()))?;
    let mut w: Mcap = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .library("pipetrack-recorder")
        .create(BufWriter::new(file))
        .map_err(e)?;
    let ch = channels(&mut w, raw)?;
    for (k, f) in frames.iter().enumerate() {
        let meta = f.meta;
        let row = meta.row_bytes();
        let pixels: Vec<u8> = (0..meta.height as usize)
            .flat_map(|y| &f.data[y * meta.stride as usize..][..row])
            .copied()
            .collect();
        let raw_frame = RawFrame {
            seq: meta.seq,
            timestamp_ns: meta.timestamp_ns,
            width: meta.width,
            height: meta.height,
            format: meta.format,
            pixels,
        };
        let header = mcap::records::MessageHeader {
            channel_id: ch.image,
            sequence: k as u32,
            log_time: meta.timestamp_ns,
            publish_time: meta.timestamp_ns,
        };
        w.write_to_known_channel(&header, &image_message(&raw_frame, 90, raw)?)
            .map_err(e)?;
    }
    w.finish().map_err(e)?;
    Ok(())
}

/// How long a frame waits for its detection before it is encoded anyway.
const PENDING_MAX: Duration = Duration::from_millis(50);

/// Gives `f` to the encoder, or counts it dropped when the encoder is busy.
fn hand_over(encoder: &Encoder, f: RawFrame, stats: &mut RecordStats) {
    if !encoder.send(f) {
        stats.frames_dropped += 1;
    }
}

/// Records until `stop()` returns true, the duration has passed or a
/// termination signal arrives; calls `ready()` once every subscription
/// exists (anything published from then on is recorded).
///
/// Errors: the file cannot be created or written, a topic cannot be
/// subscribed to.
pub fn record(opts: &RecordOptions, ready: &mut dyn FnMut(), stop: &dyn Fn() -> bool) -> Result<RecordStats, String> {
    let file = File::create(&opts.out).map_err(|e| format!("cannot create {}: {e}", opts.out.display()))?;
    let e = |e: mcap::McapError| e.to_string();
    let mut w: Mcap = mcap::WriteOptions::new()
        .compression(Some(mcap::Compression::Zstd))
        .chunk_size(Some(4 << 20))
        .profile("")
        .library("pipetrack-recorder")
        .create(BufWriter::new(file))
        .map_err(e)?;
    let ch = channels(&mut w, opts.raw_images)?;
    if let Some(text) = &opts.config_text {
        let now = monotonic_ns();
        w.attach(&mcap::Attachment {
            log_time: now,
            create_time: now,
            name: read::CONFIG_ATTACHMENT.into(),
            media_type: "application/toml".into(),
            data: std::borrow::Cow::Borrowed(text.as_bytes()),
        })
        .map_err(e)?;
    }

    let iox = opts.topics.iceoryx2().map_err(|e| e.to_string())?;
    let own = format!("recorder-{}", std::process::id());
    let (node, _) = open_node(&node_name(&opts.topics.prefix, &own), iox.as_ref()).map_err(|e| e.to_string())?;
    let ie = |e: pipetrack_common::ipc::IpcError| e.to_string();
    let t = &opts.topics;
    let frames = if opts.wants("frames") {
        Some(FrameInlet::create(&node, &t.service(&FRAMES), &FRAMES).map_err(ie)?)
    } else {
        None
    };
    let want = |name: &str| opts.wants(name);
    let dets = want("detections")
        .then(|| Inlet::<Detection>::create(&node, &t.service(&DETECTIONS), &DETECTIONS))
        .transpose()
        .map_err(ie)?;
    let tracks = want("track")
        .then(|| Inlet::<TrackState>::create(&node, &t.service(&TRACK), &TRACK))
        .transpose()
        .map_err(ie)?;
    let cmds = want("commands")
        .then(|| Inlet::<MotionCommand>::create(&node, &t.service(&COMMANDS), &COMMANDS))
        .transpose()
        .map_err(ie)?;
    let legs = want("legs")
        .then(|| Inlet::<LegStatus>::create(&node, &t.service(&LEGS), &LEGS))
        .transpose()
        .map_err(ie)?;
    let truth = want("sim_truth")
        .then(|| Inlet::<SimTruth>::create(&node, &t.service(&SIM_TRUTH), &SIM_TRUTH))
        .transpose()
        .map_err(ie)?;
    let mut beats = Vec::new();
    if want("heartbeat") {
        for (k, stage) in StageId::ALL.iter().enumerate() {
            let inlet = Inlet::<Heartbeat>::create(&node, &heartbeat_service_name(&t.prefix, *stage), &HEARTBEAT)
                .map_err(ie)?;
            beats.push((ch.heartbeat[k], inlet));
        }
    }
    ready();

    let (tx, jobs) = crossbeam::channel::unbounded();
    let writer = spawn_writer(w, jobs, opts.flush_every);
    let mut out = Out {
        tx,
        seqs: BTreeMap::new(),
        stats: RecordStats::default(),
        image: ch.image,
    };
    let mut encoder = Encoder::new(opts.jpeg_quality.clamp(1, 100), opts.raw_images);
    let mut last_frame_seq: Option<u64> = None;
    // The newest frame, waiting for vision to finish with it.
    let mut pending: Option<(RawFrame, Instant)> = None;
    let mut last_track: Option<TrackState> = None;
    let started = Instant::now();
    let mut stopping = false;
    while !stopping {
        // One more pass after the stop request takes what is still queued.
        stopping =
            stop() || node.wait(Duration::ZERO).is_err() || opts.duration.is_some_and(|d| started.elapsed() >= d);
        if stopping {
            // Messages published just before the request are in flight.
            std::thread::sleep(Duration::from_millis(20));
        }
        let mut idle = true;
        if let Some(f) = &frames {
            f.drain_events();
            if let Ok(Some(sample)) = f.receive() {
                idle = false;
                let h = *sample.user_header();
                out.stats.frames_seen += 1;
                if let Some(last) = last_frame_seq {
                    out.stats.frames_dropped += h.seq.saturating_sub(last + 1);
                }
                last_frame_seq = Some(h.seq);
                if let Ok(meta) = h.meta(sample.payload().len()) {
                    let row = meta.row_bytes();
                    let mut pixels = Vec::with_capacity(row * meta.height as usize);
                    for y in 0..meta.height as usize {
                        let s = y * meta.stride as usize;
                        pixels.extend_from_slice(&sample.payload()[s..s + row]);
                    }
                    let raw = RawFrame {
                        seq: h.seq,
                        timestamp_ns: h.timestamp_ns,
                        width: meta.width,
                        height: meta.height,
                        format: meta.format,
                        pixels,
                    };
                    // The previous frame's detection never came (vision
                    // skipped it or is down): encode it now.
                    if let Some((old, _)) = pending.replace((raw, Instant::now())) {
                        hand_over(&encoder, old, &mut out.stats);
                    }
                }
            }
        }
        while let Ok(done) = encoder.rx.try_recv() {
            out.image(done);
        }
        if let Some(i) = &tracks {
            while let Ok(Some(s)) = i.receive() {
                idle = false;
                out.put(ch.track, s.timestamp_ns, &track_json(&s));
                last_track = Some(s);
            }
        }
        if let Some(i) = &dets {
            while let Ok(Some(d)) = i.receive() {
                idle = false;
                out.put(ch.detection, d.timestamp_ns, &detection_json(&d));
                let track = last_track.filter(|t| t.timestamp_ns <= d.timestamp_ns);
                out.put(ch.annotations, d.timestamp_ns, &annotations_json(&d, track.as_ref()));
                if pending.as_ref().is_some_and(|(f, _)| f.timestamp_ns <= d.timestamp_ns) {
                    let (f, _) = pending.take().expect("checked");
                    hand_over(&encoder, f, &mut out.stats);
                }
            }
        }
        if pending
            .as_ref()
            .is_some_and(|(_, at)| at.elapsed() >= PENDING_MAX || stopping)
        {
            let (f, _) = pending.take().expect("checked");
            hand_over(&encoder, f, &mut out.stats);
        }
        if let Some(i) = &cmds {
            while let Ok(Some(c)) = i.receive() {
                idle = false;
                out.put(ch.command, c.timestamp_ns, &command_json(&c));
            }
        }
        if let Some(i) = &legs {
            while let Ok(Some(l)) = i.receive() {
                idle = false;
                out.put(ch.legs, l.timestamp_ns, &legs_json(&l));
            }
        }
        if let Some(i) = &truth {
            while let Ok(Some(s)) = i.receive() {
                idle = false;
                out.put(ch.truth, s.timestamp_ns, &truth_json(&s));
            }
        }
        for (channel, i) in &beats {
            while let Ok(Some(h)) = i.receive() {
                out.put(*channel, h.timestamp_ns, &heartbeat_json(&h));
            }
        }
        if writer.is_finished() {
            // It stopped on an error: report it below.
            break;
        }
        if idle && !stopping {
            if let Some(f) = &frames {
                f.wait(Duration::from_millis(1));
            } else {
                std::thread::sleep(Duration::from_millis(1));
            }
        }
    }
    encoder.finish();
    while let Ok(done) = encoder.rx.try_recv() {
        out.image(done);
    }
    let Out { tx, mut stats, .. } = out;
    drop(tx);
    let (mut w, written) = writer
        .join()
        .map_err(|_| "the MCAP writer thread panicked".to_string())??;
    stats.messages = written;
    let meta = mcap::records::Metadata {
        name: "pipetrack.recorder".into(),
        metadata: BTreeMap::from([
            ("frames_seen".to_string(), stats.frames_seen.to_string()),
            ("frames_written".to_string(), stats.frames_written.to_string()),
            ("frames_dropped".to_string(), stats.frames_dropped.to_string()),
            ("prefix".to_string(), opts.topics.prefix.clone()),
        ]),
    };
    w.write_metadata(&meta).map_err(e)?;
    w.finish().map_err(e)?;
    Ok(stats)
}
