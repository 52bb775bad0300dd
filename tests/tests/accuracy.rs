//! Detector accuracy on the committed sets, with the thresholds pipetrack
//! promises:
//! - synthetic standard set (300 frames, every difficulty level, about 15%
//!   without a pipe): `robust` hits ≥ 95% of pipe frames (|angle error| ≤ 3°,
//!   |offset error| ≤ 12 px) with ≤ 5% false detections on no-pipe frames;
//! - real photos (`data/real`, labels by eye): every pipe photo found with the
//!   angle within 8° and, where labelled, the offset within 25 px; no pipe on
//!   the no-pipe photos.

use std::path::Path;

use pipetrack_eval::synthetic::{self, summarize};
use pipetrack_eval::Tolerance;
use pipetrack_vision::{Method, VisionParams};

fn params(method: Method) -> VisionParams {
    VisionParams { method, ..Default::default() }
}

#[test]
fn robust_meets_its_targets_on_the_synthetic_standard_set() {
    let results = synthetic::evaluate(&params(Method::Robust), Tolerance::SYNTHETIC, synthetic::synthetic_cases(300, 1), |_| {});
    let s = summarize(&results);
    eprintln!("robust on 300 synthetic frames: {s:?}");
    assert!(s.pipe_frames >= 200 && s.no_pipe_frames >= 30, "{s:?}");
    assert!(s.hit_rate >= 0.95, "hit rate {:.3} < 0.95 ({s:?})", s.hit_rate);
    assert!(s.false_rate <= 0.05, "false detections {:.3} > 0.05 ({s:?})", s.false_rate);
}

#[test]
fn robust_finds_every_real_pipe_and_no_lane_stripe() {
    let labels = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/real/labels.csv");
    let cases: Vec<_> = synthetic::labelled_cases(&labels).unwrap().into_iter().map(|c| c.unwrap()).collect();
    assert_eq!(cases.len(), 12);
    let results = synthetic::evaluate(&params(Method::Robust), Tolerance::REAL, cases, |_| {});
    let failures: Vec<String> = results
        .iter()
        .filter(|r| !r.outcome.is_correct())
        .map(|r| {
            format!(
                "{}: {} (found {} angle {:.1} offset {:.1} conf {:.2})",
                r.name,
                r.outcome.name(),
                r.detection.found,
                r.detection.angle_deg,
                r.detection.offset_px,
                r.detection.confidence
            )
        })
        .collect();
    assert!(failures.is_empty(), "real photos not handled:\n{}", failures.join("\n"));
}
