//! Bit-exactness of the edge kernels (`kernels::edges`, `kernels::hough`)
//! against OpenCV 5.1.0.
//!
//! The references in `tests/reference/edges/` were made once by
//! `tests/reference/make_reference_edges.py`; `manifest.json` lists every
//! case with the exact OpenCV call that produced it (its `call` field, also
//! printed on failure):
//!
//! * Sobel: `cv2.Sobel(img, cv2.CV_16S, 1, 0, ksize=3, borderType=B)` and
//!   `(0, 1)`, B = `BORDER_REPLICATE` or `BORDER_REFLECT_101`, on a 128×96
//!   photo crop and crafted inputs (noise 64×48, 1×17, 17×1, 2×40, 3×3, 2×2,
//!   1×1).
//! * Canny: `cv2.Canny(img, low, high, apertureSize=3, L2gradient=l2)` on
//!   photos (raw gray, equalised + blurred, and the binary Otsu + opening
//!   image of the paper chain; one 640×480, four smaller), crafted inputs and
//!   several threshold pairs (including `low > high`, `0, 0` and
//!   fractional thresholds), L1 and L2.
//! * Hough: `cv2.HoughLinesP(edges, rho, theta, threshold, minLineLength,
//!   maxLineGap)` on OpenCV's Canny maps above (the pipeline's `1, pi/180,
//!   60, 60, 10` on every map, and other parameter sets on the 640×480 one
//!   and a synthetic two-stripe pipe); the segments are compared as an
//!   ordered list.

use std::path::PathBuf;

use pipetrack_vision::kernels::edges::{sobel3x3, Canny, I16Plane, SobelBorder};
use pipetrack_vision::kernels::hough::{HoughParams, LineSegment, ProbabilisticHough};
use pipetrack_vision::Plane;
use serde_json::Value;

mod support;
use support::{allocations_in, reference_dir};

// ---- reference data ----

fn dir() -> PathBuf {
    reference_dir("edges")
}

fn manifest() -> Value {
    support::manifest("edges")
}

fn load_png(name: &str) -> Plane {
    let img = image::open(dir().join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    assert_eq!(img.color(), image::ColorType::L8, "{name} must be 8-bit gray");
    let img = img.into_luma8();
    let (w, h) = img.dimensions();
    Plane::from_vec(w as usize, h as usize, img.into_raw()).unwrap()
}

fn load_i16(name: &str) -> Vec<i16> {
    let bytes = std::fs::read(dir().join(name)).unwrap_or_else(|e| panic!("{name}: {e}"));
    bytes
        .chunks_exact(2)
        .map(|b| i16::from_le_bytes([b[0], b[1]]))
        .collect()
}

fn input_png(m: &Value, name: &str) -> String {
    let inputs = m["inputs"].as_array().unwrap();
    let i = inputs
        .iter()
        .find(|i| i["name"] == name)
        .unwrap_or_else(|| panic!("no input {name}"));
    i["png"].as_str().unwrap().to_string()
}

fn s<'a>(v: &'a Value, key: &str) -> &'a str {
    v[key].as_str().unwrap_or_else(|| panic!("missing {key}"))
}

fn f(v: &Value, key: &str) -> f64 {
    v[key].as_f64().unwrap_or_else(|| panic!("missing {key}"))
}

/// `(mismatches, first mismatch (x, y, ours, theirs))` of two equal-size images.
fn diff<T: PartialEq + Copy>(w: usize, ours: &[T], theirs: &[T]) -> (usize, Option<(usize, usize, T, T)>) {
    assert_eq!(ours.len(), theirs.len());
    let mut n = 0;
    let mut first = None;
    for (i, (&a, &b)) in ours.iter().zip(theirs).enumerate() {
        if a != b {
            n += 1;
            first.get_or_insert((i % w, i / w, a, b));
        }
    }
    (n, first)
}

// ---- Sobel ----

#[test]
fn sobel_matches_opencv_on_every_reference() {
    let m = manifest();
    let cases = m["sobel"].as_array().unwrap();
    assert!(cases.len() >= 16);
    let (mut gx, mut gy) = (I16Plane::default(), I16Plane::default());
    for case in cases {
        let src = load_png(&input_png(&m, s(case, "input")));
        let border = match s(case, "border") {
            "replicate" => SobelBorder::Replicate,
            "reflect101" => SobelBorder::Reflect101,
            other => panic!("unknown border {other}"),
        };
        // Reused outputs of a different size each time.
        sobel3x3(&src, &mut gx, &mut gy, border);
        assert_eq!((gx.width(), gx.height()), (src.width(), src.height()));
        for (plane, file) in [(&gx, s(case, "gx")), (&gy, s(case, "gy"))] {
            let want = load_i16(file);
            let (n, first) = diff(src.width(), plane.data(), &want);
            assert_eq!(
                n,
                0,
                "{file}: {n} values differ, first {first:?}; reference: {}",
                s(case, "call")
            );
        }
    }
}

