//! Exact ground truth of a rendered frame, from the pipe's geometry.

use pipetrack_common::geometry::{angle_of_direction, image_centre, measure_from_edges};
use serde::{Deserialize, Serialize};

use super::pipe::{burial_weight, occluder_at, Band};
use super::scene::{Occluder, PipeSpec};

/// What is true about a synthetic frame, in the `pipetrack_common::geometry`
/// convention.
///
/// Rules:
/// - `pipe_present`: the spec has a pipe and at least one pixel centre lies
///   inside its band (buried and occluded parts count).
/// - `edges`: the tangent lines of the band's two edge curves at the points
///   where each edge crosses the middle row y = (H−1)/2, as 100-px segments
///   centred on those points ([x1, y1, x2, y2], top end first), left edge
///   first. `Some` only when the centreline crosses the middle row inside the
///   image (0 ≤ x ≤ W−1) and both edges cross it.
/// - `angle_deg`, `offset_px`, `width_px`: exactly
///   `geometry::measure_from_edges(edges)` — the mean edge direction, the
///   midpoint of the edges' middle-row crossings minus the centre column, and
///   the chord between them × cos(angle). For a straight untapered pipe this
///   is its axis and width; for a tapered or curved pipe it is the local
///   tangent and position at the middle row (the midpoint of the band's
///   middle-row chord).
/// - when the pipe is present but `edges` is `None`: `angle_deg` is the
///   centreline tangent at the in-image centreline point nearest the middle
///   row (NaN if the centreline never enters the image), `offset_px` and
///   `width_px` are NaN. With no pipe all three are NaN.
/// - `visible_fraction`: of the centreline's arc length inside the image
///   (sampled every 0.5 px of the axis parameter), the fraction where the
///   burial weight is below 0.5 and no occluder covers the point by 0.5 or
///   more; when the centreline never enters the image, the mask's pixel count
///   over the band's. 0 with no pipe.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Truth {
    /// A pipe is in view.
    pub pipe_present: bool,
    /// Axis angle at the middle row, degrees, (−90, 90].
    pub angle_deg: f64,
    /// Axis offset from the centre column on the middle row, px (+ right).
    pub offset_px: f64,
    /// Width across the axis at the middle row, px.
    pub width_px: f64,
    /// Fraction of the pipe's length in view that is unburied and unoccluded.
    pub visible_fraction: f64,
    /// The two true edge lines near the middle row.
    pub edges: Option<[[f64; 4]; 2]>,
}

impl Truth {
    /// The truth of a frame without a pipe.
    pub fn none() -> Self {
        Truth {
            pipe_present: false,
            angle_deg: f64::NAN,
            offset_px: f64::NAN,
            width_px: f64::NAN,
            visible_fraction: 0.0,
            edges: None,
        }
    }
}

/// Finds the roots of `g` on [lo, hi] by sampling every `step` and bisecting
/// each sign change (60 halvings). Exact zeros at samples count once.
fn roots(g: impl Fn(f64) -> f64, lo: f64, hi: f64, step: f64, out: &mut Vec<f64>) {
    out.clear();
    let n = ((hi - lo) / step).ceil() as usize;
    let mut a = lo;
    let mut ga = g(a);
    for i in 1..=n {
        let b = (lo + i as f64 * step).min(hi);
        let gb = g(b);
        if ga == 0.0 {
            out.push(a);
        } else if ga * gb < 0.0 {
            let (mut l, mut r, mut gl) = (a, b, ga);
            for _ in 0..60 {
                let m = 0.5 * (l + r);
                let gm = g(m);
                if gl * gm <= 0.0 {
                    r = m;
                } else {
                    l = m;
                    gl = gm;
                }
            }
            out.push(0.5 * (l + r));
        }
        a = b;
        ga = gb;
    }
    if ga == 0.0 {
        out.push(a);
    }
}

