//! The `paper` detector: the source study's chain, stage for stage.
//!
//! gray → histogram equalisation → Gaussian 5×5 → Otsu threshold →
//! erosion then dilation (3×3) → Canny (50, 150) → probabilistic Hough
//! (ρ 1 px, θ 1°, threshold 60, minimum length 60, maximum gap 10) → the two
//! pipe edges → angle, offset and width.
//!
//! The smoothing filter and the threshold method can be swapped
//! ([`PaperParams::filter`]: box, median, Gaussian or bilateral;
//! [`PaperParams::threshold`]: Otsu or Kapur's maximum entropy) to compare
//! them in the same chain (`pipetrack bench filters` / `thresholds`); the
//! defaults are the source system's.
//!
//! Every kernel is the bit-exact counterpart of the OpenCV call the source
//! system used (see [`crate::kernels`]). The study does not say how it picks
//! the two edges from the Hough segments; this module uses the rule of the
//! OpenCV yardstick (`shared/reference/opencv_reference.py`) so that the two
//! are compared like for like: the dominant direction of the segments
//! (length-weighted 1° histogram, smoothed over ±5°), the segments within 8°
//! of it, split in two groups at the widest gap (at least 6 px) of their
//! midpoints across that direction; each group's length-weighted mean
//! position is an edge.

use std::time::Instant;

use pipetrack_common::{geometry, Detection, Frame, Segment, Stage};
use serde::{Deserialize, Serialize};

use crate::kernels::entropy::ThresholdMethod;
use crate::kernels::smooth::{SmoothFilter, Smoother};
use crate::kernels::{color, contrast, edges, hough, morphology, threshold};
use crate::Plane;

/// Parameters of the paper chain (config section `[vision.paper]`); the
/// defaults are the source system's.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PaperParams {
    /// Smoothing filter after equalisation (config: `filter = { kind =
    /// "gaussian", ksize = 5 }`; kinds `gaussian`, `box`, `median` with
    /// `ksize`, `bilateral` with `d`, `sigma_color`, `sigma_space`).
    /// Default: Gaussian 5×5.
    pub filter: SmoothFilter,
    /// How the binarisation threshold is chosen (`"otsu"`, the default, or
    /// `"max_entropy"`).
    pub threshold: ThresholdMethod,
    /// Canny's low and high thresholds.
    pub canny_low: f64,
    pub canny_high: f64,
    /// Hough accumulator threshold (votes).
    pub hough_threshold: i32,
    /// Shortest segment kept: its x or y extent, pixels.
    pub min_line_length: f64,
    /// Longest gap bridged along a segment, pixels.
    pub max_line_gap: f64,
    /// Segments within this angle of the dominant direction form the edges, degrees.
    pub direction_tolerance_deg: f64,
    /// Smallest gap between the two edge groups, pixels.
    pub min_edge_gap_px: f64,
}

impl Default for PaperParams {
    fn default() -> Self {
        Self {
            filter: SmoothFilter::Gaussian { ksize: 5 },
            threshold: ThresholdMethod::Otsu,
            canny_low: 50.0,
            canny_high: 150.0,
            hough_threshold: 60,
            min_line_length: 60.0,
            max_line_gap: 10.0,
            direction_tolerance_deg: 8.0,
            min_edge_gap_px: 6.0,
        }
    }
}

/// The paper chain and its reusable buffers.
#[derive(Debug, Default)]
pub struct PaperDetector {
    params: PaperParams,
    gray: Plane,
    equalized: Plane,
    blurred: Plane,
    binary: Plane,
    opened: Plane,
    scratch: Plane,
    edges: Plane,
    smoother: Smoother,
    canny: edges::Canny,
    hough: hough::ProbabilisticHough,
    segments: Vec<hough::LineSegment>,
    picked: Vec<(f64, f64, f64)>,
}

impl PaperDetector {
    /// A detector with the given parameters.
    pub fn new(params: PaperParams) -> Self {
        Self {
            params,
            ..Default::default()
        }
    }

    /// The Hough segments of the last frame (for overlays and comparisons).
    pub fn segments(&self) -> &[hough::LineSegment] {
        &self.segments
    }

