//! Criterion benches of the edge kernels on the 640×480 reference frame
//! (`tests/reference/edges/rov640_*`, see `make_reference_edges.py`), one
//! thread. The OpenCV counterparts, for comparison: `cv2.Sobel` ×2,
//! `cv2.Canny(img, 50, 150)`, `cv2.HoughLinesP(edges, 1, np.pi/180, 60,
//! minLineLength=60, maxLineGap=10)` on the same files.
//!
//! `cargo bench -p pipetrack-vision --bench edges -- --warm-up-time 1 --measurement-time 3`

use std::hint::black_box;
use std::path::Path;

use criterion::{criterion_group, criterion_main, Criterion};
use pipetrack_vision::kernels::edges::{sobel3x3, Canny, I16Plane, SobelBorder};
use pipetrack_vision::kernels::hough::{HoughParams, ProbabilisticHough};
use pipetrack_vision::Plane;

fn load(name: &str) -> Plane {
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/reference/edges")
        .join(name);
    let img = image::open(&path)
        .unwrap_or_else(|e| panic!("{}: {e}", path.display()))
        .into_luma8();
    let (w, h) = img.dimensions();
    Plane::from_vec(w as usize, h as usize, img.into_raw()).unwrap()
}

fn bench_sobel(c: &mut Criterion) {
    let src = load("rov640_blur.png");
    let (mut gx, mut gy) = (I16Plane::default(), I16Plane::default());
    c.bench_function("edges/sobel3x3 640x480 (gx+gy)", |b| {
        b.iter(|| sobel3x3(black_box(&src), &mut gx, &mut gy, SobelBorder::Replicate))
    });
}

fn bench_canny(c: &mut Criterion) {
    let mut dst = Plane::default();
    for (label, file) in [
        ("binary opened", "rov640_open.png"),
        ("blurred gray", "rov640_blur.png"),
    ] {
        let src = load(file);
        let mut canny = Canny::new();
        c.bench_function(&format!("edges/canny 50,150 L1 640x480 {label}"), |b| {
            b.iter(|| canny.detect(black_box(&src), 50.0, 150.0, &mut dst))
        });
    }
    let src = load("rov640_blur.png");
    let mut canny = Canny::with_l2_gradient(true);
    c.bench_function("edges/canny 50,150 L2 640x480 blurred gray", |b| {
        b.iter(|| canny.detect(black_box(&src), 50.0, 150.0, &mut dst))
    });
}

fn bench_hough(c: &mut Criterion) {
    let mut hough = ProbabilisticHough::new();
    let mut out = Vec::new();
    let params = HoughParams::default();
    for (label, file) in [
        ("canny(binary opened)", "rov640_open.canny_50_150_l1.png"),
        ("canny(blurred gray)", "rov640_blur.canny_50_150_l1.png"),
        ("canny 20,60 (blurred gray, dense)", "rov640_blur.canny_20_60_l1.png"),
    ] {
        let edges = load(file);
        c.bench_function(&format!("edges/houghlinesp 1,1deg,60,60,10 640x480 {label}"), |b| {
            b.iter(|| hough.detect(black_box(&edges), &params, &mut out))
        });
    }
}

criterion_group!(benches, bench_sobel, bench_canny, bench_hough);
criterion_main!(benches);
