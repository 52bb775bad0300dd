//! The water and optics model, reusable on any linear image with a per-pixel
//! range map (the simulator's ray caster will supply both).
//!
//! For each pixel with scene radiance `J` (linear RGB albedo × local shading),
//! range `r` (m) and channel attenuation `β_c` (m⁻¹), [`apply_water`] computes
//!
//! ```text
//! E      = (ambient + lamp · beam(x, y)) · caustics(x, y)      illumination
//! D_c    = J_c · E · exp(−β_c r)                                direct light
//! D_c'   = (1 − mix) · D_c + mix · blur(D_c)                    forward scatter
//! I_c    = D_c' + backscatter · veil_c · (1 − exp(−β_c r))      + veiling light
//! ```
//!
//! `beam` is a Gaussian spot (the vignetting of an artificial light),
//! `caustics` a moving network of bright lines (Voronoi cell borders), `blur` two passes of a box filter of
//! radius `blur_px` in x and y (clamped borders). Red is attenuated first
//! with Jerlov-like coefficients, so distant parts (the top of a forward-down
//! view) turn blue-green and fade into the veiling light.

use super::math::{fast_exp, sin_turns};
use super::rng::hash32;
use super::scene::{CameraSpec, WaterSpec};

/// A planar linear-RGB float image: `planes[c][y·width + x]`.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LinearRgb {
    /// Width, px.
    pub width: usize,
    /// Height, px.
    pub height: usize,
    /// Red, green and blue planes, row-major, `width·height` each.
    pub planes: [Vec<f32>; 3],
}

impl LinearRgb {
    /// A black `width`×`height` image.
    pub fn new(width: usize, height: usize) -> Self {
        let mut img = LinearRgb::default();
        img.resize(width, height);
        img
    }

    /// Changes the size (contents unspecified afterwards); allocates only when
    /// the pixel count grows beyond the capacity.
    pub fn resize(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        for p in &mut self.planes {
            p.resize(width * height, 0.0);
        }
    }

    /// Copies another image's size and pixels (reusing the allocation).
    pub fn copy_from(&mut self, other: &LinearRgb) {
        self.resize(other.width, other.height);
        for (d, s) in self.planes.iter_mut().zip(&other.planes) {
            d.copy_from_slice(s);
        }
    }
}

