//! Bit-exactness of the basic kernels (`kernels::{color, contrast, filter,
//! threshold, morphology}`) against OpenCV 5.1.0, and their no-allocation
//! promise.
//!
//! The references in `tests/reference/basic/` were made once by
//! `tests/reference/make_reference_basic.py`. `manifest.json` lists every
//! check: kernel, input PNG, parameters, expected PNG (or value) and the
//! exact OpenCV call that produced it (its `opencv` field, printed on
//! failure). Inputs: three photos from `data/real/` shrunk to ≤ 320×240, one
//! resized to 640×480 (chain outputs only), and crafted images (noise 37×23,
//! constant 16×12, two-level 20×10, 1×1, 2×3, 5×1, gradient 64×48).
//!
//! The OpenCV calls, per kernel:
//! * `to_gray` — `cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)`, and
//!   `cv2.COLOR_RGB2GRAY` on the same bytes for [`PixelFormat::Rgb8`];
//! * `equalize_hist` — `cv2.equalizeHist(gray)`;
//! * `Clahe` — `cv2.createCLAHE(clipLimit=2.0, tileGridSize=(8, 8))` and
//!   `(40.0, (4, 3))`, `.apply(gray)`;
//! * `gaussian_blur` — `cv2.GaussianBlur(img, (k, k), s)` for `(3, 0)`,
//!   `(5, 0)`, `(7, 1.5)`, `(0, 2.0)`;
//! * `otsu_threshold` / `binarize` — `cv2.threshold(img, 0, 255,
//!   cv2.THRESH_BINARY + cv2.THRESH_OTSU)` (value and image);
//! * `erode3x3` / `dilate3x3` / `open3x3` — `cv2.erode` / `cv2.dilate` with
//!   `np.ones((3, 3), np.uint8)`, and dilate∘erode.
//!
//! Every comparison is pixel for pixel; no tolerance is used anywhere.

use std::path::PathBuf;

use pipetrack_common::{FrameBuf, PixelFormat};
use pipetrack_vision::kernels::{color, contrast, filter, morphology, threshold};
use pipetrack_vision::Plane;
use serde_json::Value;

mod support;
use support::{allocations_in, reference_dir};

// ---- reference data ----

fn dir() -> PathBuf {
    reference_dir("basic")
}

fn manifest() -> Value {
    support::manifest("basic")
}

