//! `pipetrack detect`: the detector on image files and recordings (see
//! [`crate::inputs`]).

use std::io::{IsTerminal, Write};
use std::path::{Path, PathBuf};

use pipetrack_common::Detection;
use pipetrack_vision::{PipeDetector, VisionParams};
use serde::Serialize;

use crate::overlay;

/// One line of `--json` output, in the contract's field order
/// (`docs/CONVENTIONS.md`).
#[derive(Serialize)]
pub struct DetectLine<'a> {
    pub file: &'a str,
    pub pipe_found: bool,
    pub angle_deg: Option<f64>,
    pub offset_px: Option<f64>,
    pub width_px: Option<f64>,
    pub confidence: f64,
    pub edges: Vec<[f64; 4]>,
    pub ms: f64,
}

/// The `--json` line of a file that could not be read, in the contract's
/// field order.
#[derive(Serialize)]
pub struct ErrorLine<'a> {
    pub file: &'a str,
    pub error: &'a str,
}

/// The contract's view of a detection.
pub fn detect_line<'a>(file: &'a str, det: &Detection, ms: f64) -> DetectLine<'a> {
    let num = |v: f32, digits: i32| {
        let p = 10f64.powi(digits);
        (v.is_finite()).then(|| (v as f64 * p).round() / p)
    };
    let found = det.found;
    DetectLine {
        file,
        pipe_found: found,
        angle_deg: if found { num(det.angle_deg, 3) } else { None },
        offset_px: if found { num(det.offset_px, 2) } else { None },
        width_px: if found { num(det.width_px, 2) } else { None },
        confidence: ((det.confidence as f64) * 1000.0).round() / 1000.0,
        edges: if found {
            det.edges
                .iter()
                .map(|e| e.to_array().map(|v| (v * 10.0).round() / 10.0))
                .collect()
        } else {
            Vec::new()
        },
        ms: (ms * 10000.0).round() / 10000.0,
    }
}

/// Options of `pipetrack detect`.
pub struct DetectArgs {
    pub json: bool,
    pub overlay: Option<PathBuf>,
    pub files: Vec<PathBuf>,
    pub params: VisionParams,
}

/// Runs the detector on every file in order; returns how many failed.
pub fn run(args: &DetectArgs) -> Result<usize, String> {
    if let Some(dir) = &args.overlay {
        std::fs::create_dir_all(dir).map_err(|e| format!("cannot create overlay folder {}: {e}", dir.display()))?;
    }
    let mut detector = PipeDetector::new(&args.params);
    let stdout = std::io::stdout();
    let mut out = stdout.lock();
    let progress = progress_bar(args.files.len());
    let mut failed = 0;
    if !args.json {
        writeln!(
            out,
            "{:<40} {:>5} {:>8} {:>8} {:>7} {:>5} {:>7}",
            "file", "found", "angle°", "offset", "width", "conf", "ms"
        )
        .map_err(io_err)?;
    }
    for input in crate::inputs::inputs(&args.files) {
        let name = input.name;
        progress.set_message(name.clone());
        match input.frame {
            Err(e) => {
                failed += 1;
                tracing::warn!(file = %name, error = %e, "skipped");
                if args.json {
                    let line =
                        serde_json::to_string(&ErrorLine { file: &name, error: &e }).map_err(|e| e.to_string())?;
                    writeln!(out, "{line}").map_err(io_err)?;
                } else {
                    writeln!(out, "{name:<40} error: {e}").map_err(io_err)?;
                }
            }
            Ok(frame) => {
                let det = detector.detect(&frame.view(), None);
                let ms = det.timings.total_ms();
                if args.json {
                    let line = serde_json::to_string(&detect_line(&name, &det, ms)).map_err(|e| e.to_string())?;
                    writeln!(out, "{line}").map_err(io_err)?;
                } else {
                    let f = |v: Option<f64>| v.map_or("-".to_string(), |v| format!("{v:.1}"));
                    let l = detect_line(&name, &det, ms);
                    writeln!(
                        out,
                        "{:<40} {:>5} {:>8} {:>8} {:>7} {:>5.2} {:>7.3}",
                        name,
                        if det.found { "yes" } else { "no" },
                        f(l.angle_deg),
                        f(l.offset_px),
                        f(l.width_px),
                        det.confidence,
                        ms
                    )
                    .map_err(io_err)?;
                }
                if let Some(dir) = &args.overlay {
                    let img = overlay::draw_detection(&frame, &det);
                    let target = overlay_path(dir, &input.stem);
                    if let Err(e) = img.save(&target) {
                        failed += 1;
                        tracing::warn!(file = %target.display(), error = %e, "cannot write overlay");
                    }
                }
            }
        }
        if input.ends_path {
            progress.inc(1);
        }
    }
    progress.finish_and_clear();
    Ok(failed)
}

/// `DIR/<stem>.png`.
pub fn overlay_path(dir: &Path, stem: &str) -> PathBuf {
    dir.join(format!("{stem}.png"))
}

/// A progress bar on stderr for lists of more than 20 files when stderr is a
/// terminal; hidden otherwise.
pub fn progress_bar(len: usize) -> indicatif::ProgressBar {
    if len > 20 && std::io::stderr().is_terminal() {
        let bar = indicatif::ProgressBar::new(len as u64);
        if let Ok(style) = indicatif::ProgressStyle::with_template("{bar:40} {pos}/{len} {elapsed} {wide_msg}") {
            bar.set_style(style);
        }
        bar
    } else {
        indicatif::ProgressBar::hidden()
    }
}

fn io_err(e: std::io::Error) -> String {
    format!("cannot write output: {e}")
}
