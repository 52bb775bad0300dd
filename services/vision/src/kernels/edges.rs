//! Edge kernels, bit-exact with OpenCV 5.1: the 3×3 Sobel derivative
//! ([`sobel3x3`]) and the Canny edge detector ([`Canny`]).
//!
//! Both work on [`Plane`] (8-bit, one channel) and write into caller-owned
//! buffers that are reused from frame to frame: after the first frame of a
//! given size nothing is allocated.
//!
//! Exactness is checked against OpenCV 5.1.0 by `tests/kernels_edges.rs` on
//! natural photos, binary (thresholded, opened) images and crafted inputs
//! (noise, 1×N, N×1, 1×1, 2×2, 3×3).

use crate::Plane;

/// A single-channel image of `i16` (the `CV_16S` derivative images), rows
/// stored contiguously (stride == width), like [`Plane`].
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct I16Plane {
    width: usize,
    height: usize,
    data: Vec<i16>,
}

impl I16Plane {
    /// A `width`×`height` plane filled with zeros.
    pub fn new(width: usize, height: usize) -> Self {
        Self {
            width,
            height,
            data: vec![0; width * height],
        }
    }

    /// Makes this plane `width`×`height`, reusing the allocation when it is
    /// large enough. The values afterwards are unspecified.
    pub fn reset(&mut self, width: usize, height: usize) {
        self.width = width;
        self.height = height;
        self.data.resize(width * height, 0);
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.width
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.height
    }

    /// All values, row-major.
    pub fn data(&self) -> &[i16] {
        &self.data
    }

    /// All values, row-major, writable.
    pub fn data_mut(&mut self) -> &mut [i16] {
        &mut self.data
    }

    /// Row `y`.
    pub fn row(&self, y: usize) -> &[i16] {
        &self.data[y * self.width..(y + 1) * self.width]
    }

    /// Row `y`, writable.
    pub fn row_mut(&mut self, y: usize) -> &mut [i16] {
        &mut self.data[y * self.width..(y + 1) * self.width]
    }

    /// The value at column `x`, row `y`.
    pub fn get(&self, x: usize, y: usize) -> i16 {
        self.data[y * self.width + x]
    }
}

/// How [`sobel3x3`] reads the pixels just outside the image (one pixel
/// beyond each edge, the 3×3 kernel's reach).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SobelBorder {
    /// `cv2.BORDER_REPLICATE`: `aaa|abcd|ddd`, the outside pixel is the edge
    /// pixel. This is what `cv2.Canny` uses for its internal Sobel. For a
    /// 3×3 kernel it is also identical to `cv2.BORDER_REFLECT` (`cba|abcd|dcb`).
    #[default]
    Replicate,
    /// `cv2.BORDER_REFLECT_101` (= `cv2.BORDER_DEFAULT`, what `cv2.Sobel`
    /// uses when no border is given): `dcb|abcd|cba`, the outside pixel is
    /// the second one from the edge; when the image is one pixel wide (or
    /// tall) it is that pixel itself, as in OpenCV's `borderInterpolate`.
    Reflect101,
}

/// Index of the pixel read for position `p` (which is in `-1..=len`) of a
/// row or column of `len > 0` pixels.
#[inline]
fn border_index(p: isize, len: usize, border: SobelBorder) -> usize {
    let last = len as isize - 1;
    let q = match border {
        SobelBorder::Replicate => p.clamp(0, last),
        SobelBorder::Reflect101 => {
            if len == 1 {
                0
            } else if p < 0 {
                -p
            } else if p > last {
                2 * last - p
            } else {
                p
            }
        }
    };
    q as usize
}