#[test]
fn sobel_of_an_empty_plane_is_empty() {
    let (mut gx, mut gy) = (I16Plane::new(3, 3), I16Plane::new(3, 3));
    sobel3x3(&Plane::new(0, 5), &mut gx, &mut gy, SobelBorder::Replicate);
    assert!(gx.data().is_empty() && gy.data().is_empty());
    assert_eq!((gx.width(), gx.height()), (0, 5));
}

#[test]
fn sobel_reuses_its_outputs() {
    let src = load_png("rov640_gray.png");
    let (mut gx, mut gy) = (I16Plane::default(), I16Plane::default());
    sobel3x3(&src, &mut gx, &mut gy, SobelBorder::Replicate);
    let n = allocations_in(|| sobel3x3(&src, &mut gx, &mut gy, SobelBorder::Replicate));
    assert_eq!(n, 0, "sobel3x3 allocated {n} times on a warm call");
}

// ---- Canny ----

#[test]
fn canny_matches_opencv_on_every_reference() {
    let m = manifest();
    let cases = m["canny"].as_array().unwrap();
    assert!(cases.len() >= 60);
    let mut l1 = Canny::new();
    let mut l2 = Canny::with_l2_gradient(true);
    let mut dst = Plane::default();
    let mut edge_total = 0;
    for case in cases {
        let src = load_png(&input_png(&m, s(case, "input")));
        let want = load_png(s(case, "png"));
        let canny = if case["l2_gradient"].as_bool().unwrap() {
            &mut l2
        } else {
            &mut l1
        };
        canny.detect(&src, f(case, "low"), f(case, "high"), &mut dst);
        assert_eq!((dst.width(), dst.height()), (want.width(), want.height()));
        let (n, first) = diff(want.width(), dst.data(), want.data());
        assert_eq!(
            n,
            0,
            "{}: {n} pixels differ, first {first:?}; reference: {}",
            s(case, "png"),
            s(case, "call")
        );
        let edges = dst.data().iter().filter(|&&v| v != 0).count();
        assert!(dst.data().iter().all(|&v| v == 0 || v == 255));
        assert_eq!(edges as u64, case["edge_pixels"].as_u64().unwrap());
        edge_total += edges;
    }
    // The references are not trivially empty.
    assert!(edge_total > 50_000, "only {edge_total} edge pixels in all references");
}

#[test]
fn canny_natural_binary_and_tiny_inputs_are_all_covered() {
    let m = manifest();
    let kinds: Vec<String> = m["canny"]
        .as_array()
        .unwrap()
        .iter()
        .map(|c| {
            let inp = m["inputs"]
                .as_array()
                .unwrap()
                .iter()
                .find(|i| i["name"] == c["input"])
                .unwrap();
            format!("{}:{}x{}", s(inp, "kind"), inp["width"], inp["height"])
        })
        .collect();
    for want in [
        "natural:640x480",
        "natural-blurred:640x480",
        "binary:640x480",
        "crafted:1x1",
        "crafted:17x1",
    ] {
        assert!(kinds.iter().any(|k| k == want), "no Canny reference on {want}");
    }
    assert!(kinds.iter().any(|k| k == "crafted:1x17"));
}

#[test]
fn canny_swaps_thresholds_like_opencv() {
    let src = load_png("rov640_blur.png");
    let (mut a, mut b) = (Plane::default(), Plane::default());
    let mut canny = Canny::new();
    canny.detect(&src, 50.0, 150.0, &mut a);
    canny.detect(&src, 150.0, 50.0, &mut b);
    assert_eq!(a, b);
    assert!(a.data().contains(&255));
}

#[test]
fn canny_allocates_nothing_once_warm_and_handles_size_changes() {
    let big = load_png("rov640_open.png");
    let small = load_png("noise.png");
    let mut canny = Canny::new();
    let mut dst = Plane::default();
    canny.detect(&big, 50.0, 150.0, &mut dst);
    let first = dst.clone();
    let n = allocations_in(|| canny.detect(&big, 50.0, 150.0, &mut dst));
    assert_eq!(n, 0, "Canny allocated {n} times on a warm call");
    assert_eq!(dst, first);
    // A smaller frame through the same (larger) buffers, then back.
    let mut fresh = Plane::default();
    Canny::new().detect(&small, 50.0, 150.0, &mut fresh);
    let n = allocations_in(|| canny.detect(&small, 50.0, 150.0, &mut dst));
    assert_eq!(n, 0);
    assert_eq!(dst, fresh);
    canny.detect(&big, 50.0, 150.0, &mut dst);
    assert_eq!(dst, first);
}

#[test]
fn canny_of_an_empty_plane_is_empty() {
    let mut dst = Plane::new(4, 4);
    Canny::new().detect(&Plane::new(7, 0), 50.0, 150.0, &mut dst);
    assert_eq!((dst.width(), dst.height()), (7, 0));
}

// ---- Hough ----

fn hough_params(case: &Value) -> HoughParams {
    HoughParams {
        rho: f(case, "rho"),
        theta: f(case, "theta"),
        threshold: case["threshold"].as_i64().unwrap() as i32,
        min_line_length: f(case, "min_line_length"),
        max_line_gap: f(case, "max_line_gap"),
        max_lines: usize::MAX,
    }
}

