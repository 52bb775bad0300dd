//! Criterion benches of the smoothing filters and thresholds on one 640×480
//! gray frame, one thread.
//!
//! Input: `tests/reference/smooth/diver_640x480_gray.png` (a photo from
//! `data/real/` resized to 640×480 and converted by
//! `make_reference_smooth.py`). The OpenCV counterparts, to be timed on the
//! same PNG with `cv2.setNumThreads(1)` (`bench/opencv_filters.py` does it,
//! and `pipetrack bench filters` runs both in one process tree):
//! `cv2.blur(img, (5, 5))`, `cv2.medianBlur(img, 3)`, `cv2.medianBlur(img,
//! 5)`, `cv2.GaussianBlur(img, (5, 5), 0)`, `cv2.bilateralFilter(img, 5,
//! 50, 50)`.
//!
//! `cargo bench -p pipetrack-vision --bench smooth -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use pipetrack_vision::kernels::entropy::ThresholdMethod;
use pipetrack_vision::kernels::smooth::{SmoothFilter, Smoother};
use pipetrack_vision::kernels::threshold;
use pipetrack_vision::Plane;

fn load_gray() -> Plane {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference/smooth/diver_640x480_gray.png");
    let img = image::open(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .into_luma8();
    let (w, h) = img.dimensions();
    assert_eq!((w, h), (640, 480));
    Plane::from_vec(w as usize, h as usize, img.into_raw()).unwrap()
}

fn filters(c: &mut Criterion) {
    let src = load_gray();
    let mut group = c.benchmark_group("smooth_640x480");
    for f in SmoothFilter::BENCH_SET {
        let mut sm = Smoother::default();
        let mut dst = Plane::default();
        group.bench_function(f.label(), |b| {
            b.iter(|| sm.apply(black_box(&f), black_box(&src), &mut dst))
        });
    }
    group.finish();
}

fn thresholds(c: &mut Criterion) {
    let src = load_gray();
    let mut group = c.benchmark_group("threshold_640x480");
    for m in ThresholdMethod::ALL {
        let mut dst = Plane::default();
        group.bench_function(m.name(), |b| {
            b.iter(|| {
                let t = m.threshold(black_box(&src));
                threshold::binarize(&src, t, &mut dst);
            })
        });
    }
    group.finish();
}

criterion_group!(benches, filters, thresholds);
criterion_main!(benches);
