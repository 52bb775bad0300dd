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
    choose_projections(frame, &mut Vec::new())[0]
}

/// The first and the second principal directions of the colour differences
/// (the second is orthogonal to the first: the hue contrast that brightness
/// hides), each with its normalisation. For gray frames both are the gray
/// projection.
///
/// The normalisation is robust: `mean` is the median and `std` the
/// interquartile range / 1.349 of the projected grid samples (at least
/// [`MIN_STD`]), so marine snow and a few bright or dark blobs do not shrink
/// the pipe's contrast. `samples` is scratch space, reused between frames.
pub fn choose_projections(frame: &Frame, samples: &mut Vec<f32>) -> [Projection; 2] {
    let (w, h) = (frame.width(), frame.height());
    let bpp = frame.meta().format.bytes_per_pixel();
    // Sums for the difference covariance (6 unique entries) and value stats.
    let mut dsum = [0f64; 6];
    let mut nd = 0f64;
    let order = channel_order(frame.meta().format);
    let px = |row: &[u8], x: usize| -> [f64; 3] {
        if bpp == 1 {
            let v = row[x] as f64;
            [v, v, v]
        } else {
            let p = &row[x * 3..x * 3 + 3];
            [p[order[0]] as f64, p[order[1]] as f64, p[order[2]] as f64]
        }
    };
    let mut y = 0;
    while y < h {
        let row = frame.row(y);
        let below = (y + GRID < h).then(|| frame.row(y + GRID));
        let mut x = 0;
        while x < w {
            let c = px(row, x);
            if x + GRID < w {
                let r = px(row, x + GRID);
                accumulate_sq(&mut dsum, &[r[0] - c[0], r[1] - c[1], r[2] - c[2]]);
                nd += 1.0;
            }
            if let Some(b) = below {
                let d = px(b, x);
                accumulate_sq(&mut dsum, &[d[0] - c[0], d[1] - c[1], d[2] - c[2]]);
                nd += 1.0;
            }
            x += GRID;
        }
        y += GRID;
    }
    let gray = [1.0 / 3f32.sqrt(); 3];
    let (first, second) = if bpp == 1 || nd == 0.0 {
        (gray, gray)
    } else {
        let d = dsum.map(|s| s / nd);
        let v1 = principal_direction(&d);
        (v1, second_direction(&d, &v1))
    };
    let mut make = |weights: [f32; 3]| {
        samples.clear();
        let mut y = 0;
        while y < h {
            let row = frame.row(y);
            let mut x = 0;
            while x < w {
                let c = px(row, x);
                samples.push((weights[0] as f64 * c[0] + weights[1] as f64 * c[1] + weights[2] as f64 * c[2]) as f32);
                x += GRID;
            }
            y += GRID;
        }
        let (q1, med, q3) = quartiles(samples);
        Projection {
            weights,
            mean: med,
            std: ((q3 - q1) / 1.349).max(MIN_STD),
        }
    };
    [make(first), make(second)]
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

/// Reads the projected value (before normalisation and clamping, so in the
/// frame's own grey levels) of the 2×2 block behind a half-resolution
/// pixel: the weighted sum of its four pixels' channels over 4. The frame's
/// layout and the weights are looked up once, at [`BlockSampler::new`], so
/// that the detector's many point samples cost only the reads.
pub struct BlockSampler<'a> {
    data: &'a [u8],
    stride: usize,
    bpp: usize,
    /// Weight of each byte of a pixel (one byte for gray, the weights'
    /// sum), divided by 4.
    k: [f32; 3],
    /// Half-resolution size: blocks whose 2×2 pixels lie in the frame.
    w_half: usize,
    h_half: usize,
}

impl<'a> BlockSampler<'a> {
    /// The sampler of `frame` projected with `p`.
    pub fn new(frame: &Frame<'a>, p: &Projection) -> Self {
        let bpp = frame.meta().format.bytes_per_pixel();
        let mut k = [0f32; 3];
        if bpp == 1 {
            k[0] = (p.weights[0] + p.weights[1] + p.weights[2]) / 4.0;
        } else {
            for (ch, &pos) in channel_order(frame.meta().format).iter().enumerate() {
                k[pos] = p.weights[ch] / 4.0;
            }
        }
        BlockSampler {
            data: frame.data(),
            stride: frame.meta().stride as usize,
            bpp,
            k,
            w_half: frame.width() / 2,
            h_half: frame.height() / 2,
        }
    }

