//! Colour projection: from an RGB/BGR/gray frame to one half-resolution
//! channel that keeps the pipe's contrast.
//!
//! Under water, red fades within metres, the water tints everything blue or
//! green, and a pipe can differ from the bed more in hue than in brightness,
//! so plain luma is often the wrong channel. The projection picks, per frame,
//! the colour direction along which *local differences* vary most: the
//! principal eigenvector of the covariance of colour differences between
//! pixels 4 px apart (sampled on a sparse grid). Differences, not values, so
//! that edges (the pipe's outline) decide the direction rather than slow
//! lighting gradients. The projected channel is then normalised to a fixed
//! spread (mean 128, standard deviation [`TARGET_STD`] grey levels, clamped to
//! 0..=255), which undoes the loss of contrast in turbid water, and
//! downsampled 2×2 by averaging (the mean of each 2×2 block).

use pipetrack_common::{Frame, PixelFormat};

use crate::Plane;

/// Standard deviation of the normalised projection, grey levels.
pub const TARGET_STD: f32 = 40.0;

/// Smallest spread the normalisation divides by, grey levels (caps the gain
/// at `TARGET_STD / MIN_STD`, so a featureless bed's noise is not blown up).
pub const MIN_STD: f32 = 4.0;

/// Spacing of the sampling grid for the colour statistics, pixels.
const GRID: usize = 4;

/// The channel weights and normalisation chosen for one frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    /// Weights for (R, G, B), unit length, signed so that their sum is ≥ 0.
    pub weights: [f32; 3],
    /// Median of the projected values before normalisation.
    pub mean: f32,
    /// Robust spread (IQR / 1.349) of the projected values before normalisation.
    pub std: f32,
}

/// Chooses the projection for `frame` (see the module doc): the first
/// principal direction of the colour differences.
///
/// Gray frames get weight 1 on their single channel (reported as equal RGB
/// weights). Flat frames (no colour difference anywhere) fall back to luma-like
/// equal weights.
pub fn choose_projection(frame: &Frame) -> Projection {
    choose_projections(frame, &mut Scratch::default())[0]
}

/// The first and the second principal directions of the colour differences
/// (the second is orthogonal to the first: the hue contrast that brightness
/// hides), each with its normalisation. For gray frames both are the gray
/// projection.
///
/// The normalisation is robust: `mean` is the median and `std` the
/// interquartile range / 1.349 of the projected grid samples (at least
/// [`MIN_STD`]), so marine snow and a few bright or dark blobs do not shrink
/// the pipe's contrast. `scratch` is reused between frames.
pub fn choose_projections(frame: &Frame, scratch: &mut Scratch) -> [Projection; 2] {
    let (w, h) = (frame.width(), frame.height());
    let bpp = frame.meta().format.bytes_per_pixel();
    // The grid's pixels, gathered once into planes (R, G, B; one plane for
    // gray frames), row-major.
    let (cols, rows) = (w.div_ceil(GRID), h.div_ceil(GRID));
    let order = channel_order(frame.meta().format);
    let planes = if bpp == 1 { 1 } else { 3 };
    for (c, plane) in scratch.grid.iter_mut().enumerate() {
        plane.clear();
        if c >= planes {
            continue;
        }
        for y in (0..h).step_by(GRID) {
            let row = frame.row(y);
            if bpp == 1 {
                plane.extend(row.iter().step_by(GRID));
            } else {
                plane.extend(row.chunks_exact(3 * GRID).map(|p| p[order[c]]));
                // The last grid pixel of a row that is not a whole group.
                if w % GRID != 0 {
                    plane.push(row[3 * (GRID * (cols - 1)) + order[c]]);
                }
            }
        }
    }
    let channel = |c: usize| -> &[u8] { &scratch.grid[if planes == 1 { 0 } else { c }] };
    let gray = [1.0 / 3f32.sqrt(); 3];
    let (first, second) = if bpp == 1 {
        (gray, gray)
    } else {
        // Sums for the difference covariance (6 unique entries) over the
        // pairs of grid pixels side by side and one above the other. Every
        // term is a product of two differences of bytes, so the sums are
        // integers far below 2^53: summed exactly in integers and converted
        // once, they equal any f64 summation of them.
        let mut dsum = [0i64; 6];
        let (mut nd, g) = (0usize, [channel(0), channel(1), channel(2)]);
        for j in (0..rows).filter(|_| cols > 0) {
            let row = |c: usize, j: usize| &g[c][j * cols..][..cols];
            let here = [row(0, j), row(1, j), row(2, j)];
            let right = [&here[0][1..], &here[1][1..], &here[2][1..]];
            add_difference_products(here, right, &mut dsum);
            nd += cols - 1;
            if j + 1 < rows {
                add_difference_products(here, [row(0, j + 1), row(1, j + 1), row(2, j + 1)], &mut dsum);
                nd += cols;
            }
        }
        if nd == 0 {
            (gray, gray)
        } else {
            let d = dsum.map(|s| s as f64 / nd as f64);
            let v1 = principal_direction(&d);
            (v1, second_direction(&d, &v1))
        }
    };
    let (g, samples) = ([channel(0), channel(1), channel(2)], &mut scratch.samples);
    let mut make = |weights: [f32; 3]| {
        let k = weights.map(f64::from);
        samples.clear();
        samples.extend(
            g[0].iter()
                .zip(g[1])
                .zip(g[2])
                .map(|((&r, &gr), &b)| (k[0] * r as f64 + k[1] * gr as f64 + k[2] * b as f64) as f32),
        );
        let (q1, med, q3) = quartiles(samples);
        Projection {
            weights,
            mean: med,
            std: ((q3 - q1) / 1.349).max(MIN_STD),
        }
    };
    [make(first), make(second)]
}