/// Sobel derivatives of one pixel, any column, reading the outside columns
/// through `border`. `up`/`cur`/`dn` are the rows above, at and below.
#[inline]
fn sobel_px(up: &[u8], cur: &[u8], dn: &[u8], x: usize, border: SobelBorder) -> (i16, i16) {
    let w = cur.len();
    let l = border_index(x as isize - 1, w, border);
    let r = border_index(x as isize + 1, w, border);
    let p = |row: &[u8], i: usize| row[i] as i16;
    let gx = (p(up, r) - p(up, l)) + 2 * (p(cur, r) - p(cur, l)) + (p(dn, r) - p(dn, l));
    let gy = (p(dn, l) - p(up, l)) + 2 * (p(dn, x) - p(up, x)) + (p(dn, r) - p(up, r));
    (gx, gy)
}

/// One output row of the 3×3 Sobel pair. `up`, `cur`, `dn` are the source
/// rows above, at and below (already resolved through the border rule);
/// `gx`, `gy` have the same length as `cur`.
fn sobel_row(up: &[u8], cur: &[u8], dn: &[u8], gx: &mut [i16], gy: &mut [i16], border: SobelBorder) {
    let w = cur.len();
    debug_assert!(up.len() == w && dn.len() == w && gx.len() == w && gy.len() == w);
    if w >= 3 {
        // Interior columns 1..w-1: every neighbour is inside the row. Equal
        // length slices let the compiler drop bounds checks and vectorise.
        let n = w - 2;
        let (u0, u1, u2) = (&up[..n], &up[1..n + 1], &up[2..n + 2]);
        let (c0, c2) = (&cur[..n], &cur[2..n + 2]);
        let (d0, d1, d2) = (&dn[..n], &dn[1..n + 1], &dn[2..n + 2]);
        let ox = &mut gx[1..n + 1];
        let oy = &mut gy[1..n + 1];
        for i in 0..n {
            let (ul, uc, ur) = (u0[i] as i16, u1[i] as i16, u2[i] as i16);
            let (cl, cr) = (c0[i] as i16, c2[i] as i16);
            let (dl, dc, dr) = (d0[i] as i16, d1[i] as i16, d2[i] as i16);
            ox[i] = (ur - ul) + 2 * (cr - cl) + (dr - dl);
            oy[i] = (dl - ul) + 2 * (dc - uc) + (dr - ur);
        }
    }
    // The first and last column read outside the row.
    let (x0, y0) = sobel_px(up, cur, dn, 0, border);
    gx[0] = x0;
    gy[0] = y0;
    if w > 1 {
        let (x1, y1) = sobel_px(up, cur, dn, w - 1, border);
        gx[w - 1] = x1;
        gy[w - 1] = y1;
    }
}

/// 3×3 Sobel derivatives of `src`, equal to
/// `cv2.Sobel(src, cv2.CV_16S, 1, 0, ksize=3, borderType=b)` (into `gx`) and
/// `cv2.Sobel(src, cv2.CV_16S, 0, 1, ksize=3, borderType=b)` (into `gy`).
///
/// * `src`: the 8-bit input.
/// * `gx`, `gy`: outputs, reset to the size of `src` (allocation reused).
/// * `border`: how pixels outside the image are read, see [`SobelBorder`].
///
/// Rules: with `p(x, y)` the source pixel (coordinates outside the image
/// mapped through `border`, rows and columns independently),
/// `gx = [p(x+1,y-1) - p(x-1,y-1)] + 2[p(x+1,y) - p(x-1,y)] + [p(x+1,y+1) - p(x-1,y+1)]`
/// and `gy` the same with the roles of x and y swapped (bottom minus top).
/// The sums are exact integers in `-1020..=1020`, so there is no rounding or
/// saturation. An empty `src` gives empty outputs.
pub fn sobel3x3(src: &Plane, gx: &mut I16Plane, gy: &mut I16Plane, border: SobelBorder) {
    let (w, h) = (src.width(), src.height());
    gx.reset(w, h);
    gy.reset(w, h);
    if w == 0 || h == 0 {
        return;
    }
    for y in 0..h {
        let up = src.row(border_index(y as isize - 1, h, border));
        let dn = src.row(border_index(y as isize + 1, h, border));
        sobel_row(up, src.row(y), dn, gx.row_mut(y), gy.row_mut(y), border);
    }
}

