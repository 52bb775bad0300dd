//! Contrast: global histogram equalisation and CLAHE, bit-exact with OpenCV
//! 5.1's `cv2.equalizeHist` and `cv2.createCLAHE(...).apply` for 8-bit
//! planes.
//!
//! Both are look-up-table methods: the histogram is counted with
//! [`crate::kernels::threshold::histogram_rows`], a table of 256 output
//! values is built with the same `f32` arithmetic and round-half-to-even
//! (`cvRound`) that OpenCV uses, and the table is applied.

use crate::kernels::filter::reflect101;
use crate::kernels::threshold::{histogram, histogram_rows};
use crate::Plane;

/// The equalisation table of a histogram, as `cv2.equalizeHist` builds it.
///
/// Let `i` be the smallest non-empty bin and `N` the pixel count. When
/// `h[i] == N` (one gray level only) the table maps every value to `i`, so
/// the image is unchanged. Otherwise, with `scale = 255f32 / (N − h[i]) as
/// f32`, `lut[v] = 0` for `v ≤ i` and for `v > i`
/// `lut[v] = round_half_even((Σ_{i<u≤v} h[u]) as f32 · scale)` (clamped to
/// 255). An empty histogram gives the identity table.
pub fn equalize_lut(hist: &[u32; 256]) -> [u8; 256] {
    let mut lut = [0u8; 256];
    let total: u64 = hist.iter().map(|&h| u64::from(h)).sum();
    let Some(first) = hist.iter().position(|&h| h != 0) else {
        for (v, l) in lut.iter_mut().enumerate() {
            *l = v as u8;
        }
        return lut;
    };
    if u64::from(hist[first]) == total {
        return [first as u8; 256];
    }
    let scale = 255.0f32 / (total - u64::from(hist[first])) as f32;
    let mut sum = 0u64;
    for v in first + 1..256 {
        sum += u64::from(hist[v]);
        lut[v] = round_to_u8(sum as f32 * scale);
    }
    lut
}

/// `cv::saturate_cast<uchar>(float)`: round half to even, clamp to 0..=255.
#[inline]
fn round_to_u8(x: f32) -> u8 {
    x.round_ties_even().clamp(0.0, 255.0) as u8
}

/// [`round_to_u8`] for `0 ≤ x < 2^23`, in a form the compiler vectorises:
/// adding 2^23 makes the float hardware round `x` to an integer, half to
/// even (the default rounding mode), and that integer is the low mantissa
/// bits. Checked equal to [`round_to_u8`] for every `f32` in `[0, 300)`
/// when written; a unit test re-checks the floats near every rounding
/// boundary.
#[inline]
fn round_nonneg_to_u8(x: f32) -> u8 {
    ((x + 8_388_608.0).to_bits() - 0x4B00_0000).min(255) as u8
}

/// Applies a 256-entry table: `dst[p] = lut[src[p]]` for every pixel.
///
/// `dst` is reset to the size of `src`.
///
/// With AVX-512 VBMI enabled at compile time (`-C target-cpu=native` on a
/// Zen 4 or Ice Lake or later), 64 pixels at a time: the table sits in four
/// 64-byte registers, two two-register byte permutes look each pixel up in
/// its lower and upper half, and the pixel's top bit picks between them.
/// Otherwise, and for the last pixels, a plain byte loop. Both give the
/// same bytes (tested).
pub fn apply_lut(src: &Plane, lut: &[u8; 256], dst: &mut Plane) {
    dst.reset(src.width(), src.height());
    lookup_bytes(lut, src.data(), dst.data_mut());
}

/// `dst[p] = lut[src[p]]` over the common length of the two slices.
#[inline]
fn lookup_bytes(lut: &[u8; 256], src: &[u8], dst: &mut [u8]) {
    let n = src.len().min(dst.len());
    #[allow(unused_mut)]
    let mut x = 0;
    #[cfg(all(target_arch = "x86_64", target_feature = "avx512vbmi", target_feature = "avx512bw"))]
    {
        use std::arch::x86_64::{
            _mm512_loadu_si512, _mm512_mask_blend_epi8, _mm512_movepi8_mask, _mm512_permutex2var_epi8,
            _mm512_storeu_si512,
        };
        // SAFETY: AVX-512 F/BW/VBMI are enabled at compile time (cfg
        // above); the table loads read `lut[0..256]`, each pixel load reads
        // `src[x..x + 64]` and each store writes `dst[x..x + 64]`, all in
        // bounds (x + 64 ≤ n).
        unsafe {
            let t = lut.as_ptr().cast();
            let (t0, t1, t2, t3) = (
                _mm512_loadu_si512(t),
                _mm512_loadu_si512(t.add(1)),
                _mm512_loadu_si512(t.add(2)),
                _mm512_loadu_si512(t.add(3)),
            );
            while x + 64 <= n {
                let idx = _mm512_loadu_si512(src.as_ptr().add(x).cast());
                // Bits 0–6 of each index pick one of 128 bytes of a pair.
                let low = _mm512_permutex2var_epi8(t0, idx, t1);
                let high = _mm512_permutex2var_epi8(t2, idx, t3);
                let v = _mm512_mask_blend_epi8(_mm512_movepi8_mask(idx), low, high);
                _mm512_storeu_si512(dst.as_mut_ptr().add(x).cast(), v);
                x += 64;
            }
        }
    }
    for (o, &i) in dst[x..n].iter_mut().zip(&src[x..n]) {
        *o = lut[usize::from(i)];
    }
}