/// Fills `out` (resized to `width·height`) with the distance in metres from
/// the camera to the flat floor along each pixel's ray.
///
/// Model: a pinhole camera with the focal length `f = (width/2)/tan(hfov/2)`
/// px, principal point at the image centre, tilted down by `pitch_deg` below
/// the horizontal, `altitude_m` above the floor. The ray through (x, y) has
/// the downward component `(f·sin p + (y − cy)·cos p)/‖(x − cx, y − cy, f)‖`;
/// the range is `altitude / downward` when that is above 0.02, and
/// `altitude / 0.02` (a far floor near the horizon) otherwise.
pub fn range_map(cam: &CameraSpec, width: usize, height: usize, out: &mut Vec<f32>) {
    out.clear();
    out.resize(width * height, 0.0);
    let f = (width as f64 / 2.0) / (cam.hfov_deg as f64 / 2.0).to_radians().tan();
    let (sp, cp) = (cam.pitch_deg as f64).to_radians().sin_cos();
    let (cx, cy) = ((width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0);
    let alt = cam.altitude_m.max(0.01) as f64;
    for (y, row) in out.chunks_exact_mut(width).enumerate() {
        let dy = y as f64 - cy;
        let num = f * sp + dy * cp;
        let q = dy * dy + f * f;
        for (x, r) in row.iter_mut().enumerate() {
            let dx = x as f64 - cx;
            let down = num / (q + dx * dx).sqrt();
            *r = (alt / down.max(0.02)) as f32;
        }
    }
}

/// Scratch buffers of [`apply_water`], reused between calls (start from
/// `WaterScratch::default()`).
#[derive(Clone, Debug, Default)]
pub struct WaterScratch {
    trans: [Vec<f32>; 3],
    tmp: Vec<f32>,
    blur: Vec<f32>,
    acc: Vec<f32>,
    col: Vec<f32>,
    rowg: Vec<f32>,
    pts: Vec<[f32; 2]>,
    caus: Vec<f32>,
}

/// Applies the water model (module docs) to `img` in place.
///
/// `range` holds the per-pixel range in metres (row-major, the image's
/// size). Borders: the blur clamps to the nearest edge pixel. Allocates only
/// when the scratch buffers are smaller than the image.
///
/// # Panics
/// If `range.len()` differs from the image's pixel count.
pub fn apply_water(water: &WaterSpec, img: &mut LinearRgb, range: &[f32], scratch: &mut WaterScratch) {
    let (w, h) = (img.width, img.height);
    let n = w * h;
    assert_eq!(range.len(), n, "range map size");
    let lt = &water.lighting;

    // Gaussian lamp beam, separable: g(x)·g(y).
    let sig = (lt.lamp_sigma.max(0.01) * w as f32) as f64;
    let bx = (w as f64 - 1.0) / 2.0 * (1.0 + 2.0 * lt.lamp_centre[0] as f64);
    let by = (h as f64 - 1.0) / 2.0 * (1.0 + 2.0 * lt.lamp_centre[1] as f64);
    scratch.col.clear();
    scratch.col.extend((0..w).map(|x| {
        let d = (x as f64 - bx) / sig;
        (-0.5 * d * d).exp() as f32
    }));
    scratch.rowg.clear();
    scratch.rowg.extend((0..h).map(|y| {
        let d = (y as f64 - by) / sig;
        (-0.5 * d * d).exp() as f32
    }));

    for t in &mut scratch.trans {
        t.clear();
        t.resize(n, 0.0);
    }
    let att = water.attenuation;
    let caus = water.caustics.as_ref();
    let w2 = match caus {
        Some(c) => {
            let gw = caustic_points(c, w, h, &mut scratch.pts);
            caustics_plane(c, w, h, &scratch.pts, gw, &mut scratch.caus)
        }
        None => 0,
    };
    for y in 0..h {
        let rs = y * w..(y + 1) * w;
        let rrow = &range[rs.clone()];
        let gy = scratch.rowg[y] * lt.lamp;
        // Illumination E for the row.
        let tmp = &mut scratch.tmp;
        tmp.clear();
        tmp.extend(scratch.col.iter().map(|&gx| lt.ambient + gy * gx));
        if caus.is_some() {
            // Bilinear from the half-resolution grid.
            let (j, fy) = (y / 2, if y % 2 == 1 { 0.5 } else { 0.0 });
            let (c0, c1) = (
                &scratch.caus[j * w2..(j + 1) * w2],
                &scratch.caus[(j + 1) * w2..(j + 2) * w2],
            );
            for (pair, i) in tmp.chunks_mut(2).zip(0..) {
                let a = c0[i] + (c1[i] - c0[i]) * fy;
                let b = c0[i + 1] + (c1[i + 1] - c0[i + 1]) * fy;
                pair[0] *= a;
                if let Some(v) = pair.get_mut(1) {
                    *v *= 0.5 * (a + b);
                }
            }
        }
        let [t0, t1, t2] = &mut scratch.trans;
        let (t0, t1, t2) = (&mut t0[rs.clone()], &mut t1[rs.clone()], &mut t2[rs.clone()]);
        for (((a, b), c), &r) in t0.iter_mut().zip(t1.iter_mut()).zip(t2.iter_mut()).zip(rrow) {
            *a = fast_exp(-att[0] * r);
            *b = fast_exp(-att[1] * r);
            *c = fast_exp(-att[2] * r);
        }
        for (p, t) in img.planes.iter_mut().zip(&scratch.trans) {
            for ((v, &tr), &e) in p[rs.clone()].iter_mut().zip(&t[rs.clone()]).zip(tmp.iter()) {
                *v *= e * tr;
            }
        }
    }

    if water.blur_px > 0 && water.blur_mix > 0.0 {
        let mix = water.blur_mix.clamp(0.0, 1.0);
        for p in &mut img.planes {
            scratch.blur.clear();
            scratch.blur.extend_from_slice(p);
            for _ in 0..2 {
                box_blur_rows(&mut scratch.blur, w, h, water.blur_px as usize, &mut scratch.tmp);
                box_blur_cols(
                    &mut scratch.blur,
                    w,
                    h,
                    water.blur_px as usize,
                    &mut scratch.tmp,
                    &mut scratch.acc,
                );
            }
            for (v, &b) in p.iter_mut().zip(&scratch.blur) {
                *v += (b - *v) * mix;
            }
        }
    }

    for ((p, t), &veil) in img.planes.iter_mut().zip(&scratch.trans).zip(&water.veil) {
        let k = water.backscatter * veil;
        for (v, &tr) in p.iter_mut().zip(t.iter()) {
            *v += k * (1.0 - tr);
        }
    }
}

/// Jittered feature points of the caustic network, one per cell of size
/// `scale_px`, for cells −2 … ⌈w/scale⌉+2 in x and y (row-major, `gw` per row;
/// the warp moves samples by less than 0.25 cells, so the 3×3 neighbourhood
/// of every pixel's cell is in the table).
/// Each point sits at a random place in the middle 80 % of its cell and
/// circles it with radius 0.12 cells at a per-point speed as `phase`
/// advances (one turn per 1–2 units of phase), so the network moves
/// smoothly.
fn caustic_points(c: &super::scene::Caustics, w: usize, h: usize, pts: &mut Vec<[f32; 2]>) -> usize {
    let cell = c.scale_px.max(4.0);
    let gw = (w as f32 / cell).ceil() as usize + 5;
    let gh = (h as f32 / cell).ceil() as usize + 5;
    pts.clear();
    for j in 0..gh {
        for i in 0..gw {
            let hv = hash32((i as u32).wrapping_mul(0x9E37_79B1) ^ hash32(j as u32 ^ 0xC0FF_EE11));
            let hw = hash32(hv ^ 0x7F4A_7C15);
            let (u1, u2) = ((hv & 0xFFFF) as f32 / 65536.0, (hv >> 16) as f32 / 65536.0);
            let (u3, u4) = ((hw & 0xFFFF) as f32 / 65536.0, (hw >> 16) as f32 / 65536.0);
            let ang = u3 + c.phase * (0.5 + u4);
            let (sn, cs) = (std::f32::consts::TAU * ang).sin_cos();
            pts.push([
                i as f32 - 2.0 + 0.1 + 0.8 * u1 + 0.12 * cs,
                j as f32 - 2.0 + 0.1 + 0.8 * u2 + 0.12 * sn,
            ]);
        }
    }
    gw
}

/// The caustic illumination factor at image point (x, y) (see
/// [`caustics_plane`] for the pattern).
#[inline]
fn caustic_at(c: &super::scene::Caustics, pts: &[[f32; 2]], gw: usize, x: f32, y: f32) -> f32 {
    let inv = 1.0 / c.scale_px.max(4.0);
    let (xf, yf) = (x * inv, y * inv);
    let ph = c.phase;
    let px = xf + 0.18 * sin_turns(0.53 * yf + 0.21 * ph) + 0.07 * sin_turns(1.7 * yf - 0.4 * ph);
    let py = yf + 0.18 * sin_turns(0.47 * xf - 0.17 * ph + 0.3) + 0.07 * sin_turns(1.9 * xf + 0.3 * ph);
    let (ix, iy) = (px.floor(), py.floor());
    let (mut f1, mut f2) = (1e9f32, 1e9f32);
    let base = (iy as isize + 2) as usize * gw + (ix as isize + 2) as usize;
    for dj in 0..3 {
        let row = base + dj * gw - gw;
        for q in &pts[row - 1..row + 2] {
            let (dx, dy) = (q[0] - px, q[1] - py);
            let d = dx * dx + dy * dy;
            // Keep the two smallest (plain comparisons: no NaN can occur).
            let hi = if d > f1 { d } else { f1 };
            f2 = if hi < f2 { hi } else { f2 };
            f1 = if d < f1 { d } else { f1 };
        }
    }
    let edge = (f2.sqrt() - f1.sqrt()) * (1.0 / 0.06);
    let vary = 0.6 + 0.4 * sin_turns(0.31 * xf + 0.23 * yf + 0.05 * ph);
    let net = vary / (1.0 + edge * edge);
    (1.0 + c.strength * (2.5 * net - 0.45)).max(0.2)
}

/// Fills `out` with the caustic illumination factor on the half-resolution
/// grid of image points (2i, 2j), i ≤ ⌈w/2⌉, j ≤ ⌈h/2⌉; returns its width.
/// Pixels in between are interpolated bilinearly by [`apply_water`] (exact
/// at even coordinates).
///
/// The pattern is a Voronoi edge network: with the domain warped by slow
/// sinusoids, `edge = √F2 − √F1` (the distances, in cells, to the nearest and
/// second-nearest feature points among the 3×3 neighbouring cells) is small
/// on the cell borders, which light up as `net = vary/(1 + (edge/0.06)²)`,
/// `vary = 0.6 + 0.4 sin 2π(0.31x' + 0.23y' + 0.05·phase)` (x', y' in cells)
/// making some lines brighter than others. The factor is
/// `max(1 + strength·(2.5·net − 0.45), 0.2)`.
fn caustics_plane(
    c: &super::scene::Caustics,
    w: usize,
    h: usize,
    pts: &[[f32; 2]],
    gw: usize,
    out: &mut Vec<f32>,
) -> usize {
    let (w2, h2) = (w.div_ceil(2) + 1, h.div_ceil(2) + 1);
    out.clear();
    for j in 0..h2 {
        let y = (2 * j).min(h) as f32;
        out.extend((0..w2).map(|i| caustic_at(c, pts, gw, (2 * i).min(w) as f32, y)));
    }
    w2
}

/// Box filter along rows: each value becomes the mean of the `2r+1` values
/// centred on it, indices clamped to the row. Rows are processed four at a
/// time with independent running sums (the additions of one row depend on
/// each other; interleaving four rows keeps the adder busy).
pub(crate) fn box_blur_rows(p: &mut [f32], w: usize, h: usize, r: usize, tmp: &mut Vec<f32>) {
    let inv = 1.0 / (2 * r + 1) as f32;
    let pw = w + 2 * r + 1; // padded row, one spare element at the end
    let mut y = 0;
    while y < h {
        let k = (h - y).min(4);
        tmp.clear();
        for row in p[y * w..(y + k) * w].chunks_exact(w) {
            tmp.extend(std::iter::repeat_n(row[0], r));
            tmp.extend_from_slice(row);
            tmp.extend(std::iter::repeat_n(row[w - 1], r + 1));
        }
        let mut acc = [0.0f32; 4];
        for (j, a) in acc.iter_mut().enumerate().take(k) {
            *a = tmp[j * pw..j * pw + 2 * r + 1].iter().sum();
        }
        if k == 4 {
            let (t0, rest) = tmp.split_at(pw);
            let (t1, rest) = rest.split_at(pw);
            let (t2, t3) = rest.split_at(pw);
            let out = &mut p[y * w..(y + 4) * w];
            let (o0, rest) = out.split_at_mut(w);
            let (o1, rest) = rest.split_at_mut(w);
            let (o2, o3) = rest.split_at_mut(w);
            for x in 0..w {
                o0[x] = acc[0] * inv;
                o1[x] = acc[1] * inv;
                o2[x] = acc[2] * inv;
                o3[x] = acc[3] * inv;
                acc[0] += t0[x + 2 * r + 1] - t0[x];
                acc[1] += t1[x + 2 * r + 1] - t1[x];
                acc[2] += t2[x + 2 * r + 1] - t2[x];
                acc[3] += t3[x + 2 * r + 1] - t3[x];
            }
        } else {
            for j in 0..k {
                let t = &tmp[j * pw..(j + 1) * pw];
                let o = &mut p[(y + j) * w..(y + j + 1) * w];
                let mut a = acc[j];
                for x in 0..w {
                    o[x] = a * inv;
                    a += t[x + 2 * r + 1] - t[x];
                }
            }
        }
        y += k;
    }
}

/// Box filter along columns (running sums over whole rows, so the inner loop
/// runs along x and vectorises), indices clamped to the column.
pub(crate) fn box_blur_cols(p: &mut [f32], w: usize, h: usize, r: usize, tmp: &mut Vec<f32>, acc: &mut Vec<f32>) {
    let inv = 1.0 / (2 * r + 1) as f32;
    let clamp = |y: isize| y.clamp(0, h as isize - 1) as usize;
    // tmp keeps the source image (the output overwrites p).
    tmp.clear();
    tmp.extend_from_slice(&p[..w * h]);
    acc.clear();
    acc.resize(w, 0.0);
    for k in -(r as isize)..=(r as isize) {
        let src = &tmp[clamp(k) * w..clamp(k) * w + w];
        for (a, &s) in acc.iter_mut().zip(src) {
            *a += s;
        }
    }
    for y in 0..h {
        for (o, &a) in p[y * w..(y + 1) * w].iter_mut().zip(acc.iter()) {
            *o = a * inv;
        }
        if y + 1 < h {
            let add = clamp(y as isize + r as isize + 1);
            let sub = clamp(y as isize - r as isize);
            let (ra, rs) = (&tmp[add * w..add * w + w], &tmp[sub * w..sub * w + w]);
            for ((a, &x), &s) in acc.iter_mut().zip(ra).zip(rs) {
                *a += x - s;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn box_blur_keeps_constants_and_mass_inside() {
        let (w, h) = (23, 17);
        let mut p = vec![0.5f32; w * h];
        let (mut t, mut a) = (Vec::new(), Vec::new());
        box_blur_rows(&mut p, w, h, 3, &mut t);
        box_blur_cols(&mut p, w, h, 3, &mut t, &mut a);
        assert!(p.iter().all(|v| (v - 0.5).abs() < 1e-6));
        // A single bright pixel far from the borders spreads into a 7×7 square.
        let mut q = vec![0.0f32; w * h];
        q[8 * w + 11] = 49.0;
        box_blur_rows(&mut q, w, h, 3, &mut t);
        box_blur_cols(&mut q, w, h, 3, &mut t, &mut a);
        let sum: f32 = q.iter().sum();
        assert!((sum - 49.0).abs() < 1e-3);
        assert!((q[5 * w + 8] - 1.0).abs() < 1e-5 && (q[11 * w + 14] - 1.0).abs() < 1e-5);
        assert_eq!(q[4 * w + 11], 0.0);
    }

    #[test]
    fn range_grows_toward_the_top_for_forward_down() {
        let cam = CameraSpec {
            altitude_m: 2.0,
            pitch_deg: 60.0,
            hfov_deg: 70.0,
        };
        let mut r = Vec::new();
        range_map(&cam, 64, 48, &mut r);
        let top = r[32];
        let bottom = r[47 * 64 + 32];
        assert!(top > bottom && bottom > 2.0);
        // Straight down: the centre is at the altitude.
        let down = CameraSpec { pitch_deg: 90.0, ..cam };
        range_map(&down, 65, 49, &mut r);
        assert!((r[24 * 65 + 32] - 2.0).abs() < 1e-5);
    }

    #[test]
    fn red_is_lost_first() {
        let water = WaterSpec {
            attenuation: [0.5, 0.1, 0.05],
            veil: [0.0; 3],
            backscatter: 0.0,
            blur_px: 0,
            blur_mix: 0.0,
            caustics: None,
            lighting: super::super::scene::Lighting {
                ambient: 1.0,
                lamp: 0.0,
                lamp_centre: [0.0; 2],
                lamp_sigma: 0.5,
            },
        };
        let mut img = LinearRgb::new(4, 2);
        for p in &mut img.planes {
            p.fill(0.5);
        }
        let range = vec![3.0f32; 8];
        apply_water(&water, &mut img, &range, &mut WaterScratch::default());
        let (r, g, b) = (img.planes[0][0], img.planes[1][0], img.planes[2][0]);
        assert!((r - 0.5 * (-1.5f32).exp()).abs() < 1e-3);
        assert!(r < g && g < b);
    }
}
