//! Bit-exactness of the box, median and bilateral filters
//! (`kernels::smooth`) against OpenCV 5.1.0, of Kapur's maximum-entropy
//! threshold (`kernels::entropy`) against an independent model, and the
//! no-allocation promise of all of them.
//!
//! The references in `tests/reference/smooth/` were made once by
//! `tests/reference/make_reference_smooth.py`; `manifest.json` lists every
//! check with the exact call that produced it (printed on failure). Inputs:
//! three photos from `data/real/` shrunk to ≤ 320×240 and converted to gray,
//! one at 640×480, and crafted images (noise, bright noise, constant,
//! two-level, 1×1, 2×3, 5×1, 1×7, gradient, 130×7).
//!
//! * `box_blur` — `cv2.blur(gray, (k, k))`, k = 3, 5, 7, 15, 17, 21;
//! * `median_blur` — `cv2.medianBlur(gray, k)`, k = 3, 5, 7;
//! * `bilateral_filter` — `cv2.bilateralFilter(gray, d, sc, ss)` with IPP
//!   off (OpenCV's own code), for (5, 50, 50), (3, 20, 5), (9, 75, 75),
//!   (0, 30, 2) and (7, 10, 1.5). With IPP on (the wheel's default) `d ≥ 6`
//!   gives the same image; `d ≤ 5` runs Intel IPP, which this test shows
//!   to be within one grey level of ours (and how many pixels differ);
//! * `max_entropy_threshold` — the Python model of the documented
//!   arithmetic (exact match), and the textbook entropy of the chosen split
//!   (largest up to 1e-12 relative).
//!
//! Every image comparison is pixel for pixel; no tolerance is used except
//! in the two IPP and textbook statements above.

use std::path::PathBuf;

use pipetrack_vision::kernels::entropy::{self, ThresholdMethod};
use pipetrack_vision::kernels::smooth::{self, SmoothFilter, Smoother};
use pipetrack_vision::Plane;
use serde_json::Value;

mod support;
use support::{allocations_in, reference_dir};

// ---- reference data ----

fn dir() -> PathBuf {
    reference_dir("smooth")
}

fn checks(kernel: &str, min: usize) -> Vec<Value> {
    let m = support::manifest("smooth");
    let mine: Vec<Value> = m["checks"]
        .as_array()
        .expect("checks")
        .iter()
        .filter(|c| c["kernel"] == kernel)
        .cloned()
        .collect();
    assert!(mine.len() >= min, "{kernel}: only {} reference checks", mine.len());
    mine
}

