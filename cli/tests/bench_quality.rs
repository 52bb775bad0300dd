//! `pipetrack bench filters` and `pipetrack bench thresholds` end to end on
//! a few synthetic frames and on two of the real photos: the JSON lines
//! (one object per filter, per frame × method and per total), their fields
//! and ranges, and that the numbers hang together (the default filter's
//! paired comparison with itself is empty, "none" has the lowest SSIM,
//! IoU only where a mask exists). With python3 and OpenCV present, the
//! OpenCV timings and ratios are checked too; without them that test says
//! so and checks the error message instead.

use std::path::Path;
use std::process::{Command, Output};

use serde_json::Value;

fn pipetrack(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_pipetrack"))
        .args(args)
        .output()
        .expect("run pipetrack")
}

fn json_lines(out: &Output) -> Vec<Value> {
    assert!(out.status.success(), "failed: {}", String::from_utf8_lossy(&out.stderr));
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{l:?}: {e}")))
        .collect()
}

fn opencv_available() -> bool {
    Command::new("python3")
        .args(["-c", "import cv2"])
        .output()
        .map(|o| o.status.success())
        .unwrap_or(false)
}

#[test]
fn filters_on_synthetic_frames() {
    let rows = json_lines(&pipetrack(&[
        "bench",
        "filters",
        "--synthetic",
        "6",
        "--repeat",
        "1",
        "--json",
        "--no-opencv",
    ]));
    let names: Vec<&str> = rows.iter().map(|r| r["filter"].as_str().unwrap()).collect();
    assert_eq!(names, ["none", "box", "median", "median", "gaussian", "bilateral"]);
    for r in &rows {
        assert_eq!(r["frames"], 6);
        let psnr = r["psnr_db"].as_f64().expect("psnr on synthetic frames");
        assert!(psnr > 20.0 && psnr < 80.0, "{r}");
        let ssim = r["ssim"].as_f64().unwrap();
        assert!(ssim > 0.0 && ssim <= 1.0, "{r}");
        let hit = r["hit_rate"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&hit));
        assert_eq!(r["hits"].as_f64().unwrap() / r["pipe_frames"].as_f64().unwrap(), hit);
        assert!(r["opencv_ms"].is_null() && r["ratio"].is_null());
        if r["filter"] == "none" {
            assert!(r["params"].is_null());
        } else {
            assert!(r["ms"].as_f64().unwrap() > 0.0, "{r}");
            assert_eq!(r["params"]["kind"], r["filter"]);
        }
    }
    // Smoothing a noisy frame brings it closer to the clean one.
    let none_ssim = rows[0]["ssim"].as_f64().unwrap();
    assert!(rows[1..].iter().all(|r| r["ssim"].as_f64().unwrap() > none_ssim));
    let gaussian = &rows[4];
    assert_eq!(gaussian["vs_default"]["gained"], 0);
    assert_eq!(gaussian["vs_default"]["lost"], 0);
    assert_eq!(gaussian["vs_default"]["p"], 1.0);
}

#[test]
fn filters_against_opencv_on_photos() {
    let real = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/real");
    let a = real.join("arash_video_221840.jpg");
    let b = real.join("bwsi_pool_lanes_5.jpg");
    let (a, b) = (a.to_str().unwrap(), b.to_str().unwrap());
    let args = ["bench", "filters", "--repeat", "1", "--json", a, b];
    if !opencv_available() {
        eprintln!("python3 with cv2 not available: checking the error path only");
        let out = pipetrack(&args);
        assert!(!out.status.success());
        assert!(String::from_utf8_lossy(&out.stderr).contains("--no-opencv"));
        return;
    }
    let rows = json_lines(&pipetrack(&args));
    assert_eq!(rows.len(), 6);
    for r in &rows[1..] {
        assert_eq!(r["frames"], 2);
        // Photos have no clean version: no PSNR / SSIM.
        assert!(r["psnr_db"].is_null() && r["ssim"].is_null(), "{r}");
        let (ms, cv) = (r["ms"].as_f64().unwrap(), r["opencv_ms"].as_f64().unwrap());
        assert!(ms > 0.0 && cv > 0.0);
        assert!((r["ratio"].as_f64().unwrap() - ms / cv).abs() < 1e-12);
    }
    // The labels beside the photos give one pipe frame and one without.
    assert_eq!(rows[0]["pipe_frames"], 1);
    assert!(rows[0]["false_rate"].is_number());
}

#[test]
fn thresholds_per_frame_and_in_total() {
    let lines = json_lines(&pipetrack(&[
        "bench",
        "thresholds",
        "--synthetic",
        "8",
        "--repeat",
        "1",
        "--json",
    ]));
    let frames: Vec<&Value> = lines.iter().filter(|l| l["kind"] == "frame").collect();
    let totals: Vec<&Value> = lines.iter().filter(|l| l["kind"] == "total").collect();
    assert_eq!(frames.len(), 16, "8 frames × 2 methods");
    for pair in frames.chunks(2) {
        assert_eq!(pair[0]["frame"], pair[1]["frame"]);
        assert_eq!(pair[0]["method"], "otsu");
        assert_eq!(pair[1]["method"], "max_entropy");
        for f in pair {
            assert!(f["threshold"].as_u64().unwrap() <= 255);
            assert!(f["ms"].as_f64().unwrap() > 0.0);
            match f["iou"].as_f64() {
                Some(iou) => {
                    assert!((0.0..=1.0).contains(&iou));
                    assert!(f["pipe_class"] == "above" || f["pipe_class"] == "below");
                    assert!(f["hit"].is_boolean());
                }
                None => assert!(f["pipe_class"].is_null()),
            }
        }
    }
    let all: Vec<&&Value> = totals.iter().filter(|t| t["group"] == "all").collect();
    assert_eq!(all.len(), 2);
    for t in &all {
        assert_eq!(t["frames"], 8);
        let mine: Vec<&&Value> = frames.iter().filter(|f| f["method"] == t["method"]).collect();
        let mean_t = mine.iter().map(|f| f["threshold"].as_f64().unwrap()).sum::<f64>() / 8.0;
        assert!((t["mean_threshold"].as_f64().unwrap() - mean_t).abs() < 1e-9);
        let ious: Vec<f64> = mine.iter().filter_map(|f| f["iou"].as_f64()).collect();
        assert_eq!(t["iou_frames"].as_u64().unwrap() as usize, ious.len());
        let hits = mine.iter().filter(|f| f["hit"] == true).count();
        assert_eq!(t["hits"].as_u64().unwrap() as usize, hits);
    }
    assert_eq!(all[0]["vs_otsu"]["gained"], 0);
}
