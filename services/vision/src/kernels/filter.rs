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
//! taps are paired (`q_i·(a + b)`) to halve the multiplies. The horizontal
//! pass reads a copy of each row with its mirrored border pixels added, so
//! its loop has no edge cases. Kernels of 3 and 5 taps have dedicated loops
//! (zips of shifted slices), 7 to 15 taps a const-generic one, larger
//! kernels a tap-by-tap loop; all are plain slice loops that the compiler
//! vectorises.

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
        match k {
            3 => horizontal_row_3(padded, taps, hrow),
            5 => horizontal_row_5(padded, taps, hrow),
            7 => horizontal_row_k::<7>(padded, taps, hrow),
            9 => horizontal_row_k::<9>(padded, taps, hrow),
            11 => horizontal_row_k::<11>(padded, taps, hrow),
            13 => horizontal_row_k::<13>(padded, taps, hrow),
            15 => horizontal_row_k::<15>(padded, taps, hrow),
            _ => horizontal_row_any(padded, taps, hrow),
        }
    }

    // Vertical pass: 16-bit lanes when the reduced sums fit (g ≥ 16).
    let wide = shift > 8;
    for (y, drow) in dst.data_mut().chunks_exact_mut(w).enumerate() {
        let row_of = |j: usize| {
            let sy = reflect101(y as isize + j as isize - r as isize, h);
            &horiz[sy * w..(sy + 1) * w]
        };
        match (k, wide) {
            (3, false) => vertical_row_3::<u16>(std::array::from_fn(row_of), taps, shift, drow),
            (5, false) => vertical_row_5::<u16>(std::array::from_fn(row_of), taps, shift, drow),
            (7, false) => vertical_row_k::<7, u16>(std::array::from_fn(row_of), taps, shift, drow),
            (9, false) => vertical_row_k::<9, u16>(std::array::from_fn(row_of), taps, shift, drow),
            (3, true) => vertical_row_3::<u32>(std::array::from_fn(row_of), taps, shift, drow),
            (5, true) => vertical_row_5::<u32>(std::array::from_fn(row_of), taps, shift, drow),
            (7, true) => vertical_row_k::<7, u32>(std::array::from_fn(row_of), taps, shift, drow),
            (9, true) => vertical_row_k::<9, u32>(std::array::from_fn(row_of), taps, shift, drow),
            (11, true) => vertical_row_k::<11, u32>(std::array::from_fn(row_of), taps, shift, drow),
            (13, true) => vertical_row_k::<13, u32>(std::array::from_fn(row_of), taps, shift, drow),
            (15, true) => vertical_row_k::<15, u32>(std::array::from_fn(row_of), taps, shift, drow),
            _ => vertical_row_any(&row_of, taps, shift, acc, drow),
        }
    }
}

/// Three-tap horizontal pass (`out[x] = t0·(p[x] + p[x+2]) + t1·p[x+1]`),
/// written as zips of shifted slices, the form the compiler vectorises best.
#[inline]
fn horizontal_row_3(padded: &[u8], taps: &[u16], out: &mut [u16]) {
    let n = out.len();
    let (a, b, c) = (&padded[..n], &padded[1..n + 1], &padded[2..n + 2]);
    let (t0, t1) = (taps[0], taps[1]);
    for (((o, &a), &b), &c) in out.iter_mut().zip(a).zip(b).zip(c) {
        *o = t0 * (u16::from(a) + u16::from(c)) + t1 * u16::from(b);
    }
}

/// Five-tap horizontal pass, as [`horizontal_row_3`].
#[inline]
fn horizontal_row_5(padded: &[u8], taps: &[u16], out: &mut [u16]) {
    let n = out.len();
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
}

/// `out[x] = Σ_i taps[i] · padded[x + i]` in `u16` for a `K`-tap kernel,
/// pairing the symmetric taps; one pass, vectorised across `x`.
#[inline]
fn horizontal_row_k<const K: usize>(padded: &[u8], taps: &[u16], out: &mut [u16]) {
    let t: &[u16; K] = taps.try_into().expect("kernel size");
    let n = out.len();
    let p = &padded[..n + K - 1];
    for (x, o) in out.iter_mut().enumerate() {
        let win: &[u8; K] = p[x..x + K].try_into().expect("window");
        let mut acc = t[K / 2] * u16::from(win[K / 2]);
        for i in 0..K / 2 {
            acc += t[i] * (u16::from(win[i]) + u16::from(win[K - 1 - i]));
        }
        *o = acc;
    }
}

/// [`horizontal_row_k`] for any kernel size: one pass per tap pair.
fn horizontal_row_any(padded: &[u8], taps: &[u16], out: &mut [u16]) {
    let n = out.len();
    let k = taps.len();
    let r = k / 2;
    for (o, &c) in out.iter_mut().zip(&padded[r..r + n]) {
        *o = taps[r] * u16::from(c);
    }
    for (i, &t) in taps[..r].iter().enumerate() {
        let a = &padded[i..i + n];
        let b = &padded[k - 1 - i..k - 1 - i + n];
        for ((o, &a), &b) in out.iter_mut().zip(a).zip(b) {
            *o += t * (u16::from(a) + u16::from(b));
        }
    }
}

