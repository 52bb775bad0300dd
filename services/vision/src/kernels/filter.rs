//! Gaussian smoothing, bit-exact with OpenCV 5.1's
//! `cv2.GaussianBlur(img, (k, k), sigma)` for 8-bit planes (default border,
//! BORDER_REFLECT_101).
//!
//! # How OpenCV computes it (and so how this module does)
//! For 8-bit images OpenCV runs a separable fixed-point filter:
//! 1. **Kernel.** A 1-D kernel of `k` taps in `f64`: for `sigma ≤ 0` and
//!    `k ∈ {1, 3, 5, 7, 9}` fixed tables (`k = 5`: `[1, 4, 6, 4, 1] / 16`);
//!    otherwise `exp(−d² / (2σ²))` normalised to sum 1, with
//!    `σ = sigma` or, for `sigma ≤ 0`, `σ = 0.15·k + 0.35` (one fused
//!    multiply-add). It is quantised to 8 fractional bits (Q8) with error
//!    diffusion from the outer taps inwards (each tap `round_half_even(k_i ·
//!    256 + err)`, `err` carried on), mirrored, and the centre tap set so the
//!    taps sum to exactly 256.
//! 2. **Horizontal pass.** `H(x) = Σ_i q_i · src(x + i − r)`, exact in 16 bits
//!    (at most 255 · 256).
//! 3. **Vertical pass.** `V(y) = Σ_j q_j · H(y + j − r)` (Q16, exact in 32
//!    bits) and the output is `(V + 2^15) >> 16`: rounding half up.
//! 4. **Borders.** Indices outside the image are mirrored without repeating
//!    the edge (`… 2 1 | 0 1 2 … w−1 | w−2 w−3 …`), again and again for
//!    images smaller than the kernel; a 1-pixel-wide image is its own mirror.
//!
//! This was checked against OpenCV 5.1 for `k` = 1…21 with `sigma = 0` and
//! several `sigma > 0`, on image sizes down to 1×1.
//!
//! # How this module computes it fast
//! All taps share a power-of-two factor `g` (they sum to 256); the passes use
//! the taps divided by `g`, which changes no result: the final shift becomes
//! `16 − 2·log2 g`. When `g ≥ 16` (the `sigma = 0` kernels of size 3 and 5,
//! among others) the vertical sums fit 16 bits and both passes run in `u16`
//! lanes; otherwise the vertical pass runs in `u32` lanes. The symmetric
//! taps are paired (`q_i·(a + b)`) to halve the multiplies. Inner loops are
//! plain slice zips that the compiler vectorises.

use crate::Plane;

/// Reusable buffers and the cached kernel of [`gaussian_blur`].
///
/// Keep one per call site and pass it to every call: after the first frame
/// of a given size nothing is allocated.
#[derive(Clone, Debug, Default)]
pub struct GaussianScratch {
    /// `(ksize, sigma bits)` of the cached kernel.
    key: Option<(usize, u64)>,
    /// Q8 taps divided by their common power-of-two factor.
    taps: Vec<u16>,
    /// `16 − 2·log2(g)`: the shift that turns the reduced vertical sum into
    /// the output.
    shift: u32,
    /// One source row with `r` mirrored pixels on each side.
    padded: Vec<u8>,
    /// Left and right border source columns.
    border_cols: Vec<usize>,
    /// The horizontal pass of the whole plane (reduced taps).
    horiz: Vec<u16>,
    /// Vertical accumulator for the 32-bit path.
    acc: Vec<u32>,
}

/// OpenCV's `borderInterpolate(p, len, BORDER_REFLECT_101)`: mirrors `p`
/// into `0..len` without repeating the edge pixel, as many times as needed
/// (`-1 → 1`, `len → len − 2`, for `len = 2`: `-2 → 0`, `3 → 1`); `len == 1`
/// gives 0.
///
/// # Panics
/// When `len` is 0.
pub fn reflect101(p: isize, len: usize) -> usize {
    assert!(len > 0, "reflect101 of an empty range");
    let len = len as isize;
    if len == 1 {
        return 0;
    }
    let mut p = p;
    while p < 0 || p >= len {
        p = if p < 0 { -p } else { 2 * (len - 1) - p };
    }
    p as usize
}

/// The kernel size `cv2.GaussianBlur` uses for `ksize` and `sigma` on 8-bit
/// images: `ksize` itself when it is positive, otherwise (for `sigma > 0`)
/// `round_half_even(sigma · 3 · 2 + 1) | 1`.
///
/// # Panics
/// When the result would not be a positive odd number (even `ksize`, or
/// `ksize = 0` with `sigma ≤ 0`).
pub fn gaussian_ksize(ksize: usize, sigma: f64) -> usize {
    let k = if ksize == 0 && sigma > 0.0 {
        ((sigma * 3.0 * 2.0 + 1.0).round_ties_even() as usize) | 1
    } else {
        ksize
    };
    assert!(
        k % 2 == 1,
        "Gaussian kernel size must be odd and positive (got {ksize}, sigma {sigma})"
    );
    k
}