/// Scratch space of [`choose_projections`], reused between frames.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    /// The sampling grid's pixels, one plane per channel (R, G, B).
    grid: [Vec<u8>; 3],
    /// The projected grid values.
    samples: Vec<f32>,
}

/// Adds to `s` the products (xx, xy, xz, yy, yz, zz) of the channel
/// differences `b − a`, over the pixels of the shorter of the two (each a
/// row of the three channel planes).
fn add_difference_products(a: [&[u8]; 3], b: [&[u8]; 3], s: &mut [i64; 6]) {
    let n = a[0].len().min(b[0].len());
    // In i32 a block at a time: BLOCK · 2 · 255² < 2^31.
    const BLOCK: usize = 8192;
    for start in (0..n).step_by(BLOCK) {
        let end = (start + BLOCK).min(n);
        let [a0, a1, a2] = a.map(|p| &p[start..end]);
        let [b0, b1, b2] = b.map(|p| &p[start..end]);
        let mut t = [0i32; 6];
        for i in 0..end - start {
            let d0 = b0[i] as i32 - a0[i] as i32;
            let d1 = b1[i] as i32 - a1[i] as i32;
            let d2 = b2[i] as i32 - a2[i] as i32;
            t[0] += d0 * d0;
            t[1] += d0 * d1;
            t[2] += d0 * d2;
            t[3] += d1 * d1;
            t[4] += d1 * d2;
            t[5] += d2 * d2;
        }
        for (s, t) in s.iter_mut().zip(t) {
            *s += t as i64;
        }
    }
}

/// The values of rank ⌊n/4⌋, ⌊n/2⌋ and ⌊3n/4⌋ (0-based, ascending) of the
/// `n` values in `v` (reordered): one selection for the median, then one in
/// each half it leaves. `v` must not be empty.
fn quartiles(v: &mut [f32]) -> (f32, f32, f32) {
    let n = v.len();
    let (lo, &mut med, hi) = v.select_nth_unstable_by(n / 2, f32::total_cmp);
    let q1 = if n / 4 < n / 2 {
        *lo.select_nth_unstable_by(n / 4, f32::total_cmp).1
    } else {
        med
    };
    let k3 = 3 * n / 4 - n / 2;
    let q3 = if k3 > 0 {
        *hi.select_nth_unstable_by(k3 - 1, f32::total_cmp).1
    } else {
        med
    };
    (q1, med, q3)
}