/// Lane type of the vertical pass: `u16` when the reduced sums fit 16 bits,
/// else `u32`.
trait Lane: Copy + From<u16> + std::ops::Add<Output = Self> + std::ops::Mul<Output = Self> {
    /// `((v + 2^(shift−1)) >> shift) as u8` (no rounding term for shift 0).
    fn round_shift(v: Self, shift: u32) -> u8;
}

impl Lane for u16 {
    #[inline(always)]
    fn round_shift(v: Self, shift: u32) -> u8 {
        let round = (1u16 << shift) >> 1;
        ((v + round) >> shift) as u8
    }
}

impl Lane for u32 {
    #[inline(always)]
    fn round_shift(v: Self, shift: u32) -> u8 {
        let round = (1u32 << shift) >> 1;
        ((v + round) >> shift) as u8
    }
}

/// Three-tap vertical pass in lanes of `L`, as zips of the rows.
#[inline]
fn vertical_row_3<L: Lane>(rows: [&[u16]; 3], taps: &[u16], shift: u32, out: &mut [u8]) {
    let [a, b, c] = rows;
    let (t0, t1) = (L::from(taps[0]), L::from(taps[1]));
    for (((o, &a), &b), &c) in out.iter_mut().zip(a).zip(b).zip(c) {
        let v = t0 * (L::from(a) + L::from(c)) + t1 * L::from(b);
        *o = L::round_shift(v, shift);
    }
}

/// Five-tap vertical pass in lanes of `L`, as zips of the rows.
#[inline]
fn vertical_row_5<L: Lane>(rows: [&[u16]; 5], taps: &[u16], shift: u32, out: &mut [u8]) {
    let [a, b, c, d, e] = rows;
    let (t0, t1, t2) = (L::from(taps[0]), L::from(taps[1]), L::from(taps[2]));
    for (((((o, &a), &b), &c), &d), &e) in out.iter_mut().zip(a).zip(b).zip(c).zip(d).zip(e) {
        let v = t0 * (L::from(a) + L::from(e)) + t1 * (L::from(b) + L::from(d)) + t2 * L::from(c);
        *o = L::round_shift(v, shift);
    }
}

/// Vertical pass of a `K`-tap kernel over `K` horizontal-pass rows, in
/// lanes of `L`; one pass, vectorised across `x`.
#[inline]
fn vertical_row_k<const K: usize, L: Lane>(rows: [&[u16]; K], taps: &[u16], shift: u32, out: &mut [u8]) {
    let n = out.len();
    let rows: [&[u16]; K] = std::array::from_fn(|j| &rows[j][..n]);
    let t: [L; K] = std::array::from_fn(|j| L::from(taps[j]));
    for (x, o) in out.iter_mut().enumerate() {
        let mut v = t[K / 2] * L::from(rows[K / 2][x]);
        for j in 0..K / 2 {
            v = v + t[j] * (L::from(rows[j][x]) + L::from(rows[K - 1 - j][x]));
        }
        *o = L::round_shift(v, shift);
    }
}

/// Vertical pass for any kernel size, accumulating in `u32` (`acc`: one row).
fn vertical_row_any<'a>(
    row_of: &impl Fn(usize) -> &'a [u16],
    taps: &[u16],
    shift: u32,
    acc: &mut Vec<u32>,
    out: &mut [u8],
) {
    let k = taps.len();
    let r = k / 2;
    acc.resize(out.len(), 0);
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
        *o = u32::round_shift(s, shift);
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

    /// The fast paths (3/5-tap loops, const-generic 7…15, any-size loop;
    /// `u16` and `u32` lanes) against the plain two-pass formula.
    #[test]
    fn every_path_matches_the_plain_formula() {
        let mut seed = 99u32;
        let mut rnd = || {
            seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12345);
            (seed >> 16) as u8
        };
        let mut s = GaussianScratch::default();
        let mut d = Plane::default();
        for &(w, h) in &[(1, 1), (2, 3), (5, 1), (1, 6), (9, 4), (40, 23)] {
            let p = Plane::from_vec(w, h, (0..w * h).map(|_| rnd()).collect()).unwrap();
            for (k, sigma) in [
                (1, 0.0),
                (3, 0.0),
                (5, 0.0),
                (5, 1.0),
                (3, 0.5),
                (7, 0.0),
                (9, 0.0),
                (11, 0.0),
            ]
            .into_iter()
            .chain([(13, 0.0), (15, 3.0), (17, 0.0), (21, 4.0), (0, 2.0), (7, 5.0)])
            {
                let q = gaussian_kernel_q8(gaussian_ksize(k, sigma), sigma);
                let r = q.len() as isize / 2;
                let mut hz = vec![0u32; w * h];
                for y in 0..h {
                    for x in 0..w {
                        hz[y * w + x] = q
                            .iter()
                            .enumerate()
                            .map(|(i, &t)| {
                                u32::from(t) * u32::from(p.get(reflect101(x as isize + i as isize - r, w), y))
                            })
                            .sum();
                    }
                }
                gaussian_blur(&p, &mut d, k, sigma, &mut s);
                for y in 0..h {
                    for x in 0..w {
                        let v: u32 = q
                            .iter()
                            .enumerate()
                            .map(|(j, &t)| u32::from(t) * hz[reflect101(y as isize + j as isize - r, h) * w + x])
                            .sum();
                        assert_eq!(
                            u32::from(d.get(x, y)),
                            (v + (1 << 15)) >> 16,
                            "{w}x{h} k{k} s{sigma} at {x},{y}"
                        );
                    }
                }
            }
        }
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