/// Histogram equalisation, bit-exact with `cv2.equalizeHist(src)`.
///
/// `dst` (reset to the size of `src`) gets `lut[src]` with the table of
/// [`equalize_lut`]: the darkest level present maps to 0, the brightest to
/// 255, a constant image stays as it is. An empty plane gives an empty
/// `dst`.
pub fn equalize_hist(src: &Plane, dst: &mut Plane) {
    let lut = equalize_lut(&histogram(src));
    apply_lut(src, &lut, dst);
}

/// Contrast-limited adaptive histogram equalisation, bit-exact with
/// `cv2.createCLAHE(clipLimit, (tiles_x, tiles_y)).apply(src)` for 8-bit
/// planes.
///
/// The rules, as OpenCV 5.1 applies them:
/// 1. **Tiles.** When the width is a multiple of `tiles_x` and the height of
///    `tiles_y`, the plane is cut into `tiles_x`×`tiles_y` equal tiles.
///    Otherwise the histograms are taken from the plane extended on the
///    right by `tiles_x − width % tiles_x` columns and at the bottom by
///    `tiles_y − height % tiles_y` rows (so by a full `tiles_*` when that
///    side already divides), mirrored without repeating the edge
///    (BORDER_REFLECT_101, reflected again as often as needed for tiny
///    images); tile size = extended size / tiles.
/// 2. **Clip.** With `area` the pixels per tile, the clip limit is
///    `max(trunc(clip_limit · area / 256), 1)` counts (no clipping when
///    `clip_limit ≤ 0`). Counts above it are cut; the `excess` is spread as
///    `excess / 256` to every bin, and the remaining `r = excess % 256`
///    counts go one each to bins `0, s, 2s, …` (`s = max(256 / r, 1)`) until
///    used up.
/// 3. **Tables.** `lut[v] = round_half_even(cumsum[v] as f32 · (255f32 /
///    area as f32))`, clamped to 255.
/// 4. **Interpolation.** For column `x`, `fx = x as f32 · (1 / tile_w) −
///    0.5` (all `f32`), `tx1 = floor(fx)`, `a = fx − tx1`, the tiles used are
///    `max(tx1, 0)` and `min(tx1 + 1, tiles_x − 1)`; likewise for rows
///    (`b`). The output is `round_half_even((L11·(1−a) + L12·a)·(1−b) +
///    (L21·(1−a) + L22·a)·b)` in `f32`, evaluated in that order.
///
/// All buffers (extended plane, tables, per-column weights) live in the
/// struct and are reused from one call to the next; the interpolation
/// gathers the four table values of a block of pixels first and then runs
/// the `f32` arithmetic above as a vectorisable loop (same operations, same
/// order, so the same bits).
#[derive(Clone, Debug)]
pub struct Clahe {
    clip_limit: f64,
    tiles_x: usize,
    tiles_y: usize,
    ext: Plane,
    luts: Vec<u8>,
    /// Per column: offsets of the left and right tile's tables in a row of
    /// tables, and the weights of the right (`a`) and left (`1 − a`) ones.
    col_left: Vec<usize>,
    col_right: Vec<usize>,
    col_a: Vec<f32>,
    col_a1: Vec<f32>,
}

impl Default for Clahe {
    /// OpenCV's `cv2.createCLAHE()` defaults: clip limit 40, 8×8 tiles.
    fn default() -> Self {
        Self::new(40.0, 8, 8)
    }
}

impl Clahe {
    /// A CLAHE with `clip_limit` (OpenCV's `clipLimit`, relative to a flat
    /// histogram; `≤ 0` disables clipping) and a `tiles_x`×`tiles_y` grid
    /// (OpenCV's `tileGridSize = (tiles_x, tiles_y)`).
    ///
    /// # Panics
    /// When a tile count is zero.
    pub fn new(clip_limit: f64, tiles_x: usize, tiles_y: usize) -> Self {
        assert!(
            tiles_x > 0 && tiles_y > 0,
            "CLAHE needs at least one tile in each direction"
        );
        Self {
            clip_limit,
            tiles_x,
            tiles_y,
            ext: Plane::default(),
            luts: Vec::new(),
            col_left: Vec::new(),
            col_right: Vec::new(),
            col_a: Vec::new(),
            col_a1: Vec::new(),
        }
    }