/// The 1-D Q8 Gaussian kernel OpenCV 5.1 uses for 8-bit images (rule 1 of
/// the module documentation): `ksize` taps summing to exactly 256.
///
/// `ksize` must be odd; `sigma ≤ 0` picks `σ = 0.15·ksize + 0.35` (or the
/// fixed tables for 1, 3, 5, 7, 9 taps). The exponential is the platform's
/// `f64::exp`; OpenCV uses a software `exp` that may differ in the last bit,
/// which could only matter if a scaled tap fell within ~1e-13 of a rounding
/// boundary.
///
/// # Panics
/// When `ksize` is even.
pub fn gaussian_kernel_q8(ksize: usize, sigma: f64) -> Vec<u16> {
    assert!(ksize % 2 == 1, "Gaussian kernel size must be odd (got {ksize})");
    let n = ksize;
    let fixed: Option<&[f64]> = match (sigma <= 0.0, n) {
        (true, 1) => Some(&[1.0]),
        (true, 3) => Some(&[0.25, 0.5, 0.25]),
        (true, 5) => Some(&[0.0625, 0.25, 0.375, 0.25, 0.0625]),
        (true, 7) => Some(&[0.03125, 0.109375, 0.21875, 0.28125, 0.21875, 0.109375, 0.03125]),
        (true, 9) => Some(&[
            4.0 / 256.0,
            13.0 / 256.0,
            30.0 / 256.0,
            51.0 / 256.0,
            60.0 / 256.0,
            51.0 / 256.0,
            30.0 / 256.0,
            13.0 / 256.0,
            4.0 / 256.0,
        ]),
        _ => None,
    };
    let half = n / 2;
    let real: Vec<f64> = match fixed {
        Some(t) => t.to_vec(),
        None => {
            let s = if sigma > 0.0 {
                sigma
            } else {
                (n as f64).mul_add(0.15, 0.35)
            };
            let scale2 = -0.125 / (s * s);
            // Outer half; x = 2·(tap − centre), so x²·scale2 = −d²/(2σ²).
            let outer: Vec<f64> = (0..half)
                .map(|i| {
                    let x = 2 * i as i64 + 1 - n as i64;
                    ((x * x) as f64 * scale2).exp()
                })
                .collect();
            let mut sum = 0.0f64;
            for &t in &outer {
                sum += t;
            }
            sum = sum * 2.0 + 1.0;
            let mul = 1.0 / sum;
            let mut k = vec![0.0; n];
            for (i, &t) in outer.iter().enumerate() {
                k[i] = t * mul;
                k[n - 1 - i] = t * mul;
            }
            k[half] = mul;
            k
        }
    };
    // Error-diffusion quantisation to Q8, outer taps first.
    let mut q = vec![0u16; n];
    let mut err = 0.0f64;
    let mut sum = 0i64;
    for i in 0..half {
        let adj = real[i] * 256.0 + err;
        let v = adj.round_ties_even();
        err = adj - v;
        q[i] = v as u16;
        q[n - 1 - i] = v as u16;
        sum += v as i64;
    }
    q[half] = (256 - 2 * sum) as u16;
    q
}

impl GaussianScratch {
    /// Makes the cached kernel the one for `ksize` (already resolved, odd)
    /// and `sigma`.
    fn prepare(&mut self, ksize: usize, sigma: f64) {
        let key = (ksize, sigma.to_bits());
        if self.key == Some(key) {
            return;
        }
        let q = gaussian_kernel_q8(ksize, sigma);
        // Common power-of-two factor of the taps (they sum to 256).
        let tz = q
            .iter()
            .filter(|&&v| v != 0)
            .map(|v| v.trailing_zeros())
            .min()
            .unwrap_or(8)
            .min(8);
        self.taps = q.iter().map(|&v| v >> tz).collect();
        self.shift = 16 - 2 * tz;
        self.key = Some(key);
    }
}

