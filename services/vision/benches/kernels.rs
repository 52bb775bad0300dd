//! Criterion benches of the image kernels on one 640×480 frame, one thread.
//!
//! Input: `tests/reference/basic/diver_640x480_bgr.png` (a photo from
//! `data/real/` resized to 640×480 by `make_reference_basic.py`) and the
//! chain stages made from it (gray, equalised, blurred, binary), loaded by
//! [`Frame640`]. One function per kernel, one Criterion group per kernel;
//! the OpenCV counterpart of each group is named in its doc comment, to be
//! timed on the same PNG files with `cv2.setNumThreads(1)`.
//!
//! `cargo bench -p pipetrack-vision --bench kernels -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;
use std::path::{Path, PathBuf};

use criterion::{criterion_group, criterion_main, Criterion};
use pipetrack_common::PixelFormat;
use pipetrack_vision::kernels::{color, contrast, filter, morphology, threshold};
use pipetrack_vision::Plane;

/// The shared 640×480 input and its chain stages.
struct Frame640 {
    /// BGR bytes, tightly packed.
    bgr: Vec<u8>,
    width: usize,
    height: usize,
    /// `cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)`.
    gray: Plane,
    /// `cv2.equalizeHist(gray)`.
    equalized: Plane,
    /// `cv2.GaussianBlur(equalized, (5, 5), 0)`.
    blurred: Plane,
    /// Otsu binary of `blurred`.
    binary: Plane,
}

fn reference_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/reference/basic")
}

fn load_gray(name: &str) -> Plane {
    let path = reference_dir().join(name);
    let img = image::open(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .into_luma8();
    let (w, h) = img.dimensions();
    Plane::from_vec(w as usize, h as usize, img.into_raw()).unwrap()
}

impl Frame640 {
    fn load() -> Self {
        let path = reference_dir().join("diver_640x480_bgr.png");
        let rgb = image::open(&path)
            .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
            .into_rgb8();
        let (w, h) = rgb.dimensions();
        let mut bgr = rgb.into_raw();
        for px in bgr.chunks_exact_mut(3) {
            px.swap(0, 2);
        }
        assert_eq!((w, h), (640, 480));
        Self {
            bgr,
            width: w as usize,
            height: h as usize,
            gray: load_gray("diver_640x480_gray.png"),
            equalized: load_gray("diver_640x480_equalize.png"),
            blurred: load_gray("diver_640x480_equalize_gauss5.png"),
            binary: load_gray("diver_640x480_chain_binary.png"),
        }
    }
}

/// `color::to_gray` — OpenCV: `cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)`.
fn bench_to_gray(c: &mut Criterion) {
    let f = Frame640::load();
    let mut dst = Plane::default();
    let mut g = c.benchmark_group("to_gray");
    g.bench_function("bgr8 640x480", |b| {
        b.iter(|| {
            color::to_gray(
                black_box(&f.bgr),
                f.width,
                f.height,
                f.width * 3,
                PixelFormat::Bgr8,
                &mut dst,
            )
        })
    });
    g.finish();
}

/// `contrast::equalize_hist` — OpenCV: `cv2.equalizeHist(gray)`.
fn bench_equalize_hist(c: &mut Criterion) {
    let f = Frame640::load();
    let mut dst = Plane::default();
    let mut g = c.benchmark_group("equalize_hist");
    g.bench_function("640x480", |b| {
        b.iter(|| contrast::equalize_hist(black_box(&f.gray), &mut dst))
    });
    let lut = contrast::equalize_lut(&threshold::histogram(&f.gray));
    g.bench_function("apply_lut only 640x480", |b| {
        b.iter(|| contrast::apply_lut(black_box(&f.gray), &lut, &mut dst))
    });
    g.finish();
}

/// `contrast::Clahe` — OpenCV: `cv2.createCLAHE(2.0, (8, 8)).apply(gray)`.
fn bench_clahe(c: &mut Criterion) {
    let f = Frame640::load();
    let mut dst = Plane::default();
    let mut clahe = contrast::Clahe::new(2.0, 8, 8);
    let mut g = c.benchmark_group("clahe");
    g.bench_function("clip 2 tiles 8x8 640x480", |b| {
        b.iter(|| clahe.apply(black_box(&f.gray), &mut dst))
    });
    g.finish();
}

/// `filter::gaussian_blur` — OpenCV: `cv2.GaussianBlur(equalized, (k, k), sigma)`.
fn bench_gaussian_blur(c: &mut Criterion) {
    let f = Frame640::load();
    let mut dst = Plane::default();
    let mut scratch = filter::GaussianScratch::default();
    let mut g = c.benchmark_group("gaussian_blur");
    for (k, sigma) in [(5, 0.0), (3, 0.0), (7, 1.5)] {
        g.bench_function(format!("{k}x{k} sigma {sigma} 640x480"), |b| {
            b.iter(|| filter::gaussian_blur(black_box(&f.equalized), &mut dst, k, sigma, &mut scratch))
        });
    }
    g.finish();
}

/// `threshold::otsu_threshold` (+ `binarize`) — OpenCV:
/// `cv2.threshold(blurred, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)`,
/// which computes the value and writes the binary image.
fn bench_otsu(c: &mut Criterion) {
    let f = Frame640::load();
    let mut dst = Plane::default();
    let mut g = c.benchmark_group("otsu_threshold");
    g.bench_function("value 640x480", |b| {
        b.iter(|| threshold::otsu_threshold(black_box(&f.blurred)))
    });
    g.bench_function("value + binarize 640x480", |b| {
        b.iter(|| {
            let t = threshold::otsu_threshold(black_box(&f.blurred));
            threshold::binarize(&f.blurred, t, &mut dst);
        })
    });
    g.bench_function("histogram 640x480", |b| {
        b.iter(|| threshold::histogram(black_box(&f.blurred)))
    });
    g.finish();
}

/// `morphology::open3x3` — OpenCV: `cv2.dilate(cv2.erode(binary, k), k)`,
/// `k = np.ones((3, 3), np.uint8)`.
fn bench_morphology(c: &mut Criterion) {
    let f = Frame640::load();
    let (mut dst, mut scratch) = (Plane::default(), Plane::default());
    let mut g = c.benchmark_group("morphology");
    g.bench_function("open3x3 (erode+dilate) 640x480 binary", |b| {
        b.iter(|| morphology::open3x3(black_box(&f.binary), &mut dst, &mut scratch))
    });
    g.bench_function("erode3x3 640x480 binary", |b| {
        b.iter(|| morphology::erode3x3(black_box(&f.binary), &mut dst))
    });
    g.finish();
}

criterion_group!(
    kernels,
    bench_to_gray,
    bench_equalize_hist,
    bench_clahe,
    bench_gaussian_blur,
    bench_otsu,
    bench_morphology
);
criterion_main!(kernels);