    /// The clip limit.
    pub fn clip_limit(&self) -> f64 {
        self.clip_limit
    }

    /// The tile grid, `(tiles_x, tiles_y)`.
    pub fn tiles(&self) -> (usize, usize) {
        (self.tiles_x, self.tiles_y)
    }

    /// Equalises `src` into `dst` (reset to the size of `src`) by the rules
    /// of the type's documentation. An empty plane gives an empty `dst`.
    pub fn apply(&mut self, src: &Plane, dst: &mut Plane) {
        let (w, h) = (src.width(), src.height());
        dst.reset(w, h);
        if w == 0 || h == 0 {
            return;
        }
        let (tx, ty) = (self.tiles_x, self.tiles_y);
        let extended = w % tx != 0 || h % ty != 0;
        if extended {
            extend_reflect101(src, w + tx - w % tx, h + ty - h % ty, &mut self.ext);
        }
        let lut_src = if extended { &self.ext } else { src };
        let tile_w = lut_src.width() / tx;
        let tile_h = lut_src.height() / ty;
        let area = tile_w * tile_h;
        let lut_scale = 255.0f32 / area as f32;
        let clip = if self.clip_limit > 0.0 {
            ((self.clip_limit * area as f64 / 256.0) as u32).max(1)
        } else {
            0
        };

        self.luts.resize(tx * ty * 256, 0);
        for (k, lut) in self.luts.chunks_exact_mut(256).enumerate() {
            let (x0, y0) = ((k % tx) * tile_w, (k / tx) * tile_h);
            let mut hist = histogram_rows((y0..y0 + tile_h).map(|y| &lut_src.row(y)[x0..x0 + tile_w]));
            if clip > 0 {
                clip_histogram(&mut hist, clip);
            }
            let mut sum = 0u32;
            for (l, &c) in lut.iter_mut().zip(&hist) {
                sum += c;
                *l = round_to_u8(sum as f32 * lut_scale);
            }
        }

        let inv_tw = 1.0f32 / tile_w as f32;
        self.col_left.clear();
        self.col_right.clear();
        self.col_a.clear();
        self.col_a1.clear();
        for x in 0..w {
            let fx = x as f32 * inv_tw - 0.5;
            let t1 = fx.floor();
            let a = fx - t1;
            let t1 = t1 as isize;
            self.col_left.push(t1.max(0) as usize * 256);
            self.col_right.push(((t1 + 1) as usize).min(tx - 1) * 256);
            self.col_a.push(a);
            self.col_a1.push(1.0 - a);
        }

        let inv_th = 1.0f32 / tile_h as f32;
        let row_len = tx * 256;
        // Per block of columns: gather the four table values (scalar), then
        // interpolate in a plain loop the compiler vectorises.
        const BLOCK: usize = 256;
        let mut g = [[0u8; BLOCK]; 4];
        for (y, drow) in dst.data_mut().chunks_exact_mut(w).enumerate() {
            let fy = y as f32 * inv_th - 0.5;
            let t1 = fy.floor();
            let b = fy - t1;
            let b1 = 1.0 - b;
            let t1 = t1 as isize;
            let top = t1.max(0) as usize;
            let bottom = ((t1 + 1) as usize).min(ty - 1);
            let lut_top = &self.luts[top * row_len..(top + 1) * row_len];
            let lut_bot = &self.luts[bottom * row_len..(bottom + 1) * row_len];
            let srow = src.row(y);
            let mut x0 = 0;
            while x0 < w {
                let x1 = (x0 + BLOCK).min(w);
                let n = x1 - x0;
                let [g11, g12, g21, g22] = &mut g;
                let cols = self.col_left[x0..x1].iter().zip(&self.col_right[x0..x1]);
                let outs = g11
                    .iter_mut()
                    .zip(g12.iter_mut())
                    .zip(g21.iter_mut().zip(g22.iter_mut()));
                for ((&s, (&l, &r)), ((o11, o12), (o21, o22))) in srow[x0..x1].iter().zip(cols).zip(outs) {
                    let s = s as usize;
                    *o11 = lut_top[l + s];
                    *o12 = lut_top[r + s];
                    *o21 = lut_bot[l + s];
                    *o22 = lut_bot[r + s];
                }
                let weights = self.col_a[x0..x1].iter().zip(&self.col_a1[x0..x1]);
                let vals = g11[..n].iter().zip(&g12[..n]).zip(g21[..n].iter().zip(&g22[..n]));
                for ((d, (&a, &a1)), ((&l11, &l12), (&l21, &l22))) in drow[x0..x1].iter_mut().zip(weights).zip(vals) {
                    let (l11, l12, l21, l22) = (f32::from(l11), f32::from(l12), f32::from(l21), f32::from(l22));
                    let v = (l11 * a1 + l12 * a) * b1 + (l21 * a1 + l22 * a) * b;
                    // v ≥ 0: table values and weights are non-negative.
                    *d = round_nonneg_to_u8(v);
                }
                x0 = x1;
            }
        }
    }
}