    /// Runs the chain on `frame`. Deterministic; buffers are reused.
    pub fn detect(&mut self, frame: &Frame) -> Detection {
        let mut det = Detection {
            seq: frame.meta().seq,
            timestamp_ns: frame.meta().timestamp_ns,
            width: frame.meta().width,
            height: frame.meta().height,
            ..Default::default()
        };
        let p = &self.params;
        let mut clock = Instant::now();
        let mut lap = |det: &mut Detection, stage: Stage| {
            let now = Instant::now();
            det.timings.add(stage, (now - clock).as_secs_f32() * 1e6);
            clock = now;
        };
        color::to_gray_frame(frame, &mut self.gray);
        lap(&mut det, Stage::Gray);
        contrast::equalize_hist(&self.gray, &mut self.equalized);
        lap(&mut det, Stage::Equalize);
        self.smoother.apply(&p.filter, &self.equalized, &mut self.blurred);
        lap(&mut det, Stage::Smooth);
        let t = p.threshold.threshold(&self.blurred);
        threshold::binarize(&self.blurred, t, &mut self.binary);
        lap(&mut det, Stage::Threshold);
        morphology::open3x3(&self.binary, &mut self.opened, &mut self.scratch);
        lap(&mut det, Stage::Morphology);
        self.canny
            .detect(&self.opened, p.canny_low, p.canny_high, &mut self.edges);
        lap(&mut det, Stage::Edges);
        let hp = hough::HoughParams {
            threshold: p.hough_threshold,
            min_line_length: p.min_line_length,
            max_line_gap: p.max_line_gap,
            ..Default::default()
        };
        self.hough.detect(&self.edges, &hp, &mut self.segments);
        lap(&mut det, Stage::Lines);
        if let Some((m, e)) = pick_edges(
            &self.segments,
            frame.width(),
            frame.height(),
            &self.params,
            &mut self.picked,
        ) {
            det.found = true;
            det.angle_deg = m.angle_deg as f32;
            det.offset_px = m.offset_px as f32;
            det.width_px = m.width_px as f32;
            det.edges = [Segment::from_array(e[0]), Segment::from_array(e[1])];
            det.confidence = 1.0;
        }
        lap(&mut det, Stage::Pick);
        det
    }
}

/// The two pipe edges from Hough segments (rule in the module doc).
///
/// Returns the measurement and the two edge lines, clipped to the image;
/// `None` when fewer than two segments agree on a direction or no gap of at
/// least `min_edge_gap_px` separates them. `work` is scratch space.
pub fn pick_edges(
    segments: &[hough::LineSegment],
    width: usize,
    height: usize,
    p: &PaperParams,
    work: &mut Vec<(f64, f64, f64)>,
) -> Option<(geometry::PipeMeasure, [[f64; 4]; 2])> {
    let seg_angle = |s: &hough::LineSegment| geometry::angle_of_direction((s.x2 - s.x1) as f64, (s.y2 - s.y1) as f64);
    let seg_len = |s: &hough::LineSegment| ((s.x2 - s.x1) as f64).hypot((s.y2 - s.y1) as f64);
    let mut bins = [0f64; 180];
    for s in segments {
        let b = (seg_angle(s).round() as i64).rem_euclid(180) as usize;
        bins[b] += seg_len(s);
    }
    // Circular ±5° box smoothing; the first maximum wins ties.
    let mut peak = 0usize;
    let mut best = f64::MIN;
    for b in 0..180 {
        let v: f64 = (-5i64..=5).map(|k| bins[(b as i64 + k).rem_euclid(180) as usize]).sum();
        if v > best {
            best = v;
            peak = b;
        }
    }
    let peak = peak as f64;
    // Keep the segments near the peak: (offset across, weight, angle diff).
    let (cx, cy) = geometry::image_centre(width, height);
    work.clear();
    let (mut wsum, mut dsum) = (0.0, 0.0);
    for s in segments {
        let diff = geometry::angle_diff_deg(seg_angle(s), peak);
        if diff.abs() <= p.direction_tolerance_deg {
            let len = seg_len(s);
            wsum += len;
            dsum += diff * len;
            work.push(((s.x1 + s.x2) as f64 / 2.0 - cx, (s.y1 + s.y2) as f64 / 2.0 - cy, len));
        }
    }
    if work.len() < 2 {
        return None;
    }
    let angle = geometry::normalize_angle_deg(peak + dsum / wsum);
    let (dx, dy) = geometry::axis_direction(angle);
    let (nx, ny) = (-dy, dx);
    for m in work.iter_mut() {
        m.0 = m.0 * nx + m.1 * ny; // offset across the direction
        m.1 = m.2;
    }
    work.sort_unstable_by(|a, b| a.0.total_cmp(&b.0));
    let (mut cut, mut gap) = (0usize, f64::MIN);
    for i in 1..work.len() {
        let g = work[i].0 - work[i - 1].0;
        if g > gap {
            gap = g;
            cut = i;
        }
    }
    if gap < p.min_edge_gap_px {
        return None;
    }
    let mean = |part: &[(f64, f64, f64)]| {
        let w: f64 = part.iter().map(|m| m.1).sum();
        part.iter().map(|m| m.0 * m.1).sum::<f64>() / w
    };
    let (s_left, s_right) = (mean(&work[..cut]), mean(&work[cut..]));
    let line = |s: f64| -> [f64; 4] {
        let (px, py) = (cx + s * nx, cy + s * ny);
        geometry::clip_line(px, py, dx, dy, width, height).unwrap_or([px, py, px + dx, py + dy])
    };
    let edges = [line(s_left), line(s_right)];
    let s_axis = (s_left + s_right) / 2.0;
    if dy.abs() < 1e-9 {
        return None;
    }
    // Axis point centre + s·n; its crossing with the middle row.
    let x_mid = s_axis * nx + (0.0 - s_axis * ny) * dx / dy;
    Some((
        geometry::PipeMeasure {
            angle_deg: angle,
            offset_px: x_mid,
            width_px: s_right - s_left,
        },
        edges,
    ))
}