    /// The block value at half-resolution pixel (`xh`, `yh`); `None` when
    /// the block's last column or row is outside the frame.
    #[inline]
    pub fn at(&self, xh: usize, yh: usize) -> Option<f32> {
        if xh >= self.w_half || yh >= self.h_half {
            return None;
        }
        let (x, y) = (2 * xh, 2 * yh);
        let (r0, r1) = (y * self.stride + x * self.bpp, (y + 1) * self.stride + x * self.bpp);
        let b = self.bpp;
        let sum = if b == 1 {
            let d = self.data;
            (d[r0] as f32 + d[r0 + 1] as f32 + d[r1] as f32 + d[r1 + 1] as f32) * self.k[0]
        } else {
            let (a, c) = (&self.data[r0..r0 + 2 * b], &self.data[r1..r1 + 2 * b]);
            let mut sum = 0.0;
            for (i, &k) in self.k.iter().enumerate() {
                sum += k * (a[i] as f32 + a[b + i] as f32 + c[i] as f32 + c[b + i] as f32);
            }
            sum
        };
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

/// Adds the outer product of `v` with itself to the 6 unique entries
/// (xx, xy, xz, yy, yz, zz).
fn accumulate_sq(s: &mut [f64; 6], v: &[f64; 3]) {
    s[0] += v[0] * v[0];
    s[1] += v[0] * v[1];
    s[2] += v[0] * v[2];
    s[3] += v[1] * v[1];
    s[4] += v[1] * v[2];
    s[5] += v[2] * v[2];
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

/// Projects `frame` with `p` and downsamples it 2×2 into `dst`
/// (⌊W/2⌋ × ⌊H/2⌋; an odd last column or row is dropped).
///
/// Each output pixel is `clamp(round(128 + (Σ_c w_c·mean_c − mean)·TARGET_STD/std), 0, 255)`
/// where `mean_c` is channel c's mean over the 2×2 block; computed in 16.16
/// fixed point (weights rounded to 1/65536 after folding in the scale).
pub fn project_downsample(frame: &Frame, p: &Projection, dst: &mut Plane) {
    let (w2, h2) = (frame.width() / 2, frame.height() / 2);
    dst.reset(w2, h2);
    if w2 == 0 || h2 == 0 {
        return;
    }
    let gain = TARGET_STD / p.std.max(1.0);
    // Scale per channel for a 2×2 *sum* (hence /4), in 16.16 fixed point.
    let fix = |v: f32| (v * 65536.0).round() as i32;
    let bpp = frame.meta().format.bytes_per_pixel();
    let order = channel_order(frame.meta().format);
    let mut k = [0i32; 3];
    if bpp == 1 {
        let sum_w = p.weights.iter().sum::<f32>();
        k[0] = fix(sum_w * gain / 4.0);
    } else {
        // order[ch] is the byte position of channel ch (R, G, B) in a pixel.
        for (ch, &pos) in order.iter().enumerate() {
            k[pos] = fix(p.weights[ch] * gain / 4.0);
        }
    }
    let bias = fix(128.0 - p.mean * gain) + (1 << 15);
    for y in 0..h2 {
        let r0 = frame.row(2 * y);
        let r1 = frame.row(2 * y + 1);
        let out = dst.row_mut(y);
        if bpp == 1 {
            for (x, o) in out.iter_mut().enumerate() {
                let s = r0[2 * x] as i32 + r0[2 * x + 1] as i32 + r1[2 * x] as i32 + r1[2 * x + 1] as i32;
                *o = ((s * k[0] + bias) >> 16).clamp(0, 255) as u8;
            }
        } else {
            for ((o, a), b) in out.iter_mut().zip(r0.chunks_exact(6)).zip(r1.chunks_exact(6)) {
                let s0 = a[0] as i32 + a[3] as i32 + b[0] as i32 + b[3] as i32;
                let s1 = a[1] as i32 + a[4] as i32 + b[1] as i32 + b[4] as i32;
                let s2 = a[2] as i32 + a[5] as i32 + b[2] as i32 + b[5] as i32;
                *o = ((s0 * k[0] + s1 * k[1] + s2 * k[2] + bias) >> 16).clamp(0, 255) as u8;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pipetrack_common::FrameBuf;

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
        let (mut da, mut db) = (Plane::default(), Plane::default());
        project_downsample(&a.view(), &pa, &mut da);
        project_downsample(&b.view(), &pb, &mut db);
        assert_eq!(da, db);
        assert_eq!((da.width(), da.height()), (32, 16));
    }

    #[test]
    fn output_is_normalised_around_128() {
        let f = two_tone([10, 10, 10], [30, 30, 30], PixelFormat::Rgb8);
        let p = choose_projection(&f.view());
        let mut d = Plane::default();
        project_downsample(&f.view(), &p, &mut d);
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
        let mut d = Plane::default();
        project_downsample(&f.view(), &p, &mut d);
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
            let view = f.view();
            let s = BlockSampler::new(&view, &p);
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
            }
            // The odd last column and row have no full block.
            assert_eq!(s.at(2, 0), None, "{format:?}");
            assert_eq!(s.at(0, 1), None, "{format:?}");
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
