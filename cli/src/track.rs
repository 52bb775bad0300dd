//! `pipetrack track`: detector and tracker in one process over image files
//! taken as consecutive frames, or over recorded frames (see
//! [`crate::inputs`]).
//!
//! Frame i of the list (0-based, counting inputs that fail to load) has
//! sequence number i and timestamp `round(i / fps × 10⁹)` ns, so a file that
//! cannot be read is a dropped frame: the tracker predicts across the gap at
//! the next good one. A recorded frame keeps its recorded capture time and
//! its index in its recording. Each frame is detected with the search hint of the
//! tracker's previous state, then fed to the tracker.

use std::io::Write;
use std::path::PathBuf;
use std::time::Instant;

use pipetrack_common::config::{load_section, ConfigError};
use pipetrack_common::TrackState;
use pipetrack_tracker::{Tracker, TrackerConfig};
use pipetrack_vision::{Method, PipeDetector};
use serde::Serialize;

use crate::detect::{overlay_path, progress_bar};
use crate::overlay;

/// Options of `pipetrack track`.
#[derive(clap::Args)]
pub struct TrackArgs {
    /// Print one JSON object per frame (the contract in docs/CONVENTIONS.md).
    #[arg(long)]
    json: bool,
    /// Frame rate of the image sequence; frame i is at i/fps seconds. Also the
    /// tracker's nominal frame interval (1/fps).
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// Detector: robust (default) or paper (the source study's chain; it ignores the tracker's hint).
    #[arg(long)]
    method: Option<Method>,
    /// Write each frame with the raw detection and the filtered axis (cyan; dashed while coasting) into this folder.
    #[arg(long, value_name = "DIR")]
    overlay: Option<PathBuf>,
    /// Config file (TOML): its [vision] section sets the detector, its [tracker] section the tracker.
    #[arg(long, value_name = "FILE")]
    config: Option<PathBuf>,
    /// Image files, in frame order (PNG or JPEG; colour or grayscale), or
    /// recordings (FILE.mcap from `pipetrack record`: their frames in order).
    #[arg(required = true, value_name = "IMAGE")]
    images: Vec<PathBuf>,
}

/// One line of `--json` output, in the contract's field order
/// (`docs/CONVENTIONS.md`).
#[derive(Serialize, Debug, PartialEq)]
pub struct TrackLine<'a> {
    pub file: &'a str,
    pub status: &'static str,
    pub angle_deg: Option<f64>,
    pub offset_px: Option<f64>,
    pub width_px: Option<f64>,
    pub measured: bool,
    pub ms: f64,
}

/// `v` rounded half away from zero to `digits` decimals; `None` when not finite.
fn rounded(v: f32, digits: i32) -> Option<f64> {
    let p = 10f64.powi(digits);
    v.is_finite().then(|| (v as f64 * p).round() / p)
}

/// The contract's view of a track state.
///
/// Rules: `status` is [`TrackStatus::json_name`](pipetrack_common::TrackStatus::json_name)
/// (Acquiring is reported as `lost`). Angle, offset and width are the
/// filtered estimate rounded to 3, 2 and 2 decimals, and `null` when the
/// reported status is `lost` (or a value is not finite). `measured` is the
/// state's flag (a tentative track's seeding detections count as measured
/// even while the status reads `lost`). `ms` is rounded to 4 decimals.
pub fn track_line<'a>(file: &'a str, state: &TrackState, ms: f64) -> TrackLine<'a> {
    let est = state.status.has_estimate();
    let value = |v: f32, digits: i32| if est { rounded(v, digits) } else { None };
    TrackLine {
        file,
        status: state.status.json_name(),
        angle_deg: value(state.angle_deg, 3),
        offset_px: value(state.offset_px, 2),
        width_px: value(state.width_px, 2),
        measured: state.measured,
        ms: (ms * 10000.0).round() / 10000.0,
    }
}

/// The `[tracker]` section of `config` (all defaults when there is no file or
/// no such section), with `nominal_frame_interval_s` set to 1/`fps`, validated.
///
/// Errors: unreadable file, invalid TOML, a section that does not fit
/// [`TrackerConfig`], or a value [`TrackerConfig::validate`] refuses.
pub fn tracker_config(config: Option<&PathBuf>, fps: f64) -> Result<TrackerConfig, String> {
    let mut cfg = match config {
        None => TrackerConfig::default(),
        Some(path) => match load_section::<TrackerConfig>(path, "tracker") {
            Ok(c) => c,
            Err(ConfigError::MissingSection { .. }) => TrackerConfig::default(),
            Err(e) => return Err(e.to_string()),
        },
    };
    cfg.nominal_frame_interval_s = 1.0 / fps;
    cfg.validate().map_err(|e| e.to_string())?;
    Ok(cfg)
}