fn load_gray(name: &str) -> Plane {
    let img = image::open(dir().join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(img.color(), image::ColorType::L8, "{name} must be 8-bit gray");
    let g = img.into_luma8();
    let (w, h) = (g.width() as usize, g.height() as usize);
    Plane::from_vec(w, h, g.into_raw()).expect("size")
}

fn input(c: &Value) -> Plane {
    load_gray(c["input"].as_str().expect("input"))
}

fn usize_param(c: &Value, key: &str) -> usize {
    c["params"][key].as_u64().unwrap_or_else(|| panic!("param {key}")) as usize
}

fn f64_param(c: &Value, key: &str) -> f64 {
    c["params"][key].as_f64().unwrap_or_else(|| panic!("param {key}"))
}

/// Asserts pixel-for-pixel equality, naming the first difference.
fn assert_same(got: &Plane, want: &Plane, c: &Value) {
    let what = format!("{} on {} (reference: {})", c["kernel"], c["input"], c["opencv"]);
    assert_eq!(
        (got.width(), got.height()),
        (want.width(), want.height()),
        "{what}: size"
    );
    if let Some(i) = got.data().iter().zip(want.data()).position(|(a, b)| a != b) {
        let n = got.data().iter().zip(want.data()).filter(|(a, b)| a != b).count();
        let (x, y) = (i % want.width(), i / want.width());
        panic!(
            "{what}: {n} pixels differ, first at ({x}, {y}): got {} want {}",
            got.data()[i],
            want.data()[i]
        );
    }
}

// ---- box ----

#[test]
fn box_blur_matches_cv2_blur() {
    let mut scratch = smooth::BoxScratch::default();
    let mut dst = Plane::default();
    let all = checks("box_blur", 60);
    let sizes: std::collections::BTreeSet<usize> = all.iter().map(|c| usize_param(c, "ksize")).collect();
    assert!(sizes.contains(&17) && sizes.contains(&21), "the 32-bit path is covered");
    for c in all {
        smooth::box_blur(&input(&c), &mut dst, usize_param(&c, "ksize"), &mut scratch);
        assert_same(&dst, &load_gray(c["expected"].as_str().unwrap()), &c);
    }
}

// ---- median ----

#[test]
fn median_blur_matches_cv2_medianblur() {
    let mut scratch = smooth::MedianScratch::default();
    let mut dst = Plane::default();
    for c in checks("median_blur", 35) {
        smooth::median_blur(&input(&c), &mut dst, usize_param(&c, "ksize"), &mut scratch);
        assert_same(&dst, &load_gray(c["expected"].as_str().unwrap()), &c);
    }
}

// ---- bilateral ----

#[test]
fn bilateral_filter_matches_opencv_own_code() {
    let mut scratch = smooth::BilateralScratch::default();
    let mut dst = Plane::default();
    let all = checks("bilateral_filter", 60);
    assert!(all.iter().any(|c| c["ipp_same"] == true && usize_param(c, "d") >= 6));
    for c in all {
        let (d, sc, ss) = (
            usize_param(&c, "d"),
            f64_param(&c, "sigma_color"),
            f64_param(&c, "sigma_space"),
        );
        smooth::bilateral_filter(&input(&c), &mut dst, d, sc, ss, &mut scratch);
        assert_same(&dst, &load_gray(c["expected"].as_str().unwrap()), &c);
    }
}

/// What OpenCV's default (IPP) path gives for `d ≤ 5`: never more than one
/// grey level away from OpenCV's own code (and so from ours), on a minority
/// of the pixels. Prints the share per check.
#[test]
fn bilateral_ipp_path_is_within_one_level() {
    let mut scratch = smooth::BilateralScratch::default();
    let mut dst = Plane::default();
    let ipp: Vec<Value> = checks("bilateral_filter", 60)
        .into_iter()
        .filter(|c| c["ipp_same"] == false)
        .collect();
    assert!(ipp.len() >= 10, "IPP cases: {}", ipp.len());
    let (mut differ, mut total) = (0usize, 0usize);
    for c in &ipp {
        let (d, sc, ss) = (
            usize_param(c, "d"),
            f64_param(c, "sigma_color"),
            f64_param(c, "sigma_space"),
        );
        assert!(d <= 5);
        smooth::bilateral_filter(&input(c), &mut dst, d, sc, ss, &mut scratch);
        let want = load_gray(c["expected_ipp"].as_str().unwrap());
        let n = dst
            .data()
            .iter()
            .zip(want.data())
            .filter(|(a, b)| {
                assert!(a.abs_diff(**b) <= 1, "{}: IPP differs by more than 1", c["input"]);
                a != b
            })
            .count();
        differ += n;
        total += want.data().len();
        eprintln!(
            "{} d={d}: {n} of {} pixels differ by 1 from IPP",
            c["case"],
            want.data().len()
        );
    }
    eprintln!("IPP (d ≤ 5) vs OpenCV's own code: {differ} of {total} pixels differ by 1");
    assert!(differ * 2 < total, "IPP differs on most pixels");
}

// ---- max entropy ----

#[test]
fn max_entropy_matches_the_model_and_the_textbook_maximum() {
    for c in checks("max_entropy_threshold", 30) {
        let src = input(&c);
        let t = entropy::max_entropy_threshold(&src);
        assert_eq!(
            u64::from(t),
            c["expected"].as_u64().unwrap(),
            "{}: {}",
            c["input"],
            c["opencv"]
        );
        assert_eq!(ThresholdMethod::MaxEntropy.threshold(&src), t);
        let h: Vec<Option<f64>> = c["entropy"].as_array().unwrap().iter().map(Value::as_f64).collect();
        let best = h.iter().flatten().copied().fold(f64::NEG_INFINITY, f64::max);
        match h.get(usize::from(t)).copied().flatten() {
            Some(ht) => assert!(
                ht >= best - 1e-12 * best.abs().max(1.0),
                "{}: H({t}) = {ht} < max {best}",
                c["input"]
            ),
            None => assert!(
                best == f64::NEG_INFINITY,
                "{}: t = {t} leaves a class empty",
                c["input"]
            ),
        }
    }
}

#[test]
fn otsu_method_is_the_otsu_kernel() {
    for c in checks("max_entropy_threshold", 30) {
        let src = input(&c);
        assert_eq!(
            ThresholdMethod::Otsu.threshold(&src),
            pipetrack_vision::kernels::threshold::otsu_threshold(&src)
        );
    }
}

// ---- the dispatcher and allocations ----

fn filters() -> Vec<SmoothFilter> {
    let mut f = SmoothFilter::BENCH_SET.to_vec();
    f.extend([
        SmoothFilter::Box { ksize: 17 },
        SmoothFilter::Median { ksize: 7 },
        SmoothFilter::Bilateral {
            d: 9,
            sigma_color: 75.0,
            sigma_space: 75.0,
        },
    ]);
    f
}

#[test]
fn smoother_applies_the_named_kernel() {
    let c = &checks("box_blur", 1)[0];
    let src = input(c);
    let mut sm = Smoother::default();
    let (mut a, mut b) = (Plane::default(), Plane::default());
    for f in filters() {
        sm.apply(&f, &src, &mut a);
        match f {
            SmoothFilter::Box { ksize } => smooth::box_blur(&src, &mut b, ksize, &mut Default::default()),
            SmoothFilter::Median { ksize } => smooth::median_blur(&src, &mut b, ksize, &mut Default::default()),
            SmoothFilter::Gaussian { ksize } => {
                pipetrack_vision::kernels::filter::gaussian_blur(&src, &mut b, ksize, 0.0, &mut Default::default())
            }
            SmoothFilter::Bilateral {
                d,
                sigma_color,
                sigma_space,
            } => smooth::bilateral_filter(&src, &mut b, d, sigma_color, sigma_space, &mut Default::default()),
        }
        assert_eq!(a, b, "{}", f.label());
    }
}

#[test]
fn steady_state_allocates_nothing() {
    let c = checks("box_blur", 1)
        .into_iter()
        .find(|c| c["case"] == "diver_640x480")
        .expect("640x480 case");
    let src = input(&c);
    let mut sm = Smoother::default();
    let mut dst = Plane::default();
    for f in filters() {
        sm.apply(&f, &src, &mut dst); // warm-up: buffers grow here
        let n = allocations_in(|| {
            for _ in 0..3 {
                sm.apply(&f, &src, &mut dst);
            }
        });
        assert_eq!(n, 0, "{} allocates in steady state", f.label());
    }
    let n = allocations_in(|| {
        let _ = entropy::max_entropy_threshold(&src);
    });
    assert_eq!(n, 0, "max entropy allocates");
}
