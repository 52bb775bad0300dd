//! `pipetrack bench`: speed beside the OpenCV yardstick, on the same frames,
//! in the same run, one thread each.

use std::path::PathBuf;

use pipetrack_common::{Stage, StageTimings};
use pipetrack_eval::{reference, synthetic};
use pipetrack_vision::{Method, PipeDetector, VisionParams};
use serde::Serialize;

#[path = "bench_quality.rs"]
mod bench_quality;

/// Options of `pipetrack bench`.
#[derive(clap::Args)]
pub struct BenchArgs {
    #[command(subcommand)]
    what: BenchWhat,
}

#[derive(clap::Subcommand)]
enum BenchWhat {
    /// Per-frame time of the robust and paper detectors and of each paper-chain
    /// kernel, beside the OpenCV yardstick's chain on the same 640×480 frames.
    Detect {
        /// Synthetic frames to time (the standard mix).
        #[arg(long, default_value_t = 40)]
        frames: usize,
        /// Runs per frame; each frame's time is the median of its runs.
        #[arg(long, default_value_t = 15)]
        repeat: usize,
        /// Print one JSON object instead of the table.
        #[arg(long)]
        json: bool,
    },
    /// Smoothing filters (box, median, Gaussian, bilateral): time per 640×480 frame beside
    /// OpenCV's on the same frames, PSNR/SSIM against the clean frame, and the paper chain's hit
    /// rate with each.
    Filters(bench_quality::FiltersArgs),
    /// Otsu vs maximum entropy: threshold, IoU with the true pipe mask, time and the paper chain's
    /// hit rate with each, per frame and in total.
    Thresholds(bench_quality::ThresholdsArgs),
    /// End-to-end latency from a frame's capture time to its leg command on
    /// the serial port, with the four stages running as processes (fake
    /// camera at 30 fps, fake legs), each stage's CPU and memory, and the
    /// frame hop's latency from 0.3 to 8 MP.
    E2e {
        /// Measurement window, seconds.
        #[arg(long, default_value_t = 60.0)]
        duration: f64,
        /// Config file (default: the built-in defaults).
        #[arg(long)]
        config: Option<PathBuf>,
        /// Print one JSON object (p50_ms, p90_ms, p99_ms, max_ms, frames, dropped, stages, …).
        #[arg(long)]
        json: bool,
        /// Skip the frame-hop measurement.
        #[arg(long)]
        no_hop: bool,
        /// Also measure what `pipetrack record` costs: alternate 10 s
        /// without and with a recorder over the window (result in "recorder").
        #[arg(long)]
        recorder: bool,
    },
}

/// The yardstick's stage names, in chain order, and ours for the same step.
const STAGES: [(&str, Stage); 8] = [
    ("gray", Stage::Gray),
    ("equalize", Stage::Equalize),
    ("gaussian", Stage::Smooth),
    ("otsu", Stage::Threshold),
    ("morphology", Stage::Morphology),
    ("canny", Stage::Edges),
    ("hough", Stage::Lines),
    ("edges", Stage::Pick),
];

#[derive(Serialize)]
struct Row {
    stage: String,
    pipetrack_ms: f64,
    opencv_ms: f64,
    ratio: f64,
}

/// Runs the chosen benchmark.
pub fn run(args: &BenchArgs) -> Result<(), String> {
    match &args.what {
        BenchWhat::Detect { frames, repeat, json } => bench_detect(*frames, *repeat, *json),
        BenchWhat::Filters(a) => bench_quality::run_filters(a),
        BenchWhat::Thresholds(a) => bench_quality::run_thresholds(a),
        BenchWhat::E2e {
            duration,
            config,
            json,
            no_hop,
            recorder,
        } => {
            if !duration.is_finite() || *duration <= 0.0 {
                return Err(format!("--duration must be positive, not {duration}"));
            }
            let opts = pipetrack_supervisor::bench::E2eOptions {
                config: config.clone(),
                duration: std::time::Duration::from_secs_f64(*duration),
                frame_hop: !no_hop,
                recorder: *recorder,
            };
            let report = pipetrack_supervisor::bench::bench_e2e(&opts)?;
            if *json {
                println!("{}", pipetrack_supervisor::bench::to_json(&report));
            } else {
                println!("{report:#?}");
            }
            Ok(())
        }
    }
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    if v.is_empty() {
        0.0
    } else {
        v[v.len() / 2]
    }
}