/// `tan(22.5°)` in Q15 fixed point, rounded: `0.41421356 * 2^15 = 13573.1`.
const TG22: i32 = 13573;

/// Canny edge detector equal to `cv2.Canny(src, low, high, apertureSize=3,
/// L2gradient=l2_gradient)` pixel for pixel (OpenCV 5.1), holding its
/// scratch buffers so that repeated calls on same-size frames allocate
/// nothing.
///
/// # Rules (those of OpenCV's own implementation)
///
/// 1. **Gradient**: [`sobel3x3`] with [`SobelBorder::Replicate`], giving
///    `gx`, `gy` (`i16`).
/// 2. **Magnitude** (`i32`): L1 `|gx| + |gy|`, or with `l2_gradient` the
///    *squared* L2 norm `gx² + gy²`. Magnitudes outside the image (the row
///    above the first, below the last, the column left of the first and
///    right of the last) count as 0.
/// 3. **Thresholds**: if `low > high` they are swapped. With `l2_gradient`
///    each is clamped to at most 32767 and, if positive, squared (in `f64`).
///    Then `low_i = floor(low)`, `high_i = floor(high)` (saturating to the
///    `i32` range).
/// 4. **Non-maximum suppression**, for each pixel with magnitude `m > low_i`
///    (a *candidate*; pixels with `m <= low_i` are never edges). With
///    `x = |gx|`, `y = |gy| << 15` and `t22 = x · 13573` (`tan 22.5°` in
///    Q15), `t67 = t22 + (x << 16)` (`tan 67.5° = tan 22.5° + 2`):
///    * `y < t22` (gradient within 22.5° of horizontal): kept if
///      `m > m(left)` and `m >= m(right)`;
///    * else `y > t67` (within 22.5° of vertical): kept if `m > m(above)`
///      and `m >= m(below)`;
///    * else (diagonal): if `gx` and `gy` have the same sign (`gx ^ gy >= 0`,
///      zero counting as positive) kept if `m > m(above-left)` and
///      `m > m(below-right)`, otherwise if `m > m(above-right)` and
///      `m > m(below-left)` — both comparisons strict here.
///
///    The asymmetric `>` / `>=` decides plateaus: of two equal neighbours
///    along the gradient the first (left / upper) one is kept.
/// 5. **Double threshold**: a kept pixel with `m > high_i` is *strong*; a kept
///    pixel with `m <= high_i` is *weak*.
/// 6. **Hysteresis**: an edge is every strong pixel and every weak pixel
///    joined to a strong one by a chain of weak pixels, 8-connected. This is
///    a flood fill from every strong pixel with an explicit stack (a reused
///    `Vec`); the result does not depend on the visiting order.
/// 7. **Output**: 255 on edges, 0 elsewhere; `dst` is reset to the size of
///    `src`. Border pixels are treated like all others (their outside
///    neighbours have magnitude 0 and are never edges). An empty `src`
///    gives an empty `dst`.
#[derive(Clone, Debug, Default)]
pub struct Canny {
    /// Use the L2 norm (`L2gradient=True`) instead of L1.
    pub l2_gradient: bool,
    /// Sobel rows, a ring of 3 rows of `width` values each.
    gx: Vec<i16>,
    gy: Vec<i16>,
    /// Magnitude rows, 4 rows of `width + 2` (a zero column each side): a
    /// ring of 3 plus one row of zeros for the rows outside the image.
    mag: Vec<i32>,
    /// `(height + 2) × (width + 2)` labels: 0 weak candidate, 1 not an edge
    /// (also the whole frame around the image), 2 edge.
    map: Vec<u8>,
    /// Map indices of edge pixels whose neighbours are still to be visited.
    stack: Vec<u32>,
}

impl Canny {
    /// A detector with the L1 gradient (`cv2.Canny`'s default).
    pub fn new() -> Self {
        Self::default()
    }