/// Computes the truth of a pipe (module rules above). `band_px` and
/// `mask_px` are the renderer's counts of pixel centres inside the band and
/// of mask pixels.
pub(crate) fn pipe_truth(
    p: &PipeSpec,
    occluders: &[Occluder],
    width: usize,
    height: usize,
    band_px: usize,
    mask_px: usize,
) -> Truth {
    if band_px == 0 {
        return Truth::none();
    }
    let band = Band::of_pipe(p);
    let (cx, cy) = image_centre(width, height);
    let (xmax, ymax) = (width as f64 - 1.0, height as f64 - 1.0);
    // Anchor's own s, and a search range wide enough to cover the image.
    let (sa, _) = band.local(cx, cy);
    let span = 2.0 * (width + height) as f64;
    let (lo, hi) = (sa - span, sa + span);
    let centre = |s: f64| band.point(s, band.centre_l(s));
    let tangent = |f: &dyn Fn(f64) -> [f64; 2], s: f64| {
        let (a, b) = (f(s - 0.01), f(s + 0.01));
        (b[0] - a[0], b[1] - a[1])
    };

    // Visible length along the centreline.
    let (mut seen, mut visible) = (0.0f64, 0.0f64);
    let mut nearest: Option<(f64, f64)> = None; // (|y − cy|, s)
    let step = 0.5;
    let mut s = lo;
    while s <= hi {
        let c = centre(s);
        if (0.0..=xmax).contains(&c[0]) && (0.0..=ymax).contains(&c[1]) {
            let m = band.k * s;
            let wlen = step * (1.0 + m * m).sqrt();
            seen += wlen;
            let buried = burial_weight(&p.burial, s as f32, 0.0) >= 0.5;
            let hidden = occluders.iter().any(|o| occluder_at(o, c[0], c[1]).0 >= 0.5);
            if !buried && !hidden {
                visible += wlen;
            }
            let d = (c[1] - cy).abs();
            if nearest.is_none_or(|(bd, _)| d < bd) {
                nearest = Some((d, s));
            }
        }
        s += step;
    }
    let visible_fraction = if seen > 0.0 {
        visible / seen
    } else {
        mask_px as f64 / band_px as f64
    };

    let mut truth = Truth {
        pipe_present: true,
        visible_fraction,
        ..Truth::none()
    };
    let centre_dyn: &dyn Fn(f64) -> [f64; 2] = &centre;
    if let Some((_, s)) = nearest {
        let (dx, dy) = tangent(centre_dyn, s);
        truth.angle_deg = angle_of_direction(dx, dy);
    }

    // The centreline's middle-row crossing inside the image nearest the
    // centre column.
    let mut rs = Vec::new();
    roots(|s| centre(s)[1] - cy, lo, hi, 1.0, &mut rs);
    let sc = rs
        .iter()
        .copied()
        .filter(|&s| (0.0..=xmax).contains(&centre(s)[0]))
        .min_by(|a, b| (centre(*a)[0] - cx).abs().total_cmp(&(centre(*b)[0] - cx).abs()));
    let Some(sc) = sc else {
        return truth;
    };
    let mut edges = [[0.0; 4]; 2];
    for (i, side) in [-1.0, 1.0].into_iter().enumerate() {
        let edge = |s: f64| band.point(s, band.edge_l(s, side));
        roots(|s| edge(s)[1] - cy, lo, hi, 1.0, &mut rs);
        let Some(se) = rs
            .iter()
            .copied()
            .min_by(|a, b| (a - sc).abs().total_cmp(&(b - sc).abs()))
        else {
            return truth;
        };
        let pnt = edge(se);
        let edge_dyn: &dyn Fn(f64) -> [f64; 2] = &edge;
        let (mut dx, mut dy) = tangent(edge_dyn, se);
        let len = dx.hypot(dy);
        if len < 1e-12 {
            return truth;
        }
        if dy > 0.0 {
            dx = -dx;
            dy = -dy;
        }
        let (ux, uy) = (dx / len * 50.0, dy / len * 50.0);
        edges[i] = [pnt[0] + ux, pnt[1] + uy, pnt[0] - ux, pnt[1] - uy];
    }
    // Left edge first (smaller middle-row crossing).
    let xmid = |e: &[f64; 4]| 0.5 * (e[0] + e[2]);
    if xmid(&edges[0]) > xmid(&edges[1]) {
        edges.swap(0, 1);
    }
    if let Some(m) = measure_from_edges(edges[0], edges[1], width, height) {
        truth.angle_deg = m.angle_deg;
        truth.offset_px = m.offset_px;
        truth.width_px = m.width_px;
        truth.edges = Some(edges);
    }
    truth
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn roots_find_all_sign_changes() {
        let mut r = Vec::new();
        roots(|s| (s - 1.25) * (s + 3.5), -10.0, 10.0, 1.0, &mut r);
        assert_eq!(r.len(), 2);
        assert!((r[0] + 3.5).abs() < 1e-9 && (r[1] - 1.25).abs() < 1e-9);
    }
}