/// Runs `pipetrack track`; returns how many files (or overlay writes) failed.
///
/// Errors (before any frame is processed): `--fps` not finite and > 0, or an
/// invalid config; afterwards only a failure to write to stdout.
pub fn run(args: &TrackArgs) -> Result<usize, String> {
    if !(args.fps.is_finite() && args.fps > 0.0) {
        return Err(format!("--fps must be a positive number, got {}", args.fps));
    }
    let params = crate::vision_params(args.config.as_ref(), args.method)?;
    let cfg = tracker_config(args.config.as_ref(), args.fps)?;
    let mut tracker = Tracker::new(cfg).map_err(|e| e.to_string())?;
    let mut detector = PipeDetector::new(&params);
    if let Some(dir) = &args.overlay {
        std::fs::create_dir_all(dir).map_err(|e| format!("cannot create overlay folder {}: {e}", dir.display()))?;
    }
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let progress = progress_bar(args.images.len());
    let mut failed = 0;
    if !args.json {
        writeln!(
            out,
            "{:<40} {:>8} {:>4} {:>8} {:>8} {:>7}   {:>8} {:>8} {:>7}",
            "file", "status", "meas", "angle°", "offset", "width", "raw ang", "raw off", "ms"
        )
        .map_err(io_err)?;
    }
    for (i, input) in crate::inputs::inputs(&args.images).enumerate() {
        let name = input.name;
        progress.set_message(name.clone());
        if input.ends_path {
            progress.inc(1);
        }
        let mut frame = match input.frame {
            Ok(f) => f,
            Err(e) => {
                failed += 1;
                tracing::warn!(file = %name, error = %e, "skipped");
                if args.json {
                    let line = serde_json::to_string(&crate::detect::ErrorLine { file: &name, error: &e })
                        .map_err(|e| e.to_string())?;
                    writeln!(out, "{line}").map_err(io_err)?;
                } else {
                    writeln!(out, "{name:<40} error: {e}").map_err(io_err)?;
                }
                continue;
            }
        };
        if !input.recorded {
            frame.meta.seq = i as u64;
            frame.meta.timestamp_ns = (i as f64 / args.fps * 1e9).round() as u64;
        }
        let hint = tracker.state().hint;
        let clock = Instant::now();
        let det = detector.detect(&frame.view(), Some(&hint));
        let state = tracker.update(&det);
        let ms = clock.elapsed().as_secs_f64() * 1000.0;
        let line = track_line(&name, &state, ms);
        if args.json {
            let text = serde_json::to_string(&line).map_err(|e| e.to_string())?;
            writeln!(out, "{text}").map_err(io_err)?;
        } else {
            let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1}"));
            let raw = |v: f32| if det.found { format!("{v:.1}") } else { "-".to_string() };
            writeln!(
                out,
                "{:<40} {:>8} {:>4} {:>8} {:>8} {:>7}   {:>8} {:>8} {:>7.3}",
                name,
                line.status,
                if state.measured { "yes" } else { "no" },
                f(line.angle_deg),
                f(line.offset_px),
                f(line.width_px),
                raw(det.angle_deg),
                raw(det.offset_px),
                ms
            )
            .map_err(io_err)?;
        }
        if let Some(dir) = &args.overlay {
            let mut img = overlay::draw_detection(&frame, &det);
            overlay::draw_track(&mut img, &state);
            let target = overlay_path(dir, &input.stem);
            if let Err(e) = img.save(&target) {
                failed += 1;
                tracing::warn!(file = %target.display(), error = %e, "cannot write overlay");
            }
        }
    }
    progress.finish_and_clear();
    Ok(failed)
}

fn io_err(e: std::io::Error) -> String {
    format!("cannot write output: {e}")
}

#[cfg(test)]
mod tests {
    use super::*;
    use pipetrack_common::TrackStatus;

    #[test]
    fn lines_report_the_estimate_only_when_trusted() {
        let mut s = TrackState {
            status: TrackStatus::Tracking,
            measured: true,
            angle_deg: 1.23456,
            offset_px: -92.004,
            width_px: 84.9,
            ..Default::default()
        };
        let l = track_line("a.png", &s, 0.123456);
        assert_eq!(l.status, "tracking");
        assert_eq!(l.angle_deg, Some(1.235));
        assert_eq!(l.offset_px, Some(-92.0));
        assert_eq!(l.ms, 0.1235);
        s.status = TrackStatus::Acquiring;
        let l = track_line("a.png", &s, 0.0);
        assert_eq!((l.status, l.angle_deg, l.measured), ("lost", None, true));
        s.status = TrackStatus::Coasting;
        s.measured = false;
        let l = track_line("a.png", &s, 0.0);
        assert_eq!((l.status, l.width_px, l.measured), ("coasting", Some(84.9), false));
        let text = serde_json::to_string(&l).unwrap();
        assert!(
            text.starts_with(r#"{"file":"a.png","status":"coasting","angle_deg":1.235,"#),
            "{text}"
        );
    }

    #[test]
    fn tracker_section_is_optional_and_fps_sets_the_interval() {
        let c = tracker_config(None, 10.0).unwrap();
        assert!((c.nominal_frame_interval_s - 0.1).abs() < 1e-12);
        let dir = std::env::temp_dir().join(format!("pipetrack-track-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("c.toml");
        std::fs::write(&path, "[vision]\n").unwrap();
        assert_eq!(
            tracker_config(Some(&path), 30.0).unwrap().gate_chi2,
            TrackerConfig::default().gate_chi2
        );
        std::fs::write(&path, "[tracker]\ngate_chi2 = 7.5\n").unwrap();
        assert_eq!(tracker_config(Some(&path), 30.0).unwrap().gate_chi2, 7.5);
        std::fs::write(&path, "[tracker]\ngate = 7.5\n").unwrap();
        assert!(tracker_config(Some(&path), 30.0).unwrap_err().contains("gate"));
        std::fs::write(&path, "[tracker]\nacquire_frames = 0\n").unwrap();
        assert!(tracker_config(Some(&path), 30.0)
            .unwrap_err()
            .contains("acquire_frames"));
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