/// The principal direction of `c` within the plane orthogonal to `v1`
/// (power iteration with v₁ projected out at each step), signed so the
/// weights sum to ≥ 0 (or the first non-zero weight is positive when they
/// sum to 0).
fn second_direction(c: &[f64; 6], v1: &[f32; 3]) -> [f32; 3] {
    let u = v1.map(|x| x as f64);
    let project_out = |v: [f64; 3]| {
        let d = v[0] * u[0] + v[1] * u[1] + v[2] * u[2];
        [v[0] - d * u[0], v[1] - d * u[1], v[2] - d * u[2]]
    };
    // Start from the axis least aligned with v1.
    let k = (0..3).min_by(|&a, &b| u[a].abs().total_cmp(&u[b].abs())).unwrap_or(0);
    let mut v = [0.0; 3];
    v[k] = 1.0;
    v = project_out(v);
    for _ in 0..32 {
        let m = project_out(mat_vec(c, &v));
        let norm = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
        if norm < 1e-12 {
            break;
        }
        v = m.map(|x| x / norm);
    }
    let norm = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt().max(1e-12);
    v = v.map(|x| x / norm);
    let sum = v[0] + v[1] + v[2];
    if sum < -1e-9 || (sum.abs() <= 1e-9 && v[0] < 0.0) {
        v = v.map(|x| -x);
    }
    v.map(|x| x as f32)
}

/// The sums of each 2×2 block of a frame, channel by channel in the frame's
/// byte order (one plane for gray frames): ⌊W/2⌋ × ⌊H/2⌋ blocks (an odd
/// last column or row is dropped). Computed once per frame and shared by
/// both passes' projections ([`project_downsample`]) and point samples
/// ([`BlockSampler`]), so the frame's interleaved bytes are read once.
#[derive(Clone, Debug, Default)]
pub struct BlockSums {
    /// One plane per byte of a pixel, row-major, ⌊W/2⌋ per row.
    sums: [Vec<u16>; 3],
    format: Option<PixelFormat>,
    w_half: usize,
    h_half: usize,
}

impl BlockSums {
    /// Fills the sums of `frame`'s blocks (reusing the planes).
    pub fn compute(&mut self, frame: &Frame) {
        let (w2, h2) = (frame.width() / 2, frame.height() / 2);
        let bpp = frame.meta().format.bytes_per_pixel();
        (self.w_half, self.h_half) = (w2, h2);
        self.format = Some(frame.meta().format);
        let planes = self.planes();
        for (c, plane) in self.sums.iter_mut().enumerate() {
            plane.clear();
            plane.resize(if c < planes { w2 * h2 } else { 0 }, 0);
        }
        if w2 == 0 {
            return;
        }
        let [p0, p1, p2] = &mut self.sums;
        for y in 0..h2 {
            let (r0, r1) = (frame.row(2 * y), frame.row(2 * y + 1));
            if bpp == 1 {
                let out = &mut p0[y * w2..][..w2];
                for ((o, a), b) in out.iter_mut().zip(r0.chunks_exact(2)).zip(r1.chunks_exact(2)) {
                    *o = a[0] as u16 + a[1] as u16 + b[0] as u16 + b[1] as u16;
                }
            } else {
                let (o0, o1, o2) = (
                    &mut p0[y * w2..][..w2],
                    &mut p1[y * w2..][..w2],
                    &mut p2[y * w2..][..w2],
                );
                let blocks = r0.chunks_exact(6).zip(r1.chunks_exact(6));
                for ((((a, b), s0), s1), s2) in blocks.zip(o0.iter_mut()).zip(o1.iter_mut()).zip(o2.iter_mut()) {
                    *s0 = a[0] as u16 + a[3] as u16 + b[0] as u16 + b[3] as u16;
                    *s1 = a[1] as u16 + a[4] as u16 + b[1] as u16 + b[4] as u16;
                    *s2 = a[2] as u16 + a[5] as u16 + b[2] as u16 + b[5] as u16;
                }
            }
        }
    }

    /// The blocks' sums of R, G and B (a gray frame's one plane three
    /// times), each row-major with [`size`](Self::size)`.0` blocks per row;
    /// `None` before the first [`compute`](Self::compute).
    pub fn rgb_planes(&self) -> Option<[&[u16]; 3]> {
        match self.format? {
            PixelFormat::Gray8 => Some([&self.sums[0][..]; 3]),
            format => Some(channel_order(format).map(|c| &self.sums[c][..])),
        }
    }