/// Clips a tile histogram at `clip` counts and redistributes the excess
/// (rule 2 of [`Clahe`]).
fn clip_histogram(hist: &mut [u32; 256], clip: u32) {
    let mut clipped = 0u32;
    for c in hist.iter_mut() {
        if *c > clip {
            clipped += *c - clip;
            *c = clip;
        }
    }
    let batch = clipped / 256;
    let mut residual = clipped % 256;
    for c in hist.iter_mut() {
        *c += batch;
    }
    if residual != 0 {
        let step = (256 / residual as usize).max(1);
        let mut i = 0;
        while i < 256 && residual > 0 {
            hist[i] += 1;
            i += step;
            residual -= 1;
        }
    }
}

/// Copies `src` into the top-left of `ext` (`ew`×`eh`, not smaller than
/// `src`) and fills the new columns and rows by BORDER_REFLECT_101.
fn extend_reflect101(src: &Plane, ew: usize, eh: usize, ext: &mut Plane) {
    let w = src.width();
    ext.reset(ew, eh);
    for y in 0..eh {
        let sy = reflect101(y as isize, src.height());
        let srow = src.row(sy);
        let erow = ext.row_mut(y);
        erow[..w].copy_from_slice(srow);
        for (x, e) in erow.iter_mut().enumerate().skip(w) {
            *e = srow[reflect101(x as isize, w)];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn apply_lut_matches_the_byte_loop_on_every_level_and_length() {
        // A table with no structure (each entry a hash of its index) and a
        // source holding every level, of lengths around the 64-pixel block.
        let mut lut = [0u8; 256];
        for (i, l) in lut.iter_mut().enumerate() {
            *l = ((i as u32).wrapping_mul(2_654_435_761) >> 24) as u8;
        }
        for len in [0usize, 1, 63, 64, 65, 127, 128, 129, 256 * 3 + 17, 640 * 480] {
            let data: Vec<u8> = (0..len).map(|i| (i * 7 + i / 256) as u8).collect();
            let src = Plane::from_vec(len.max(1), 1, if len == 0 { vec![0] } else { data.clone() }).unwrap();
            let mut dst = Plane::default();
            apply_lut(&src, &lut, &mut dst);
            let expect: Vec<u8> = src.data().iter().map(|&v| lut[v as usize]).collect();
            assert_eq!(dst.data(), &expect[..], "length {len}");
        }
    }

    #[test]
    fn equalize_two_levels_maps_to_extremes() {
        let p = Plane::from_vec(4, 1, vec![50, 50, 90, 50]).unwrap();
        let mut d = Plane::default();
        equalize_hist(&p, &mut d);
        assert_eq!(d.data(), &[0, 0, 255, 0]);
    }

    #[test]
    fn equalize_constant_is_unchanged() {
        let p = Plane::from_vec(3, 2, vec![77; 6]).unwrap();
        let mut d = Plane::default();
        equalize_hist(&p, &mut d);
        assert_eq!(d, p);
    }

    #[test]
    fn fast_rounding_equals_round_half_even() {
        // Every float within 64 ulps of each integer and half-integer up to
        // 300, and a coarse walk over the rest.
        for k in 0..600u32 {
            let c = k as f32 * 0.5;
            for d in -64i32..=64 {
                let x = f32::from_bits((c.to_bits() as i32 + d).max(0) as u32);
                assert_eq!(round_nonneg_to_u8(x), round_to_u8(x), "{x}");
            }
        }
        let mut x = 0.0f32;
        while x < 300.0 {
            assert_eq!(round_nonneg_to_u8(x), round_to_u8(x), "{x}");
            x += 0.000_977;
        }
    }

    #[test]
    fn clip_redistributes_all_excess() {
        let mut h = [0u32; 256];
        h[10] = 1000;
        h[20] = 3;
        clip_histogram(&mut h, 5);
        assert_eq!(h.iter().sum::<u32>(), 1003);
    }
}
