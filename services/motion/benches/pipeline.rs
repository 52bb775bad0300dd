//! Criterion bench of the per-frame cost of tracker + controller + mixer.
//!
//! Input: a synthetic 30 fps detection sequence of a pipe drifting and
//! turning in the image (offset and angle sinusoids plus noise), with every
//! 11th frame missing and every 17th an outlier, so gating, coasting and the
//! mode machine all run. Each iteration processes one frame: `bench_frame`
//! runs `Tracker::update` then `Controller::step` (which includes the mixer);
//! the other two benches time the tracker and the controller alone.
//!
//! `cargo bench -p pipetrack-motion --bench pipeline -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;

use criterion::{criterion_group, criterion_main, Criterion};
use pipetrack_common::{CameraModel, Detection, TrackState, TrackStatus};
use pipetrack_motion::{Controller, MotionConfig};
use pipetrack_tracker::{Tracker, TrackerConfig};

const FRAME_NS: u64 = 33_333_333;
const PATTERN: usize = 1024;

/// The repeating detection pattern (timestamps are rewritten per frame).
fn detections() -> Vec<Detection> {
    let mut state = 0x1234_5678_9abc_def0u64;
    let mut noise = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0
    };
    (0..PATTERN)
        .map(|k| {
            let t = k as f64 / 30.0;
            let phase = 2.0 * std::f64::consts::PI * k as f64 / PATTERN as f64;
            let mut angle = 10.0 * phase.sin() + 1.5 * noise();
            let mut offset = 60.0 * (2.0 * phase).sin() + 5.0 * noise();
            if k % 17 == 0 {
                angle += 40.0;
                offset += 200.0;
            }
            Detection {
                seq: k as u64,
                timestamp_ns: (t * 1e9) as u64,
                width: 640,
                height: 480,
                found: k % 11 != 0,
                angle_deg: angle as f32,
                offset_px: offset as f32,
                width_px: (85.0 + 3.0 * noise()) as f32,
                confidence: 0.9,
                ..Detection::default()
            }
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let dets = detections();

    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    let mut ctl = Controller::new(MotionConfig::default(), CameraModel::default()).unwrap();
    let mut k = 0u64;
    c.bench_function("frame: tracker + controller + mixer", |b| {
        b.iter(|| {
            let mut d = dets[(k as usize) % PATTERN];
            d.seq = k;
            d.timestamp_ns = k * FRAME_NS;
            k += 1;
            let st = tracker.update(black_box(&d));
            black_box(ctl.step(&st))
        })
    });

    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    let mut k = 0u64;
    c.bench_function("tracker update", |b| {
        b.iter(|| {
            let mut d = dets[(k as usize) % PATTERN];
            d.seq = k;
            d.timestamp_ns = k * FRAME_NS;
            k += 1;
            black_box(tracker.update(black_box(&d)))
        })
    });

    // Track states recorded once, replayed into the controller alone.
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    let states: Vec<TrackState> = (0..PATTERN as u64)
        .map(|k| {
            let mut d = dets[k as usize];
            d.timestamp_ns = k * FRAME_NS;
            tracker.update(&d)
        })
        .collect();
    // The sequence exercises the intended paths: mostly tracking, some
    // coasting, outliers rejected.
    let tracking = states.iter().filter(|s| s.status == TrackStatus::Tracking).count();
    let coasting = states.iter().filter(|s| s.status == TrackStatus::Coasting).count();
    assert!(
        tracking > PATTERN * 3 / 4 && coasting > PATTERN / 20,
        "{tracking} tracking, {coasting} coasting"
    );
    let outliers = (1..PATTERN).filter(|k| k % 17 == 0 && k % 11 != 0).count();
    assert!(states[PATTERN - 1].rejected_total as usize >= outliers);
    let mut ctl = Controller::new(MotionConfig::default(), CameraModel::default()).unwrap();
    let mut k = 0u64;
    c.bench_function("controller step (incl. mixer)", |b| {
        b.iter(|| {
            let mut s = states[(k as usize) % PATTERN];
            s.seq = k;
            s.timestamp_ns = k * FRAME_NS;
            k += 1;
            black_box(ctl.step(black_box(&s)))
        })
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
