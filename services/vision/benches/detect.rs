//! Per-frame time of the two detectors on 640×480 synthetic frames of every
//! difficulty level (the generator's standard set), and of `robust` on the
//! default fake camera's frames (what `pipetrack bench e2e` feeds vision),
//! one thread (and `robust` on two threads on the fake camera frames).
//!
//! `cargo bench -p pipetrack-vision --bench detect`. For the comparison with
//! the OpenCV yardstick on the same frames in the same run, use
//! `pipetrack bench detect` (it runs `shared/reference/opencv_reference.py`).

use criterion::{criterion_group, criterion_main, Criterion};
use pipetrack_capture::synth;
use pipetrack_common::FrameBuf;
use pipetrack_vision::{Method, PipeDetector, VisionParams};

fn frames() -> Vec<FrameBuf> {
    let mut out = synth::SynthFrame::new(640, 480);
    synth::standard_set(16, 7)
        .iter()
        .map(|spec| {
            synth::render(spec, &mut out);
            out.frame.clone()
        })
        .collect()
}

/// 32 frames of the default fake camera (`[capture.synthetic]` defaults),
/// evenly spread over one period of its sway.
fn fake_camera_frames() -> Vec<FrameBuf> {
    let cfg = pipetrack_capture::config::SyntheticConfig::default();
    let mut cam = pipetrack_capture::synthetic::SyntheticSource::new(&cfg, 30.0);
    (0..32u64)
        .map(|k| cam.render_at(cfg.period_s * k as f64 / 32.0, k).frame.clone())
        .collect()
}

fn bench_detectors(c: &mut Criterion) {
    let frames = frames();
    for method in [Method::Robust, Method::Paper] {
        let mut det = PipeDetector::new(&VisionParams {
            method,
            threads: 1,
            ..Default::default()
        });
        let mut i = 0;
        c.bench_function(&format!("detect/{}/640x480", method.name()), |b| {
            b.iter(|| {
                i = (i + 1) % frames.len();
                det.detect(&frames[i].view(), None)
            })
        });
    }
}

fn bench_fake_camera(c: &mut Criterion) {
    let frames = fake_camera_frames();
    for threads in [1, 2] {
        let mut det = PipeDetector::new(&VisionParams {
            threads,
            ..Default::default()
        });
        let mut i = 0;
        c.bench_function(&format!("detect/robust/fake-camera/{threads}-thread"), |b| {
            b.iter(|| {
                i = (i + 1) % frames.len();
                det.detect(&frames[i].view(), None)
            })
        });
    }
}

criterion_group!(benches, bench_detectors, bench_fake_camera);
criterion_main!(benches);