    /// Half-resolution size (blocks across, blocks down).
    pub fn size(&self) -> (usize, usize) {
        (self.w_half, self.h_half)
    }

    /// Planes in use: one for a gray frame, three otherwise.
    fn planes(&self) -> usize {
        if self.format == Some(PixelFormat::Gray8) {
            1
        } else {
            3
        }
    }

    /// The weight of each plane (byte position of a pixel) for `p`, times
    /// `scale`: gray frames weigh their one plane by the weights' sum.
    fn plane_weights(&self, p: &Projection, scale: f32) -> [f32; 3] {
        let mut k = [0f32; 3];
        match self.format {
            Some(PixelFormat::Gray8) => k[0] = (p.weights[0] + p.weights[1] + p.weights[2]) * scale,
            Some(format) => {
                // order[ch] is the byte position of channel ch (R, G, B).
                for (ch, &pos) in channel_order(format).iter().enumerate() {
                    k[pos] = p.weights[ch] * scale;
                }
            }
            None => {}
        }
        k
    }
}

/// Reads the projected value (before normalisation and clamping, so in the
/// frame's own grey levels) of the 2×2 block behind a half-resolution
/// pixel: the weighted sum of its four pixels' channels over 4. The planes'
/// weights are worked out once, at [`BlockSampler::new`], so that the
/// detector's many point samples cost only the reads.
pub struct BlockSampler<'a> {
    sums: &'a BlockSums,
    /// Weight of each plane (one for gray, the weights' sum), divided by 4.
    k: [f32; 3],
}

impl<'a> BlockSampler<'a> {
    /// The block sums this sampler reads.
    pub fn sums(&self) -> &'a BlockSums {
        self.sums
    }

    /// The sampler of the frame behind `sums`, projected with `p`.
    pub fn new(sums: &'a BlockSums, p: &Projection) -> Self {
        BlockSampler {
            k: sums.plane_weights(p, 0.25),
            sums,
        }
    }

    /// The per-plane weights this sampler applies (see
    /// [`at_bilinear_pair`](Self::at_bilinear_pair)).
    pub fn weights(&self) -> [f32; 3] {
        self.k
    }

    /// The block values interpolated bilinearly at half-resolution
    /// position (`x`, `y`) (block (i, j) at (i, j)): the four blocks around
    /// it weighted by the distances, as [`at`](Self::at) of each would be
    /// (the weights and the projection are linear, so the planes are
    /// interpolated first and weighted once), in this sampler's projection
    /// and, from the same four blocks, in the projection whose plane weights
    /// are `other` (from another sampler of the same sums,
    /// [`weights`](Self::weights)); the second value is 0 without `other`.
    /// `None` unless all four blocks are inside the frame (so not on the
    /// last block column or row).
    #[inline]
    pub fn at_bilinear_pair(&self, x: f32, y: f32, other: Option<&[f32; 3]>) -> Option<(f32, f32)> {
        let s = self.sums;
        if !(x >= 0.0 && y >= 0.0) {
            return None;
        }
        let (x0, y0) = (x as usize, y as usize);
        if x0 + 1 >= s.w_half || y0 + 1 >= s.h_half {
            return None;
        }
        let (ax, ay) = (x - x0 as f32, y - y0 as f32);
        let (w00, w10, w01, w11) = ((1.0 - ax) * (1.0 - ay), ax * (1.0 - ay), (1.0 - ax) * ay, ax * ay);
        let i = y0 * s.w_half + x0;
        let j = i + s.w_half;
        let ko = other.copied().unwrap_or([0.0; 3]);
        let (mut sum, mut sum_other) = (0.0, 0.0);
        for ((plane, &k), &k2) in s.sums[..s.planes()].iter().zip(&self.k).zip(&ko) {
            let v =
                w00 * plane[i] as f32 + w10 * plane[i + 1] as f32 + w01 * plane[j] as f32 + w11 * plane[j + 1] as f32;
            sum += k * v;
            sum_other += k2 * v;
        }
        Some((sum, sum_other))
    }

    /// The block value at half-resolution pixel (`xh`, `yh`); `None` when
    /// the block's last column or row is outside the frame.
    #[inline]
    pub fn at(&self, xh: usize, yh: usize) -> Option<f32> {
        let s = self.sums;
        if xh >= s.w_half || yh >= s.h_half {
            return None;
        }
        let i = yh * s.w_half + xh;
        if s.planes() == 1 {
            return Some(s.sums[0][i] as f32 * self.k[0]);
        }
        let mut sum = 0.0;
        for (plane, &k) in s.sums.iter().zip(&self.k) {
            sum += k * plane[i] as f32;
        }
        Some(sum)
    }
}