/// Gaussian blur of an 8-bit plane, bit-exact with
/// `cv2.GaussianBlur(src, (ksize, ksize), sigma)` (`sigmaY = sigma`, border
/// BORDER_REFLECT_101).
///
/// * `ksize`: odd kernel size, or 0 to derive it from `sigma`
///   ([`gaussian_ksize`]).
/// * `sigma`: standard deviation in pixels; `≤ 0` derives it from `ksize`
///   (see [`gaussian_kernel_q8`]).
/// * `scratch`: reusable buffers ([`GaussianScratch`]).
/// * `dst`: reset to the size of `src`, every pixel written; output
///   `(Σ_j q_j Σ_i q_i src + 2^15) >> 16` with the mirrored borders of the
///   module documentation. An empty `src` gives an empty `dst`.
///
/// # Panics
/// When the kernel size is not a positive odd number.
pub fn gaussian_blur(src: &Plane, dst: &mut Plane, ksize: usize, sigma: f64, scratch: &mut GaussianScratch) {
    let k = gaussian_ksize(ksize, sigma);
    let (w, h) = (src.width(), src.height());
    dst.reset(w, h);
    if w == 0 || h == 0 {
        return;
    }
    scratch.prepare(k, sigma);
    let r = k / 2;
    let GaussianScratch {
        taps,
        shift,
        padded,
        border_cols,
        horiz,
        acc,
        ..
    } = scratch;
    let taps = &taps[..];
    let shift = *shift;

    // Horizontal pass into `horiz`, one mirrored-padded row at a time.
    border_cols.clear();
    border_cols.extend((0..r).map(|i| reflect101(i as isize - r as isize, w)));
    border_cols.extend((0..r).map(|i| reflect101((w + i) as isize, w)));
    padded.resize(w + 2 * r, 0);
    horiz.resize(w * h, 0);
    for (y, hrow) in horiz.chunks_exact_mut(w).enumerate() {
        let srow = src.row(y);
        let (left, rest) = padded.split_at_mut(r);
        let (mid, right) = rest.split_at_mut(w);
        for (p, &c) in left.iter_mut().zip(&border_cols[..r]) {
            *p = srow[c];
        }
        mid.copy_from_slice(srow);
        for (p, &c) in right.iter_mut().zip(&border_cols[r..]) {
            *p = srow[c];
        }
        horizontal_row(padded, taps, hrow);
    }

    // Vertical pass.
    let round16 = if shift > 0 { 1u16 << (shift - 1) } else { 0 };
    let wide = shift > 8; // g < 16: the vertical sums may exceed 16 bits
    acc.resize(if wide { w } else { 0 }, 0);
    for (y, drow) in dst.data_mut().chunks_exact_mut(w).enumerate() {
        let row_of = |j: usize| {
            let sy = reflect101(y as isize + j as isize - r as isize, h);
            &horiz[sy * w..(sy + 1) * w]
        };
        if wide {
            vertical_row_u32(&row_of, taps, shift, acc, drow);
        } else if k == 5 {
            let rows = [row_of(0), row_of(1), row_of(2), row_of(3), row_of(4)];
            vertical_row5_u16(rows, [taps[0], taps[1], taps[2]], shift, round16, drow);
        } else {
            vertical_row_u16(&row_of, taps, shift, round16, drow);
        }
    }
}

/// `out[x] = Σ_i taps[i] · padded[x + i]` in `u16`, pairing symmetric taps.
#[inline]
fn horizontal_row(padded: &[u8], taps: &[u16], out: &mut [u16]) {
    let n = out.len();
    let k = taps.len();
    let r = k / 2;
    if k == 5 {
        let (a, b, c, d, e) = (
            &padded[..n],
            &padded[1..n + 1],
            &padded[2..n + 2],
            &padded[3..n + 3],
            &padded[4..n + 4],
        );
        let (t0, t1, t2) = (taps[0], taps[1], taps[2]);
        for (((((o, &a), &b), &c), &d), &e) in out.iter_mut().zip(a).zip(b).zip(c).zip(d).zip(e) {
            *o = t0 * (u16::from(a) + u16::from(e)) + t1 * (u16::from(b) + u16::from(d)) + t2 * u16::from(c);
        }
        return;
    }
    let tc = taps[r];
    for (o, &c) in out.iter_mut().zip(&padded[r..r + n]) {
        *o = tc * u16::from(c);
    }
    for (i, &t) in taps[..r].iter().enumerate() {
        let a = &padded[i..i + n];
        let b = &padded[k - 1 - i..k - 1 - i + n];
        for ((o, &a), &b) in out.iter_mut().zip(a).zip(b) {
            *o += t * (u16::from(a) + u16::from(b));
        }
    }
}

/// Five-tap vertical pass in `u16` (reduced vertical sums fit 16 bits).
#[inline]
fn vertical_row5_u16(rows: [&[u16]; 5], t: [u16; 3], shift: u32, round: u16, out: &mut [u8]) {
    let [a, b, c, d, e] = rows;
    for (((((o, &a), &b), &c), &d), &e) in out.iter_mut().zip(a).zip(b).zip(c).zip(d).zip(e) {
        let v = t[0] * (a + e) + t[1] * (b + d) + t[2] * c;
        *o = ((v + round) >> shift) as u8;
    }
}