    /// A detector with the L2 gradient when `l2_gradient` is true.
    pub fn with_l2_gradient(l2_gradient: bool) -> Self {
        Self {
            l2_gradient,
            ..Self::default()
        }
    }

    /// Integer thresholds after the swap / clamp / square / floor rules.
    fn int_thresholds(&self, low: f64, high: f64) -> (i32, i32) {
        let (mut lo, mut hi) = if low > high { (high, low) } else { (low, high) };
        if self.l2_gradient {
            lo = lo.min(32767.0);
            hi = hi.min(32767.0);
            if lo > 0.0 {
                lo *= lo;
            }
            if hi > 0.0 {
                hi *= hi;
            }
        }
        (lo.floor() as i32, hi.floor() as i32)
    }

    /// Detects the edges of `src` into `dst` (0 or 255 per pixel), following
    /// the rules in the [type documentation](Canny).
    ///
    /// * `src`: the 8-bit input image.
    /// * `low`, `high`: the hysteresis thresholds, as passed to `cv2.Canny`
    ///   (for L2 they are norms, not squared norms).
    /// * `dst`: output, reset to the size of `src`.
    ///
    /// # Panics
    /// If the image has more than `u32::MAX` pixels (with its frame).
    pub fn detect(&mut self, src: &Plane, low: f64, high: f64, dst: &mut Plane) {
        let (w, h) = (src.width(), src.height());
        dst.reset(w, h);
        if w == 0 || h == 0 {
            return;
        }
        let (low, high) = self.int_thresholds(low, high);
        let mw = w + 2;
        assert!(mw * (h + 2) <= u32::MAX as usize, "image too large");

        self.gx.resize(3 * w, 0);
        self.gy.resize(3 * w, 0);
        self.mag.clear();
        self.mag.resize(4 * mw, 0);
        self.map.resize(mw * (h + 2), 0);
        self.stack.clear();

        // Frame of the map: never an edge, never pushed.
        self.map[..mw].fill(1);
        self.map[(h + 1) * mw..].fill(1);
        for y in 1..=h {
            self.map[y * mw] = 1;
            self.map[y * mw + w + 1] = 1;
        }

        self.gradient_row(src, 0);
        for y in 0..h {
            if y + 1 < h {
                self.gradient_row(src, y + 1);
            }
            let zero = 3 * mw;
            let slot = |r: usize| (r % 3) * mw;
            let prev = if y == 0 { zero } else { slot(y - 1) };
            let next = if y + 1 < h { slot(y + 1) } else { zero };
            let cur = slot(y);
            let g = (y % 3) * w;
            let base = (y + 1) * mw + 1;
            nms_row(
                &self.mag[prev..prev + mw],
                &self.mag[cur..cur + mw],
                &self.mag[next..next + mw],
                &self.gx[g..g + w],
                &self.gy[g..g + w],
                &mut self.map[base..base + w],
                low,
                high,
            );
            push_strong(&self.map[base..base + w], base as u32, &mut self.stack);
        }

        hysteresis(&mut self.map, mw, &mut self.stack);

        for y in 0..h {
            let m = &self.map[(y + 1) * mw + 1..(y + 1) * mw + 1 + w];
            for (d, &v) in dst.row_mut(y).iter_mut().zip(m) {
                // 2 -> 255, 0 or 1 -> 0
                *d = 0u8.wrapping_sub(v >> 1);
            }
        }
    }

    /// Sobel (replicated border) and magnitude of source row `y` into ring
    /// slot `y % 3`.
    fn gradient_row(&mut self, src: &Plane, y: usize) {
        let (w, h) = (src.width(), src.height());
        let up = src.row(y.saturating_sub(1));
        let dn = src.row((y + 1).min(h - 1));
        let g = (y % 3) * w;
        let gx = &mut self.gx[g..g + w];
        let gy = &mut self.gy[g..g + w];
        sobel_row(up, src.row(y), dn, gx, gy, SobelBorder::Replicate);
        let mw = w + 2;
        let m = &mut self.mag[(y % 3) * mw + 1..(y % 3) * mw + 1 + w];
        if self.l2_gradient {
            for ((m, &x), &y) in m.iter_mut().zip(gx.iter()).zip(gy.iter()) {
                let (x, y) = (x as i32, y as i32);
                *m = x * x + y * y;
            }
        } else {
            for ((m, &x), &y) in m.iter_mut().zip(gx.iter()).zip(gy.iter()) {
                *m = (x as i32).abs() + (y as i32).abs();
            }
        }
    }
}