/// Medians per stage (ms) and of the total, over frames of per-frame medians.
fn time_method(method: Method, frames: &[pipetrack_common::FrameBuf], repeat: usize) -> ([f64; Stage::COUNT], f64) {
    let mut det = PipeDetector::new(&VisionParams {
        method,
        threads: 1,
        ..Default::default()
    });
    let mut per_stage: Vec<Vec<f64>> = vec![Vec::new(); Stage::COUNT];
    let mut totals = Vec::new();
    for f in frames {
        let _ = det.detect(&f.view(), None); // warm-up
        let runs: Vec<StageTimings> = (0..repeat).map(|_| det.detect(&f.view(), None).timings).collect();
        for (s, stage) in per_stage.iter_mut().enumerate() {
            let mut v: Vec<f64> = runs.iter().map(|t| t.us[s] as f64 / 1000.0).collect();
            stage.push(median(&mut v));
        }
        let mut t: Vec<f64> = runs.iter().map(|t| t.total_ms()).collect();
        totals.push(median(&mut t));
    }
    let mut out = [0.0; Stage::COUNT];
    for (o, stage) in out.iter_mut().zip(per_stage.iter_mut()) {
        *o = median(stage);
    }
    (out, median(&mut totals))
}

fn bench_detect(n: usize, repeat: usize, json: bool) -> Result<(), String> {
    let dir = std::env::temp_dir().join(format!("pipetrack-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
    let mut files: Vec<PathBuf> = Vec::new();
    let mut frames = Vec::new();
    for (name, frame, _) in synthetic::synthetic_cases(n, 7) {
        let path = dir.join(format!("{name}.png"));
        pipetrack_eval::images::save_png(&frame, &path)?;
        // Time what the yardstick times: the decoded file.
        frames.push(pipetrack_eval::load_frame(&path)?);
        files.push(path);
    }
    eprintln!("timing pipetrack on {n} frames × {repeat} runs …");
    let (paper, paper_total) = time_method(Method::Paper, &frames, repeat);
    let (robust, robust_total) = time_method(Method::Robust, &frames, repeat);
    eprintln!("timing the OpenCV yardstick on the same frames …");
    let refs = reference::run_reference(&files, repeat);
    let _ = std::fs::remove_dir_all(&dir);
    let refs = refs?;
    let mut rows = Vec::new();
    for (name, stage) in STAGES {
        let mut v: Vec<f64> = refs.iter().filter_map(|r| r.ms.get(name).copied()).collect();
        let cv = median(&mut v);
        let ours = paper[stage as usize];
        rows.push(Row {
            stage: name.into(),
            pipetrack_ms: ours,
            opencv_ms: cv,
            ratio: ours / cv,
        });
    }
    let mut cv_totals: Vec<f64> = refs.iter().filter_map(|r| r.ms.get("total").copied()).collect();
    let cv_total = median(&mut cv_totals);
    rows.push(Row {
        stage: "paper chain total".into(),
        pipetrack_ms: paper_total,
        opencv_ms: cv_total,
        ratio: paper_total / cv_total,
    });
    rows.push(Row {
        stage: "robust detector total".into(),
        pipetrack_ms: robust_total,
        opencv_ms: cv_total,
        ratio: robust_total / cv_total,
    });
    let robust_stages: Vec<(&str, f64)> = Stage::ALL.iter().map(|&s| (s.name(), robust[s as usize])).collect();
    if json {
        let obj = serde_json::json!({
            "frames": n, "repeat": repeat, "width": 640, "height": 480, "rows": rows,
            "robust_stages_ms": robust_stages.iter().map(|(k, v)| (k.to_string(), *v)).collect::<std::collections::BTreeMap<_, _>>(),
        });
        println!("{obj}");
    } else {
        println!("{n} synthetic 640×480 frames, {repeat} runs each, one thread; medians (ms)");
        println!("{:<24} {:>12} {:>12} {:>8}", "stage", "pipetrack", "OpenCV", "ratio");
        for r in &rows {
            println!(
                "{:<24} {:>12.4} {:>12.4} {:>7.2}×",
                r.stage, r.pipetrack_ms, r.opencv_ms, r.ratio
            );
        }
    }
    Ok(())
}
