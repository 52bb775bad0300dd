//! How visible the pipe is in each frame of the standard synthetic set (see
//! `pipetrack_eval::visibility`), beside the robust detector's outcome on
//! that frame.
//!
//! `cargo run --release -p pipetrack-eval --example visibility -- [SEED] [N]`
//! prints one CSV row per pipe frame of the set of `N` frames (300) from
//! `SEED` (1): `name,group,outcome,visible_fraction,step,noise,clutter`
//! (levels in 8-bit luma), then, on stderr, the hit rate for bands of
//! `step`.

use pipetrack_capture::synth;
use pipetrack_eval::score::{judge, Outcome, Tolerance};
use pipetrack_eval::synthetic::scene_group;
use pipetrack_eval::visibility::{measure, Renders};
use pipetrack_vision::{PipeDetector, VisionParams};

/// Upper bounds of the `step` bands of the summary, grey levels.
const BANDS: [f32; 7] = [3.0, 6.0, 10.0, 15.0, 25.0, 40.0, f32::INFINITY];

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let seed: u64 = args.first().and_then(|s| s.parse().ok()).unwrap_or(1);
    let n: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(300);
    let mut renders = Renders::new(640, 480);
    let mut detector = PipeDetector::new(&VisionParams::default());
    let mut bands = [(0usize, 0usize); BANDS.len()];
    println!("name,group,outcome,visible_fraction,step,noise,clutter");
    for (i, spec) in synth::standard_set(n, seed).into_iter().enumerate() {
        let Some(v) = measure(&spec, &mut renders) else {
            continue;
        };
        let rendered = renders.with_pipe();
        let t = &rendered.truth;
        let detection = detector.detect(&rendered.frame.view(), None);
        let outcome = judge(&detection, Some((t.angle_deg, Some(t.offset_px))), Tolerance::SYNTHETIC);
        let band = BANDS.iter().position(|&b| v.step < b).unwrap_or(BANDS.len() - 1);
        bands[band].0 += 1;
        bands[band].1 += matches!(outcome, Outcome::Hit { .. }) as usize;
        println!(
            "synth{i:04},{},{},{:.3},{:.2},{:.2},{:.2}",
            scene_group(&spec),
            outcome.name(),
            v.visible_fraction,
            v.step,
            v.noise,
            v.clutter
        );
    }
    let mut lo = 0.0;
    for (&hi, &(frames, hits)) in BANDS.iter().zip(&bands) {
        if frames > 0 {
            eprintln!(
                "step {lo:>4}–{hi:<4} grey levels: {frames:4} pipe frames, {hits:4} hits ({:.1} %)",
                100.0 * hits as f64 / frames as f64
            );
        }
        lo = hi;
    }
}