/// Non-maximum suppression and double threshold of one row, branch-free so
/// that it vectorises. `p`, `a`, `n`: magnitudes of the rows above, at and
/// below, each `w + 2` long (index `i + 1` is column `i`); `gx`, `gy`: the
/// row's derivatives; `out`: the row's `w` map labels (0 weak, 1 none,
/// 2 strong).
#[allow(clippy::too_many_arguments)]
fn nms_row(p: &[i32], a: &[i32], n: &[i32], gx: &[i16], gy: &[i16], out: &mut [u8], low: i32, high: i32) {
    let w = out.len();
    let (p0, p1, p2) = (&p[..w], &p[1..w + 1], &p[2..w + 2]);
    let (a0, a1, a2) = (&a[..w], &a[1..w + 1], &a[2..w + 2]);
    let (n0, n1, n2) = (&n[..w], &n[1..w + 1], &n[2..w + 2]);
    let (gx, gy) = (&gx[..w], &gy[..w]);
    for i in 0..w {
        let m = a1[i];
        let xs = gx[i] as i32;
        let ys = gy[i] as i32;
        let ax = xs.abs();
        let ay = ys.abs() << 15;
        let t22 = ax * TG22;
        let t67 = t22 + (ax << 16);
        let horizontal = ay < t22;
        let vertical = ay > t67;
        let opposite = (xs ^ ys) < 0;
        // All four neighbour tests on plain loads, then chosen by sector
        // (selecting between neighbours instead would make the compiler
        // gather them).
        let keep_h = (m > a0[i]) & (m >= a2[i]);
        let keep_v = (m > p1[i]) & (m >= n1[i]);
        let keep_same = (m > p0[i]) & (m > n2[i]);
        let keep_opp = (m > p2[i]) & (m > n0[i]);
        let keep_d = (opposite & keep_opp) | (!opposite & keep_same);
        let keep_sector = (horizontal & keep_h) | (!horizontal & ((vertical & keep_v) | (!vertical & keep_d)));
        let keep = (m > low) & keep_sector;
        let strong = m > high;
        out[i] = (!keep) as u8 | (((keep & strong) as u8) << 1);
    }
}

/// Pushes the map index of every strong (2) label of `row` onto `stack`;
/// `base` is the map index of `row[0]`.
fn push_strong(row: &[u8], base: u32, stack: &mut Vec<u32>) {
    const CHUNK: usize = 32;
    for (c, chunk) in row.chunks(CHUNK).enumerate() {
        // Labels are 0, 1 or 2, so bit 1 is set only on strong pixels.
        if chunk.iter().fold(0u8, |acc, &v| acc | v) & 2 == 0 {
            continue;
        }
        let start = base + (c * CHUNK) as u32;
        for (i, &v) in chunk.iter().enumerate() {
            if v == 2 {
                stack.push(start + i as u32);
            }
        }
    }
}

/// Flood fill from the stacked edge pixels into 8-connected weak (0)
/// labels, which become edges (2). The frame of 1s keeps it in bounds.
fn hysteresis(map: &mut [u8], mw: usize, stack: &mut Vec<u32>) {
    while let Some(k) = stack.pop() {
        let k = k as usize;
        for q in [
            k - mw - 1,
            k - mw,
            k - mw + 1,
            k - 1,
            k + 1,
            k + mw - 1,
            k + mw,
            k + mw + 1,
        ] {
            if map[q] == 0 {
                map[q] = 2;
                stack.push(q as u32);
            }
        }
    }
}
