//! Per-frame time of the two detectors on 640×480 synthetic frames of every
//! difficulty level (the generator's standard set), one thread.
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

fn bench_detectors(c: &mut Criterion) {
    let frames = frames();
    for method in [Method::Robust, Method::Paper] {
        let mut det = PipeDetector::new(&VisionParams {
            method,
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

criterion_group!(benches, bench_detectors);
criterion_main!(benches);