/// Any-size vertical pass in `u16` (reduced vertical sums fit 16 bits).
#[inline]
fn vertical_row_u16<'a>(row_of: &impl Fn(usize) -> &'a [u16], taps: &[u16], shift: u32, round: u16, out: &mut [u8]) {
    let k = taps.len();
    let r = k / 2;
    // Accumulate in the output's place would lose bits; use a small
    // fixed-size stack block instead of a heap row.
    const BLOCK: usize = 256;
    let n = out.len();
    let mut x0 = 0;
    while x0 < n {
        let x1 = (x0 + BLOCK).min(n);
        let mut acc = [0u16; BLOCK];
        let acc = &mut acc[..x1 - x0];
        for (s, &v) in acc.iter_mut().zip(&row_of(r)[x0..x1]) {
            *s = taps[r] * v;
        }
        for (j, &t) in taps[..r].iter().enumerate() {
            let (ra, rb) = (&row_of(j)[x0..x1], &row_of(k - 1 - j)[x0..x1]);
            for ((s, &a), &b) in acc.iter_mut().zip(ra).zip(rb) {
                *s += t * (a + b);
            }
        }
        for (o, &s) in out[x0..x1].iter_mut().zip(acc.iter()) {
            *o = ((s + round) >> shift) as u8;
        }
        x0 = x1;
    }
}

/// Any-size vertical pass in `u32`.
#[inline]
fn vertical_row_u32<'a>(
    row_of: &impl Fn(usize) -> &'a [u16],
    taps: &[u16],
    shift: u32,
    acc: &mut [u32],
    out: &mut [u8],
) {
    let k = taps.len();
    let r = k / 2;
    let round = 1u32 << (shift - 1);
    let tc = u32::from(taps[r]);
    for (s, &v) in acc.iter_mut().zip(row_of(r)) {
        *s = tc * u32::from(v);
    }
    for (j, &t) in taps[..r].iter().enumerate() {
        let t = u32::from(t);
        for ((s, &a), &b) in acc.iter_mut().zip(row_of(j)).zip(row_of(k - 1 - j)) {
            *s += t * (u32::from(a) + u32::from(b));
        }
    }
    for (o, &s) in out.iter_mut().zip(acc.iter()) {
        *o = ((s + round) >> shift) as u8;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reflect101_matches_opencv_rule() {
        assert_eq!(reflect101(-1, 5), 1);
        assert_eq!(reflect101(-2, 5), 2);
        assert_eq!(reflect101(5, 5), 3);
        assert_eq!(reflect101(6, 5), 2);
        assert_eq!(reflect101(-2, 2), 0);
        assert_eq!(reflect101(3, 2), 1);
        assert_eq!(reflect101(7, 3), 1);
        assert_eq!(reflect101(-3, 1), 0);
    }

    #[test]
    fn kernels_sum_to_256_and_match_known_tables() {
        assert_eq!(gaussian_kernel_q8(3, 0.0), vec![64, 128, 64]);
        assert_eq!(gaussian_kernel_q8(5, 0.0), vec![16, 64, 96, 64, 16]);
        // Values printed by the Python model of OpenCV's kernel code, which
        // matched cv2.GaussianBlur output.
        assert_eq!(
            gaussian_kernel_q8(11, 0.0),
            vec![2, 7, 17, 31, 45, 52, 45, 31, 17, 7, 2]
        );
        assert_eq!(gaussian_kernel_q8(5, 1.0), vec![14, 62, 104, 62, 14]);
        assert_eq!(gaussian_kernel_q8(3, 0.5), vec![27, 202, 27]);
        for (k, s) in [(1, 0.0), (7, 1.5), (9, 2.0), (21, 4.0), (5, 0.3)] {
            assert_eq!(gaussian_kernel_q8(k, s).iter().map(|&v| u32::from(v)).sum::<u32>(), 256);
        }
    }

    #[test]
    fn auto_ksize_from_sigma() {
        assert_eq!(gaussian_ksize(0, 2.0), 13);
        assert_eq!(gaussian_ksize(0, 1.0), 7);
        assert_eq!(gaussian_ksize(5, 0.0), 5);
    }

    #[test]
    fn constant_plane_stays_constant() {
        let p = Plane::from_vec(7, 4, vec![200; 28]).unwrap();
        let mut d = Plane::default();
        let mut s = GaussianScratch::default();
        for (k, sigma) in [(3, 0.0), (5, 0.0), (7, 1.2), (0, 2.0)] {
            gaussian_blur(&p, &mut d, k, sigma, &mut s);
            assert_eq!(d, p, "ksize {k} sigma {sigma}");
        }
    }
}