/// Index of R, G, B within a pixel of `format`.
fn channel_order(format: PixelFormat) -> [usize; 3] {
    match format {
        PixelFormat::Bgr8 => [2, 1, 0],
        _ => [0, 1, 2],
    }
}

fn mat_vec(c: &[f64; 6], v: &[f64; 3]) -> [f64; 3] {
    [
        c[0] * v[0] + c[1] * v[1] + c[2] * v[2],
        c[1] * v[0] + c[3] * v[1] + c[4] * v[2],
        c[2] * v[0] + c[4] * v[1] + c[5] * v[2],
    ]
}

/// Principal eigenvector of a symmetric 3×3 matrix by power iteration from
/// the gray direction; signed so the weights sum to ≥ 0.
fn principal_direction(c: &[f64; 6]) -> [f32; 3] {
    let mut v = [1.0 / 3f64.sqrt(); 3];
    for _ in 0..32 {
        let m = mat_vec(c, &v);
        let norm = (m[0] * m[0] + m[1] * m[1] + m[2] * m[2]).sqrt();
        if norm < 1e-12 {
            return [1.0 / 3f32.sqrt(); 3];
        }
        v = m.map(|x| x / norm);
    }
    if v[0] + v[1] + v[2] < 0.0 {
        v = v.map(|x| -x);
    }
    v.map(|x| x as f32)
}