fn segments(case: &Value) -> Vec<LineSegment> {
    case["segments"]
        .as_array()
        .unwrap()
        .iter()
        .map(|v| {
            let c: Vec<i32> = v
                .as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_i64().unwrap() as i32)
                .collect();
            LineSegment {
                x1: c[0],
                y1: c[1],
                x2: c[2],
                y2: c[3],
            }
        })
        .collect()
}

#[test]
fn hough_matches_opencv_on_every_reference() {
    let m = manifest();
    let cases = m["hough"].as_array().unwrap();
    assert!(cases.len() >= 25);
    let mut hough = ProbabilisticHough::new();
    let mut out = Vec::new();
    let mut total = 0;
    for case in cases {
        let edges = load_png(s(case, "edges"));
        hough.detect(&edges, &hough_params(case), &mut out);
        let want = segments(case);
        assert_eq!(
            out,
            want,
            "{}: segments differ; reference: {}",
            s(case, "edges"),
            s(case, "call")
        );
        total += want.len();
    }
    assert!(total > 200, "only {total} segments in all references");
}

#[test]
fn hough_default_params_are_the_pipelines() {
    let p = HoughParams::default();
    assert_eq!(
        (p.rho, p.threshold, p.min_line_length, p.max_line_gap),
        (1.0, 60, 60.0, 10.0)
    );
    assert_eq!(p.theta, std::f64::consts::PI / 180.0);
    assert_eq!(p.max_lines, usize::MAX);
    assert_eq!(ProbabilisticHough::new().seed(), ProbabilisticHough::DEFAULT_SEED);
}

#[test]
fn hough_max_lines_keeps_a_prefix() {
    let edges = load_png("rov640_blur.canny_20_60_l1.png");
    let mut hough = ProbabilisticHough::new();
    let mut all = Vec::new();
    hough.detect(&edges, &HoughParams::default(), &mut all);
    assert!(all.len() > 10);
    let mut some = Vec::new();
    hough.detect(
        &edges,
        &HoughParams {
            max_lines: 5,
            ..HoughParams::default()
        },
        &mut some,
    );
    assert_eq!(some, all[..5]);
    hough.detect(
        &edges,
        &HoughParams {
            max_lines: 0,
            ..HoughParams::default()
        },
        &mut some,
    );
    assert!(some.is_empty());
}

#[test]
fn hough_other_seeds_give_valid_but_different_segments() {
    let edges = load_png("rov640_blur.canny_20_60_l1.png");
    let params = HoughParams::default();
    let mut reference = Vec::new();
    ProbabilisticHough::new().detect(&edges, &params, &mut reference);
    let mut same = Vec::new();
    ProbabilisticHough::with_seed(u64::MAX).detect(&edges, &params, &mut same);
    assert_eq!(same, reference);

    let mut hough = ProbabilisticHough::with_seed(12345);
    assert_eq!(hough.seed(), 12345);
    let mut other = Vec::new();
    hough.detect(&edges, &params, &mut other);
    assert_ne!(
        other, reference,
        "a different seed should visit points in another order"
    );
    assert!(!other.is_empty());
    for s in &other {
        for (x, y) in [(s.x1, s.y1), (s.x2, s.y2)] {
            assert!(
                edges.get(x as usize, y as usize) != 0,
                "end point {x},{y} of {s:?} is not an edge"
            );
        }
        assert!(
            (s.x2 - s.x1).abs() >= 60 || (s.y2 - s.y1).abs() >= 60,
            "{s:?} is too short"
        );
    }
    // Restarting from the seed on each call: the same output twice.
    let mut again = Vec::new();
    hough.detect(&edges, &params, &mut again);
    assert_eq!(again, other);
    // set_seed back to OpenCV's.
    hough.set_seed(ProbabilisticHough::DEFAULT_SEED);
    hough.detect(&edges, &params, &mut again);
    assert_eq!(again, reference);
}

#[test]
fn hough_allocates_nothing_once_warm() {
    let edges = load_png("rov640_open.canny_50_150_l1.png");
    let mut hough = ProbabilisticHough::new();
    let mut out = Vec::new();
    hough.detect(&edges, &HoughParams::default(), &mut out);
    let first = out.clone();
    assert!(!first.is_empty());
    let n = allocations_in(|| hough.detect(&edges, &HoughParams::default(), &mut out));
    assert_eq!(n, 0, "HoughLinesP allocated {n} times on a warm call");
    assert_eq!(out, first);
}

#[test]
fn hough_on_empty_and_blank_images_finds_nothing() {
    let mut hough = ProbabilisticHough::new();
    let mut out = vec![LineSegment::default()];
    hough.detect(&Plane::new(0, 0), &HoughParams::default(), &mut out);
    assert!(out.is_empty());
    hough.detect(&Plane::new(64, 48), &HoughParams::default(), &mut out);
    assert!(out.is_empty());
}
