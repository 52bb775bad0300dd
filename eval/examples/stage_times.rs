//! Where the robust detector's time goes: the median and mean of each
//! stage's time per frame (both colour passes summed, one thread), from the
//! detector's own per-stage timings, on the frames `pipetrack bench detect`
//! times by default (40 synthetic frames of seed 7), each 15 times.
//!
//! `cargo run --release -p pipetrack-eval --example stage_times`

use pipetrack_common::Stage;
use pipetrack_vision::robust::RobustDetector;
use pipetrack_vision::VisionParams;

fn main() {
    let frames: Vec<_> = pipetrack_eval::synthetic::synthetic_cases(40, 7)
        .map(|(_, frame, _)| frame)
        .collect();
    let mut detector = RobustDetector::new(VisionParams::default().robust);
    let mut times: Vec<Vec<f32>> = vec![Vec::new(); Stage::COUNT];
    for _ in 0..15 {
        for frame in &frames {
            let det = detector.detect(&frame.view(), None);
            for stage in Stage::ALL {
                times[stage as usize].push(det.timings.us[stage as usize]);
            }
        }
    }
    println!("stage       median µs    mean µs");
    for stage in Stage::ALL {
        let t = &mut times[stage as usize];
        t.sort_by(f32::total_cmp);
        let mean = t.iter().sum::<f32>() / t.len() as f32;
        if mean > 0.0 {
            println!("{:10} {:10.0} {:10.0}", format!("{stage:?}"), t[t.len() / 2], mean);
        }
    }
}