/// Projects the frame behind `sums` with `p` at half resolution into `dst`
/// (⌊W/2⌋ × ⌊H/2⌋; an odd last column or row is dropped).
///
/// Each output pixel is `clamp(round(128 + (Σ_c w_c·mean_c − mean)·TARGET_STD/std), 0, 255)`
/// where `mean_c` is channel c's mean over the 2×2 block; computed in 16.16
/// fixed point (weights rounded to 1/65536 after folding in the scale).
pub fn project_downsample(sums: &BlockSums, p: &Projection, dst: &mut Plane) {
    let (w2, h2) = sums.size();
    dst.reset(w2, h2);
    if w2 == 0 || h2 == 0 {
        return;
    }
    let gain = TARGET_STD / p.std.max(1.0);
    // Scale per plane for a 2×2 *sum* (hence /4), in 16.16 fixed point.
    let fix = |v: f32| (v * 65536.0).round() as i32;
    let k = sums.plane_weights(p, gain / 4.0).map(fix);
    let bias = fix(128.0 - p.mean * gain) + (1 << 15);
    let out = dst.data_mut();
    if sums.planes() == 1 {
        for (o, &s) in out.iter_mut().zip(&sums.sums[0]) {
            *o = ((s as i32 * k[0] + bias) >> 16).clamp(0, 255) as u8;
        }
    } else {
        let [s0, s1, s2] = &sums.sums;
        for (((o, &a), &b), &c) in out.iter_mut().zip(s0).zip(s1).zip(s2) {
            *o = ((a as i32 * k[0] + b as i32 * k[1] + c as i32 * k[2] + bias) >> 16).clamp(0, 255) as u8;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pipetrack_common::FrameBuf;

    /// `f` projected with `p` at half resolution.
    fn downsample(f: &FrameBuf, p: &Projection) -> Plane {
        let mut sums = BlockSums::default();
        sums.compute(&f.view());
        let mut d = Plane::default();
        project_downsample(&sums, p, &mut d);
        d
    }

    /// A frame whose left half is one colour and right half another.
    fn two_tone(a: [u8; 3], b: [u8; 3], format: PixelFormat) -> FrameBuf {
        let (w, h) = (64u32, 32u32);
        let mut f = FrameBuf::new(w, h, format);
        for y in 0..h as usize {
            for x in 0..w as usize {
                let c = if x < 32 { a } else { b };
                let c = if format == PixelFormat::Bgr8 {
                    [c[2], c[1], c[0]]
                } else {
                    c
                };
                f.data[(y * w as usize + x) * 3..][..3].copy_from_slice(&c);
            }
        }
        f
    }

    #[test]
    fn picks_the_channel_that_carries_the_contrast() {
        // Red and blue are equal on both sides; only green differs.
        let f = two_tone([50, 60, 200], [50, 160, 200], PixelFormat::Rgb8);
        let p = choose_projection(&f.view());
        assert!(p.weights[1] > 0.99, "{:?}", p.weights);
    }

    #[test]
    fn rgb_and_bgr_give_the_same_projection_and_output() {
        let a = two_tone([200, 40, 10], [20, 90, 120], PixelFormat::Rgb8);
        let b = two_tone([200, 40, 10], [20, 90, 120], PixelFormat::Bgr8);
        let (pa, pb) = (choose_projection(&a.view()), choose_projection(&b.view()));
        assert_eq!(pa, pb);
        let (da, db) = (downsample(&a, &pa), downsample(&b, &pb));
        assert_eq!(da, db);
        assert_eq!((da.width(), da.height()), (32, 16));
    }

    #[test]
    fn output_is_normalised_around_128() {
        let f = two_tone([10, 10, 10], [30, 30, 30], PixelFormat::Rgb8);
        let p = choose_projection(&f.view());
        let d = downsample(&f, &p);
        let (lo, hi) = (d.get(0, 0) as i32, d.get(31, 0) as i32);
        // Two equal halves: the (upper) median is the bright half, which maps
        // to 128; the dark half is one interquartile range (1.349 σ) below.
        assert_eq!(hi, 128);
        assert!((lo - (128 - 54)).abs() <= 1, "{lo} {hi}");
    }

    #[test]
    fn odd_sizes_drop_the_last_column_and_row() {
        let f = FrameBuf::from_vec(5, 3, PixelFormat::Gray8, vec![7; 15]).unwrap();
        let p = choose_projection(&f.view());
        let d = downsample(&f, &p);
        assert_eq!((d.width(), d.height()), (2, 1));
        // A flat frame maps to mid-grey.
        assert!(d.data().iter().all(|&v| v == 128), "{:?}", d.data());
    }

    #[test]
    fn block_sampler_reads_the_weighted_mean_of_each_2x2_block() {
        // Pixel (x, y) of a 5×3 frame holds channels (x, y, x + y) + 10·k;
        // RGB, BGR (the same colours in the other byte order) and gray.
        let p = Projection {
            weights: [0.5, 0.3, 0.2],
            mean: 0.0,
            std: 1.0,
        };
        let colour = |x: usize, y: usize| [10 + x as u8, 20 + y as u8, 30 + (x + y) as u8];
        let weighted = |c: [u8; 3]| 0.5 * c[0] as f32 + 0.3 * c[1] as f32 + 0.2 * c[2] as f32;
        let (w, h) = (5usize, 3usize);
        for format in [PixelFormat::Rgb8, PixelFormat::Bgr8, PixelFormat::Gray8] {
            let mut data = Vec::new();
            for y in 0..h {
                for x in 0..w {
                    let c = colour(x, y);
                    match format {
                        PixelFormat::Rgb8 => data.extend_from_slice(&c),
                        PixelFormat::Bgr8 => data.extend_from_slice(&[c[2], c[1], c[0]]),
                        PixelFormat::Gray8 => data.push(c[0]),
                    }
                }
            }
            let f = FrameBuf::from_vec(w as u32, h as u32, format, data).unwrap();
            let mut sums = BlockSums::default();
            sums.compute(&f.view());
            let s = BlockSampler::new(&sums, &p);
            for (xh, yh) in [(0usize, 0usize), (1, 0)] {
                let mut want = 0.0;
                for (x, y) in [(2 * xh, 0), (2 * xh + 1, 0), (2 * xh, 1), (2 * xh + 1, 1)] {
                    want += match format {
                        // Gray: the one channel times the weights' sum (1).
                        PixelFormat::Gray8 => colour(x, y)[0] as f32,
                        _ => weighted(colour(x, y)),
                    } / 4.0;
                }
                let got = s.at(xh, yh).unwrap();
                assert!((got - want).abs() < 1e-4, "{format:?} ({xh}, {yh}): {got} vs {want}");
                // The block's mean colour in R, G, B order whatever the
                // byte order (a gray frame's one channel three times).
                let mut mean = [0f32; 3];
                for (x, y) in [(2 * xh, 0), (2 * xh + 1, 0), (2 * xh, 1), (2 * xh + 1, 1)] {
                    let c = colour(x, y);
                    let c = if format == PixelFormat::Gray8 { [c[0]; 3] } else { c };
                    for (m, v) in mean.iter_mut().zip(c) {
                        *m += v as f32 / 4.0;
                    }
                }
                let planes = s.sums().rgb_planes().unwrap();
                let got = planes.map(|p| p[yh * sums.size().0 + xh] as f32 / 4.0);
                assert_eq!(got, mean, "{format:?} ({xh}, {yh})");
            }
            // The odd last column and row have no full block.
            assert_eq!(s.at(2, 0), None, "{format:?}");
            assert_eq!(s.at(0, 1), None, "{format:?}");
        }
    }

    /// The projections as first written: every grid pixel read from the
    /// frame in f64, the difference covariance summed in f64.
    fn direct_projections(frame: &Frame) -> [Projection; 2] {
        let (w, h) = (frame.width(), frame.height());
        let bpp = frame.meta().format.bytes_per_pixel();
        let order = channel_order(frame.meta().format);
        let px = |y: usize, x: usize| -> [f64; 3] {
            let row = frame.row(y);
            if bpp == 1 {
                [row[x] as f64; 3]
            } else {
                [0, 1, 2].map(|c| row[3 * x + order[c]] as f64)
            }
        };
        let (mut d, mut nd) = ([0f64; 6], 0f64);
        let mut add = |a: [f64; 3], b: [f64; 3]| {
            let v = [b[0] - a[0], b[1] - a[1], b[2] - a[2]];
            let terms = [
                v[0] * v[0],
                v[0] * v[1],
                v[0] * v[2],
                v[1] * v[1],
                v[1] * v[2],
                v[2] * v[2],
            ];
            for (s, t) in d.iter_mut().zip(terms) {
                *s += t;
            }
            nd += 1.0;
        };
        for y in (0..h).step_by(GRID) {
            for x in (0..w).step_by(GRID) {
                if x + GRID < w {
                    add(px(y, x), px(y, x + GRID));
                }
                if y + GRID < h {
                    add(px(y, x), px(y + GRID, x));
                }
            }
        }
        let gray = [1.0 / 3f32.sqrt(); 3];
        let (v1, v2) = if bpp == 1 || nd == 0.0 {
            (gray, gray)
        } else {
            let c = d.map(|s| s / nd);
            let v1 = principal_direction(&c);
            (v1, second_direction(&c, &v1))
        };
        [v1, v2].map(|weights| {
            let mut v = Vec::new();
            for y in (0..h).step_by(GRID) {
                for x in (0..w).step_by(GRID) {
                    let c = px(y, x);
                    v.push((weights[0] as f64 * c[0] + weights[1] as f64 * c[1] + weights[2] as f64 * c[2]) as f32);
                }
            }
            let (q1, med, q3) = quartiles(&mut v);
            Projection {
                weights,
                mean: med,
                std: ((q3 - q1) / 1.349).max(MIN_STD),
            }
        })
    }

    #[test]
    fn bilinear_pair_interpolates_the_blocks_in_both_projections() {
        // A 12×8 RGB frame (6×4 blocks) of pseudo-random colours; two
        // projections of it. At a block the pair reads that block in each;
        // between blocks, the distance-weighted mean of the four around; on
        // the last block column or row, or left of or above the first,
        // nothing (one of the four would be outside).
        let (w, h) = (12usize, 8usize);
        let data: Vec<u8> = (0..w * h * 3).map(|i| (i * 37 % 251) as u8).collect();
        let f = FrameBuf::from_vec(w as u32, h as u32, PixelFormat::Rgb8, data).unwrap();
        let mut sums = BlockSums::default();
        sums.compute(&f.view());
        let proj = |weights| Projection {
            weights,
            mean: 0.0,
            std: 1.0,
        };
        let a = BlockSampler::new(&sums, &proj([0.6, 0.3, 0.1]));
        let b = BlockSampler::new(&sums, &proj([-0.2, 0.7, 0.5]));
        let kb = b.weights();
        let lerp = |s: &BlockSampler, x: f32, y: f32| {
            let (x0, y0) = (x.floor() as usize, y.floor() as usize);
            let (ax, ay) = (x - x0 as f32, y - y0 as f32);
            let at = |i, j| s.at(i, j).unwrap();
            (1.0 - ay) * ((1.0 - ax) * at(x0, y0) + ax * at(x0 + 1, y0))
                + ay * ((1.0 - ax) * at(x0, y0 + 1) + ax * at(x0 + 1, y0 + 1))
        };
        for (x, y) in [
            (0.0f32, 0.0f32),
            (2.0, 1.0),
            (4.0, 2.0),
            (0.5, 0.5),
            (1.25, 2.75),
            (4.9, 0.1),
        ] {
            let (va, vb) = a.at_bilinear_pair(x, y, Some(&kb)).unwrap();
            let (wa, wb) = (lerp(&a, x, y), lerp(&b, x, y));
            assert!(
                (va - wa).abs() < 1e-3 && (vb - wb).abs() < 1e-3,
                "({x}, {y}): {va} {vb} vs {wa} {wb}"
            );
            assert_eq!(a.at_bilinear_pair(x, y, None).unwrap(), (va, 0.0));
        }
        for (x, y) in [
            (5.0f32, 0.0f32),
            (0.0, 3.0),
            (5.5, 1.0),
            (-0.1, 1.0),
            (1.0, -0.1),
            (f32::NAN, 1.0),
        ] {
            assert_eq!(a.at_bilinear_pair(x, y, Some(&kb)), None, "({x}, {y})");
        }
    }

    #[test]
    fn projections_equal_the_direct_computation_at_every_size_and_format() {
        // Sizes whose width is and is not a multiple of the grid (the last
        // grid column of a row), down to one pixel; pseudo-random colours.
        let mut scratch = Scratch::default();
        for (w, h) in [(1usize, 1usize), (4, 4), (5, 3), (7, 9), (13, 6), (16, 17), (61, 47)] {
            for format in [PixelFormat::Rgb8, PixelFormat::Bgr8, PixelFormat::Gray8] {
                let n = w * h * format.bytes_per_pixel();
                let data = (0..n).map(|i| ((i * 2_654_435_761) >> 7) as u8).collect();
                let f = FrameBuf::from_vec(w as u32, h as u32, format, data).unwrap();
                let got = choose_projections(&f.view(), &mut scratch);
                assert_eq!(got, direct_projections(&f.view()), "{w}×{h} {format:?}");
            }
        }
    }

    #[test]
    fn block_sums_hold_each_blocks_byte_sums() {
        // 5×3: two whole blocks across, one down; the odd column and row go.
        let data: Vec<u8> = (0..5 * 3 * 3).map(|i| (i * 7 % 251) as u8).collect();
        let f = FrameBuf::from_vec(5, 3, PixelFormat::Rgb8, data.clone()).unwrap();
        let mut sums = BlockSums::default();
        sums.compute(&f.view());
        assert_eq!(sums.size(), (2, 1));
        for xh in 0..2 {
            for byte in 0..3 {
                let at = |x: usize, y: usize| data[(y * 5 + x) * 3 + byte] as u16;
                let want = at(2 * xh, 0) + at(2 * xh + 1, 0) + at(2 * xh, 1) + at(2 * xh + 1, 1);
                assert_eq!(sums.sums[byte][xh], want, "block {xh} byte {byte}");
            }
        }
    }

    #[test]
    fn quartiles_match_a_full_sort() {
        for n in [1usize, 2, 3, 4, 5, 7, 8, 100, 1001] {
            let v: Vec<f32> = (0..n).map(|i| ((i * 7919) % 1009) as f32 * 0.5 - 100.0).collect();
            let mut sorted = v.clone();
            sorted.sort_by(f32::total_cmp);
            let want = (sorted[n / 4], sorted[n / 2], sorted[3 * n / 4]);
            assert_eq!(quartiles(&mut v.clone()), want, "n = {n}");
        }
    }
}
