//! Every verified candidate of the robust detector on the standard synthetic
//! set, one CSV row each, with whether its unrefined measurement lies near
//! the truth: data for studying how candidates are ranked.
//!
//! `cargo run --release -p pipetrack-eval --example rank_features -- SEED [N]`
//! writes the rows of `N` (default 300) frames of `SEED` to stdout.

use pipetrack_common::geometry::angle_diff_deg;
use pipetrack_eval::score::{judge, Outcome, Tolerance};
use pipetrack_vision::robust::RobustDetector;
use pipetrack_vision::VisionParams;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let seed = args.first().and_then(|s| s.parse::<u64>().ok());
    let n = args.get(1).map_or(Some(300), |s| s.parse::<usize>().ok());
    let (Some(seed), Some(n)) = (seed, n) else {
        eprintln!("usage: rank_features SEED [N]   (SEED and N whole numbers; N frames, default 300)");
        std::process::exit(2);
    };
    let params = VisionParams::default();
    let min_conf = params.robust.min_confidence;
    let mut detector = RobustDetector::new(params.robust.clone());
    println!(
        "seed,frame,group,pipe,truth_angle,truth_offset,det_angle,det_offset,det_found,det_hit,chosen_pass,pass,rank,near,sign,votes,votes_strong,good,contrast,coverage,shading,grid,through,repeat,period,checked,stair,ends,good_span,bend,width,angle,score,confidence,reportable,support,grid_seen,n_cands,twins"
    );
    for (name, frame, truth) in pipetrack_eval::synthetic::synthetic_cases(n, seed) {
        let det = detector.detect(&frame.view(), None);
        let (w, h) = (frame.view().width(), frame.view().height());
        let tol = Tolerance::SYNTHETIC;
        let det_hit = matches!(judge(&det, truth.pipe, tol), Outcome::Hit { .. });
        for k in 0..detector.passes() {
            let cands = detector.candidates(k);
            for (i, c) in cands.iter().enumerate() {
                let m = c.measure(w, h);
                // Near the truth: within the synthetic tolerance of it.
                let near = match (truth.pipe, m) {
                    (Some((ta, Some(to))), Some(m)) => {
                        angle_diff_deg(m.angle_deg, ta).abs() <= tol.angle_deg
                            && (m.offset_px - to).abs() <= tol.offset_px
                    }
                    _ => false,
                };
                let support = if detector.passes() == 2 {
                    detector.support(1 - k, c)
                } else {
                    0.0
                };
                let twins = detector.twins(k, c);
                println!(
                    "{seed},{name},{},{},{:.2},{:.2},{:.2},{:.2},{},{},{},{k},{i},{},{},{},{},{:.4},{:.3},{:.4},{:.4},{},{:.4},{:.4},{:.4},{},{:.4},{:.1},{:.1},{:.4},{:.1},{:.2},{:.4},{:.4},{},{:.4},{},{},{twins}",
                    truth.group,
                    truth.pipe.is_some() as u8,
                    truth.pipe.map_or(f64::NAN, |p| p.0),
                    truth.pipe.and_then(|p| p.1).unwrap_or(f64::NAN),
                    det.angle_deg,
                    det.offset_px,
                    det.found as u8,
                    det_hit as u8,
                    detector.chosen_pass(),
                    near as u8,
                    c.sign,
                    c.votes,
                    c.votes_strong,
                    c.good_fraction,
                    c.contrast,
                    c.coverage,
                    c.shading,
                    c.grid_aligned as u8,
                    c.through,
                    c.repeat,
                    c.period,
                    c.floor_checked as u8,
                    c.stair,
                    c.ends_in_frame.unwrap_or(0.0),
                    c.good_rows[1] - c.good_rows[0],
                    c.bend,
                    m.map_or(0.0, |m| m.width_px),
                    m.map_or(0.0, |m| m.angle_deg),
                    c.score,
                    c.confidence,
                    (c.confidence >= min_conf) as u8,
                    support,
                    detector.tile_grid(k).is_some() as u8,
                    cands.len(),
                );
            }
        }
    }
}