/// The checks of one kernel; fails when there are fewer than `min`.
fn checks(kernel: &str, min: usize) -> Vec<Value> {
    let all = manifest()["checks"].as_array().expect("checks").clone();
    let mine: Vec<Value> = all.into_iter().filter(|c| c["kernel"] == kernel).collect();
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

/// A `*_bgr.png` as BGR bytes (PNG stores them as RGB), with its size.
fn load_bgr(name: &str) -> (Vec<u8>, usize, usize) {
    let img = image::open(dir().join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(img.color(), image::ColorType::Rgb8, "{name} must be 8-bit RGB");
    let rgb = img.into_rgb8();
    let (w, h) = (rgb.width() as usize, rgb.height() as usize);
    let mut data = rgb.into_raw();
    for px in data.chunks_exact_mut(3) {
        px.swap(0, 2);
    }
    (data, w, h)
}

/// Asserts pixel-for-pixel equality, naming the first difference.
fn assert_same(got: &Plane, want: &Plane, check: &Value) {
    let what = format!(
        "{} on {} (reference: {})",
        check["kernel"], check["input"], check["opencv"]
    );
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

fn param<'a>(c: &'a Value, key: &str) -> &'a Value {
    &c["params"][key]
}

// ---- color ----

#[test]
fn to_gray_bgr_matches_cvtcolor_bgr2gray() {
    let mut dst = Plane::default();
    for c in checks("to_gray_bgr", 10) {
        let (bgr, w, h) = load_bgr(c["input"].as_str().unwrap());
        let want = load_gray(c["expected"].as_str().unwrap());
        color::to_gray(&bgr, w, h, w * 3, PixelFormat::Bgr8, &mut dst);
        assert_same(&dst, &want, &c);
        // The same pixels as an RGB frame (channels swapped) give the same gray.
        let mut rgb = bgr.clone();
        for px in rgb.chunks_exact_mut(3) {
            px.swap(0, 2);
        }
        let frame = FrameBuf::from_vec(w as u32, h as u32, PixelFormat::Rgb8, rgb).unwrap();
        color::to_gray_frame(&frame.view(), &mut dst);
        assert_same(&dst, &want, &c);
    }
}

#[test]
fn to_gray_rgb_matches_cvtcolor_rgb2gray() {
    let mut dst = Plane::default();
    for c in checks("to_gray_rgb", 9) {
        let (bgr, w, h) = load_bgr(c["input"].as_str().unwrap());
        let want = load_gray(c["expected"].as_str().unwrap());
        color::to_gray(&bgr, w, h, w * 3, PixelFormat::Rgb8, &mut dst);
        assert_same(&dst, &want, &c);
    }
}

#[test]
fn to_gray_honours_stride_padding() {
    let c = &checks("to_gray_bgr", 1)[0];
    let (bgr, w, h) = load_bgr(c["input"].as_str().unwrap());
    let want = load_gray(c["expected"].as_str().unwrap());
    let stride = w * 3 + 13;
    let mut padded = vec![0xAAu8; stride * h];
    for y in 0..h {
        padded[y * stride..y * stride + w * 3].copy_from_slice(&bgr[y * w * 3..(y + 1) * w * 3]);
    }
    let mut dst = Plane::default();
    color::to_gray(&padded, w, h, stride, PixelFormat::Bgr8, &mut dst);
    assert_same(&dst, &want, c);
}

// ---- contrast ----

#[test]
fn equalize_hist_matches_cv2_equalizehist() {
    let mut dst = Plane::default();
    for c in checks("equalize_hist", 10) {
        let src = load_gray(c["input"].as_str().unwrap());
        contrast::equalize_hist(&src, &mut dst);
        assert_same(&dst, &load_gray(c["expected"].as_str().unwrap()), &c);
    }
}

#[test]
fn equalize_hist_constant_and_two_level_cases() {
    // The crafted constant and two-level images are among the references;
    // make sure they really are constant / two-level, so the special cases
    // are exercised.
    let levels = |name: &str| {
        let h = threshold::histogram(&load_gray(name));
        h.iter().filter(|&&n| n > 0).count()
    };
    assert_eq!(levels("constant16x12_gray.png"), 1);
    assert_eq!(levels("twolevel20x10_gray.png"), 2);
    assert_eq!(levels("tiny1x1_gray.png"), 1);
    let eq = load_gray("twolevel20x10_equalize.png");
    assert!(eq.data().iter().all(|&v| v == 0 || v == 255));
}

#[test]
fn clahe_matches_cv2_createclahe_apply() {
    let mut dst = Plane::default();
    let all = checks("clahe", 20);
    for c in all {
        let p = &c["params"];
        let mut clahe = contrast::Clahe::new(
            p["clip_limit"].as_f64().unwrap(),
            p["tiles_x"].as_u64().unwrap() as usize,
            p["tiles_y"].as_u64().unwrap() as usize,
        );
        let src = load_gray(c["input"].as_str().unwrap());
        clahe.apply(&src, &mut dst);
        assert_same(&dst, &load_gray(c["expected"].as_str().unwrap()), &c);
    }
}

// ---- filter ----

#[test]
fn gaussian_blur_matches_cv2_gaussianblur() {
    let mut dst = Plane::default();
    let mut scratch = filter::GaussianScratch::default();
    let mut seen = std::collections::BTreeSet::new();
    for c in checks("gaussian_blur", 40) {
        let k = param(&c, "ksize").as_u64().unwrap() as usize;
        let s = param(&c, "sigma").as_f64().unwrap();
        seen.insert(format!("{k}/{s}"));
        let src = load_gray(c["input"].as_str().unwrap());
        filter::gaussian_blur(&src, &mut dst, k, s, &mut scratch);
        assert_same(&dst, &load_gray(c["expected"].as_str().unwrap()), &c);
    }
    // 3×3 and 5×5 with sigma 0, plus the two sigma > 0 kernels.
    assert_eq!(seen.len(), 4, "{seen:?}");
}

// ---- threshold ----

/// Otsu. The installed OpenCV computes the value with Intel IPP
/// (`ippiComputeThreshold_Otsu_8u_C1R`, closed source) unless IPP is turned
/// off, in which case it runs its own `f64` code, which
/// [`threshold::otsu_threshold`] reproduces operation for operation. The two
/// agree except when several different splits have *exactly* the same
/// between-class variance (`exact_ties` in the manifest, found with rational
/// arithmetic); then each picks a tied split by its own rounding noise. So:
/// * always: ours == `cv2.threshold` with `cv2.ipp.setUseIPP(False)`;
/// * no exact tie: ours == default `cv2.threshold` (with IPP);
/// * exact tie: both ours and IPP's are among the tied splits.
#[test]
fn otsu_threshold_matches_cv2_threshold_otsu() {
    let (mut plain, mut tied) = (0, 0);
    for c in checks("otsu_threshold", 25) {
        let src = load_gray(c["input"].as_str().unwrap());
        let ours = u64::from(threshold::otsu_threshold(&src));
        let ipp = c["expected"].as_u64().unwrap();
        let own = c["expected_ipp_off"].as_u64().unwrap();
        let ties: Vec<u64> = c["exact_ties"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_u64().unwrap())
            .collect();
        assert_eq!(ours, own, "{}: vs {}", c["input"], c["opencv_ipp_off"]);
        if ties.is_empty() {
            assert_eq!(ours, ipp, "{}: vs {}", c["input"], c["opencv"]);
            plain += 1;
        } else {
            assert!(
                ties.contains(&ours) && ties.contains(&ipp),
                "{}: {ours}/{ipp} not in {ties:?}",
                c["input"]
            );
            tied += 1;
        }
    }
    // Real photos and crafted images without ties, and the crafted ties.
    assert!(plain >= 20 && tied >= 8, "{plain} plain, {tied} tied checks");
}

#[test]
fn binarize_matches_cv2_threshold_binary() {
    let mut dst = Plane::default();
    for c in checks("binarize", 10) {
        let src = load_gray(c["input"].as_str().unwrap());
        let t = param(&c, "thresh").as_u64().unwrap() as u8;
        threshold::binarize(&src, t, &mut dst);
        assert_same(&dst, &load_gray(c["expected"].as_str().unwrap()), &c);
    }
}

// ---- morphology ----

#[test]
fn erode_dilate_match_cv2() {
    let mut dst = Plane::default();
    for c in checks("erode3x3", 10) {
        morphology::erode3x3(&load_gray(c["input"].as_str().unwrap()), &mut dst);
        assert_same(&dst, &load_gray(c["expected"].as_str().unwrap()), &c);
    }
    for c in checks("dilate3x3", 10) {
        morphology::dilate3x3(&load_gray(c["input"].as_str().unwrap()), &mut dst);
        assert_same(&dst, &load_gray(c["expected"].as_str().unwrap()), &c);
    }
}

#[test]
fn open3x3_matches_cv2_dilate_of_erode() {
    let (mut dst, mut scratch) = (Plane::default(), Plane::default());
    for c in checks("open3x3", 20) {
        morphology::open3x3(&load_gray(c["input"].as_str().unwrap()), &mut dst, &mut scratch);
        assert_same(&dst, &load_gray(c["expected"].as_str().unwrap()), &c);
    }
}

// ---- the paper chain, end to end on the 640×480 frame ----

#[test]
fn chain_on_640x480_matches_opencv_stage_by_stage() {
    let case = "diver_640x480";
    let (bgr, w, h) = load_bgr(&format!("{case}_bgr.png"));
    assert_eq!((w, h), (640, 480));
    let mine = |k: &str| checks(k, 1).into_iter().find(|c| c["case"] == case).unwrap();
    let (mut gray, mut eq, mut blur, mut bin, mut opened, mut tmp) = Default::default();
    let mut gs = filter::GaussianScratch::default();
    color::to_gray(&bgr, w, h, w * 3, PixelFormat::Bgr8, &mut gray);
    assert_same(&gray, &load_gray(&format!("{case}_gray.png")), &mine("to_gray_bgr"));
    contrast::equalize_hist(&gray, &mut eq);
    assert_same(&eq, &load_gray(&format!("{case}_equalize.png")), &mine("equalize_hist"));
    filter::gaussian_blur(&eq, &mut blur, 5, 0.0, &mut gs);
    assert_same(
        &blur,
        &load_gray(&format!("{case}_equalize_gauss5.png")),
        &mine("gaussian_blur"),
    );
    let t = threshold::otsu_threshold(&blur);
    assert_eq!(u64::from(t), mine("otsu_threshold")["expected"].as_u64().unwrap());
    threshold::binarize(&blur, t, &mut bin);
    assert_same(&bin, &load_gray(&format!("{case}_chain_binary.png")), &mine("binarize"));
    morphology::open3x3(&bin, &mut opened, &mut tmp);
    assert_same(&opened, &load_gray(&format!("{case}_chain_open.png")), &mine("open3x3"));
}

// ---- no allocation in steady state ----

#[test]
fn kernels_do_not_allocate_once_buffers_are_sized() {
    let (bgr, w, h) = load_bgr("diver_640x480_bgr.png");
    let (mut gray, mut eq, mut blur, mut bin, mut opened, mut tmp, mut cl) = Default::default();
    let mut gs = filter::GaussianScratch::default();
    let mut clahe = contrast::Clahe::new(2.0, 8, 8);
    let mut run = || {
        color::to_gray(&bgr, w, h, w * 3, PixelFormat::Bgr8, &mut gray);
        contrast::equalize_hist(&gray, &mut eq);
        clahe.apply(&gray, &mut cl);
        filter::gaussian_blur(&eq, &mut blur, 5, 0.0, &mut gs);
        let t = threshold::otsu_threshold(&blur);
        threshold::binarize(&blur, t, &mut bin);
        morphology::erode3x3(&bin, &mut tmp);
        morphology::dilate3x3(&bin, &mut tmp);
        morphology::open3x3(&bin, &mut opened, &mut tmp);
    };
    run();
    assert_eq!(allocations_in(&mut run), 0);
    // A smaller frame reuses the same buffers, and a non-multiple-of-8 size
    // makes CLAHE use its extended plane.
    let small = Plane::from_vec(101, 37, (0..101 * 37).map(|i| (i * 31 % 251) as u8).collect()).unwrap();
    let mut run_small = || {
        clahe.apply(&small, &mut cl);
        filter::gaussian_blur(&small, &mut blur, 5, 0.0, &mut gs);
    };
    run_small();
    assert_eq!(allocations_in(&mut run_small), 0);
}
