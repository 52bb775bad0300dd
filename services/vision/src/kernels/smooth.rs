//! Box (low-pass), median and bilateral smoothing of 8-bit planes, beside
//! the Gaussian of [`crate::kernels::filter`], and [`SmoothFilter`]: the
//! choice among the four that the paper chain makes.
//!
//! Each kernel gives OpenCV 5.1's result for 8-bit single-channel images,
//! pixel for pixel:
//!
//! * [`box_blur`] — `cv2.blur(img, (k, k))`: the mean of the `k×k` window,
//!   rounded to the nearest integer (`k` odd, so the mean is never exactly
//!   half-way), borders mirrored without repeating the edge
//!   (BORDER_REFLECT_101, [`reflect101`]).
//! * [`median_blur`] — `cv2.medianBlur(img, k)`: the median of the `k×k`
//!   window (the value of rank `k²/2` counted from 0), borders replicated
//!   (BORDER_REPLICATE: indices clamped into the image).
//! * [`bilateral_filter`] — `cv2.bilateralFilter(img, d, sigmaColor,
//!   sigmaSpace)` as OpenCV's own code computes it (the `f32` weights, sums
//!   and rounding of its SIMD path, module section below). OpenCV 5.1's
//!   Python wheels hand `d ≤ 5` to Intel IPP instead, whose result differs
//!   by at most 1 grey level on some pixels (it truncates where OpenCV
//!   rounds); `cv2.ipp.setUseIPP(False)` gives this module's result for
//!   every `d`, and for `d ≥ 6` both paths agree with it anyway.
//!
//! # How they are computed
//! * **Box.** Column sums of the `k` window rows are kept in `u16` lanes and
//!   updated by one added and one removed row per output row; each output
//!   row is the sum of `k` neighbouring column sums, and the division by
//!   `k²` is an exact multiply-high and shift (`(s + k²/2) · m >> (16 + p)`,
//!   with `m`, `p` chosen so the quotient equals `⌊(s + k²/2) / k²⌋` for
//!   every reachable `s`; see [`BoxDivider`]). Windows larger than 15×15
//!   use `u32` sums and an integer division.
//! * **Median 3×3 and 5×5.** Sorting networks on whole 64-pixel blocks
//!   (`min`/`max` of `u8` lanes, which the compiler turns into SIMD). Each
//!   window column is sorted once per output row and shared by the windows
//!   that contain it; a 3×3 median is then `med3(max of the column minima,
//!   med3 of the column medians, min of the column maxima)`, a 5×5 median a
//!   66-comparator selection network on the five sorted columns (an
//!   odd-even merge of the columns, pruned to the comparators the median
//!   depends on). Both networks are checked exhaustively by the 0-1
//!   principle in the unit tests. Larger odd windows use Huang's sliding
//!   histogram.
//! * **Bilateral.** With `r = d / 2` (or `round_half_even(1.5·sigmaSpace)`
//!   for `d ≤ 0`; at least 1), the taps are the offsets `(i, j)`, `i` then
//!   `j` from `−r` to `r`, with `√(i² + j²) ≤ r` (a disc). Weights, as
//!   OpenCV builds them: colour `c[δ] = (f32) exp(δ² · (−0.5 / σc²))` for
//!   `δ = 0..=255` and space `s_k = (f32) exp(ρ² · (−0.5 / σs²))` with
//!   `ρ = √(i² + j²)` (all in `f64`, then rounded to `f32`). For every pixel
//!   with centre value `v0`, taps in that order: `w = s_k · c[|v − v0|]`,
//!   `W += w`, `S = fma(v, w, S)` (`f32`, one rounding per fused
//!   multiply-add as OpenCV's `v_muladd`), and the output is
//!   `round_half_even(S / W)` (an `f32` division). Source pixels outside the
//!   image are mirrored (BORDER_REFLECT_101). `sigmaColor` or `sigmaSpace`
//!   at most 1e-6 copies the source (OpenCV 5.1 does the same).
//!
//! Every kernel resets `dst` to the size of `src` and writes every pixel;
//! the scratch structs keep their buffers between calls, so after the first
//! frame of a given size nothing is allocated.

use serde::{Deserialize, Serialize};

use crate::kernels::filter::{self, reflect101, GaussianScratch};
use crate::Plane;

/// One smoothing filter with its parameters: the smoothing stage of the
/// paper chain (config: `filter = { kind = "median", ksize = 5 }`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum SmoothFilter {
    /// `cv2.GaussianBlur(img, (ksize, ksize), 0)` ([`filter::gaussian_blur`]).
    Gaussian {
        /// Odd kernel size.
        ksize: usize,
    },
    /// `cv2.blur(img, (ksize, ksize))` ([`box_blur`]).
    Box {
        /// Odd window size.
        ksize: usize,
    },
    /// `cv2.medianBlur(img, ksize)` ([`median_blur`]).
    Median {
        /// Odd window size.
        ksize: usize,
    },
    /// `cv2.bilateralFilter(img, d, sigma_color, sigma_space)` ([`bilateral_filter`]).
    Bilateral {
        /// Window diameter (0: from `sigma_space`).
        d: usize,
        /// Colour (range) standard deviation, grey levels.
        sigma_color: f64,
        /// Space standard deviation, pixels.
        sigma_space: f64,
    },
}

impl Default for SmoothFilter {
    /// The source system's filter: Gaussian 5×5.
    fn default() -> Self {
        SmoothFilter::Gaussian { ksize: 5 }
    }
}

impl SmoothFilter {
    /// The four filters as compared by `pipetrack bench filters`, with the
    /// sizes of the source study's chain (5×5 windows; median also 3×3;
    /// bilateral `d = 5`, `σc = σs = 50`), in table order: box 5, median 3,
    /// median 5, Gaussian 5, bilateral 5.
    pub const BENCH_SET: [SmoothFilter; 5] = [
        SmoothFilter::Box { ksize: 5 },
        SmoothFilter::Median { ksize: 3 },
        SmoothFilter::Median { ksize: 5 },
        SmoothFilter::Gaussian { ksize: 5 },
        SmoothFilter::Bilateral {
            d: 5,
            sigma_color: 50.0,
            sigma_space: 50.0,
        },
    ];

    /// The filter's kind: `"gaussian"`, `"box"`, `"median"` or `"bilateral"`.
    pub fn name(&self) -> &'static str {
        match self {
            SmoothFilter::Gaussian { .. } => "gaussian",
            SmoothFilter::Box { .. } => "box",
            SmoothFilter::Median { .. } => "median",
            SmoothFilter::Bilateral { .. } => "bilateral",
        }
    }

    /// Kind and size for tables, e.g. `"median 5x5"`, `"bilateral d5 s50/50"`.
    pub fn label(&self) -> String {
        match *self {
            SmoothFilter::Gaussian { ksize } | SmoothFilter::Box { ksize } | SmoothFilter::Median { ksize } => {
                format!("{} {ksize}x{ksize}", self.name())
            }
            SmoothFilter::Bilateral {
                d,
                sigma_color,
                sigma_space,
            } => format!("bilateral d{d} s{sigma_color}/{sigma_space}"),
        }
    }

    /// The OpenCV call that gives the same output, e.g.
    /// `"cv2.medianBlur(img, 5)"`.
    pub fn opencv_call(&self) -> String {
        match *self {
            SmoothFilter::Gaussian { ksize } => format!("cv2.GaussianBlur(img, ({ksize}, {ksize}), 0)"),
            SmoothFilter::Box { ksize } => format!("cv2.blur(img, ({ksize}, {ksize}))"),
            SmoothFilter::Median { ksize } => format!("cv2.medianBlur(img, {ksize})"),
            SmoothFilter::Bilateral {
                d,
                sigma_color,
                sigma_space,
            } => format!("cv2.bilateralFilter(img, {d}, {sigma_color}, {sigma_space})"),
        }
    }
}

/// Scratch space for every [`SmoothFilter`]: keep one per call site.
#[derive(Clone, Debug, Default)]
pub struct Smoother {
    gaussian: GaussianScratch,
    boxes: BoxScratch,
    median: MedianScratch,
    bilateral: BilateralScratch,
}

impl Smoother {
    /// Applies `filter` to `src` into `dst` (reset to the size of `src`);
    /// exactly the kernel named by the filter's variant.
    ///
    /// # Panics
    /// When the filter's size is invalid for its kernel (even, or 0 where a
    /// size is required).
    pub fn apply(&mut self, filter: &SmoothFilter, src: &Plane, dst: &mut Plane) {
        match *filter {
            SmoothFilter::Gaussian { ksize } => filter::gaussian_blur(src, dst, ksize, 0.0, &mut self.gaussian),
            SmoothFilter::Box { ksize } => box_blur(src, dst, ksize, &mut self.boxes),
            SmoothFilter::Median { ksize } => median_blur(src, dst, ksize, &mut self.median),
            SmoothFilter::Bilateral {
                d,
                sigma_color,
                sigma_space,
            } => bilateral_filter(src, dst, d, sigma_color, sigma_space, &mut self.bilateral),
        }
    }
}

// ---------------------------------------------------------------- box ----

/// Reusable buffers of [`box_blur`].
#[derive(Clone, Debug, Default)]
pub struct BoxScratch {
    /// Column sums, `r` mirrored entries on each side.
    sums: Vec<u16>,
    /// Horizontal accumulator for kernel sizes other than 3 and 5.
    acc: Vec<u16>,
    /// Column sums of the `u32` path.
    sums32: Vec<u32>,
}

/// Exact division of a box sum by the window area, as a multiply-high.
///
/// For an area `a` (odd, `a ≤ 225`) the output of a window with sum `s` is
/// `⌊(s + ⌊a/2⌋) / a⌋` (the rounded mean). [`BoxDivider::new`] picks the
/// largest `p ≤ 15` with `m = ⌈2^(16+p) / a⌉ < 2^16` such that
/// `n_max · (m·a − 2^(16+p)) < 2^(16+p)` for `n_max = 255·a + ⌊a/2⌋`; then
/// `⌊n·m / 2^(16+p)⌋ = ⌊n / a⌋` for every `n ≤ n_max` (the error term stays
/// below `1/a`). The unit tests check every sum for every odd size up to 15.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct BoxDivider {
    /// `⌊a/2⌋`, added before the multiply.
    pub add: u16,
    /// The multiplier `m`.
    pub mul: u16,
    /// The extra shift `p` after the high half.
    pub shift: u32,
}

impl BoxDivider {
    /// The divider for window area `area` (see the type documentation).
    ///
    /// # Panics
    /// When `area` is 0 or so large that `255·area + area/2` exceeds
    /// `u16::MAX`.
    pub fn new(area: usize) -> Self {
        assert!(area > 0, "empty box window");
        let add = area / 2;
        let n_max = 255 * area + add;
        assert!(n_max <= usize::from(u16::MAX), "box window too large for 16-bit sums");
        for p in (0..16u32).rev() {
            let two = 1u64 << (16 + p);
            let m = two.div_ceil(area as u64);
            if m >= 1 << 16 {
                continue;
            }
            let err = m * area as u64 - two;
            if (n_max as u64) * err < two {
                return BoxDivider {
                    add: add as u16,
                    mul: m as u16,
                    shift: p,
                };
            }
        }
        unreachable!("no exact 16-bit divider for area {area}")
    }

    /// `⌊(s + add) / area⌋` for a window sum `s`.
    #[inline(always)]
    pub fn apply(self, s: u16) -> u8 {
        let hi = ((u32::from(s + self.add) * u32::from(self.mul)) >> 16) as u16;
        (hi >> self.shift) as u8
    }
}

/// Box (mean) filter, `cv2.blur(src, (ksize, ksize))` for 8-bit planes.
///
/// * `ksize`: odd window size (1 copies the plane).
/// * `dst`: reset to the size of `src`; pixel `(x, y)` is
///   `⌊(Σ window + ⌊k²/2⌋) / k²⌋` (the mean rounded to nearest, never a
///   tie), the window's pixels outside the image mirrored by
///   [`reflect101`] (repeatedly for planes smaller than the window).
///
/// # Panics
/// When `ksize` is even.
pub fn box_blur(src: &Plane, dst: &mut Plane, ksize: usize, scratch: &mut BoxScratch) {
    assert!(ksize % 2 == 1, "box window size must be odd (got {ksize})");
    let (w, h) = (src.width(), src.height());
    dst.reset(w, h);
    if w == 0 || h == 0 {
        return;
    }
    if ksize == 1 {
        dst.data_mut().copy_from_slice(src.data());
        return;
    }
    let area = ksize * ksize;
    if 255 * area + area / 2 <= usize::from(u16::MAX) {
        box_u16(src, dst, ksize, scratch);
    } else {
        box_u32(src, dst, ksize, scratch);
    }
}

/// The `u16` path of [`box_blur`] (`ksize ≤ 15`).
fn box_u16(src: &Plane, dst: &mut Plane, k: usize, scratch: &mut BoxScratch) {
    let (w, h) = (src.width(), src.height());
    let r = k / 2;
    let div = BoxDivider::new(k * k);
    let BoxScratch { sums, acc, .. } = scratch;
    sums.clear();
    sums.resize(w + 2 * r, 0);
    acc.resize(w, 0);
    for y in 0..h {
        {
            let mid = &mut sums[r..r + w];
            if y == 0 {
                mid.fill(0);
                for j in 0..k {
                    let row = src.row(reflect101(j as isize - r as isize, h));
                    for (s, &v) in mid.iter_mut().zip(row) {
                        *s += u16::from(v);
                    }
                }
            } else {
                let add = src.row(reflect101((y + r) as isize, h));
                let sub = src.row(reflect101(y as isize - r as isize - 1, h));
                for ((s, &a), &b) in mid.iter_mut().zip(add).zip(sub) {
                    *s = (*s + u16::from(a)) - u16::from(b);
                }
            }
        }
        for i in 0..r {
            sums[i] = sums[r + reflect101(i as isize - r as isize, w)];
            sums[r + w + i] = sums[r + reflect101((w + i) as isize, w)];
        }
        let out = dst.row_mut(y);
        match k {
            3 => {
                let (a, b, c) = (&sums[..w], &sums[1..w + 1], &sums[2..w + 2]);
                for (((o, &a), &b), &c) in out.iter_mut().zip(a).zip(b).zip(c) {
                    *o = div.apply(a + b + c);
                }
            }
            5 => {
                let (a, b, c, d, e) = (
                    &sums[..w],
                    &sums[1..w + 1],
                    &sums[2..w + 2],
                    &sums[3..w + 3],
                    &sums[4..w + 4],
                );
                for (((((o, &a), &b), &c), &d), &e) in out.iter_mut().zip(a).zip(b).zip(c).zip(d).zip(e) {
                    *o = div.apply(a + b + c + d + e);
                }
            }
            _ => {
                acc.copy_from_slice(&sums[..w]);
                for i in 1..k {
                    for (s, &v) in acc.iter_mut().zip(&sums[i..i + w]) {
                        *s += v;
                    }
                }
                for (o, &s) in out.iter_mut().zip(acc.iter()) {
                    *o = div.apply(s);
                }
            }
        }
    }
}

/// The `u32` path of [`box_blur`] (`ksize ≥ 17`): running sums in both
/// directions and an integer division.
fn box_u32(src: &Plane, dst: &mut Plane, k: usize, scratch: &mut BoxScratch) {
    let (w, h) = (src.width(), src.height());
    let r = k / 2;
    let area = (k * k) as u32;
    let sums = &mut scratch.sums32;
    sums.clear();
    sums.resize(w, 0);
    for y in 0..h {
        if y == 0 {
            for j in 0..k {
                let row = src.row(reflect101(j as isize - r as isize, h));
                for (s, &v) in sums.iter_mut().zip(row) {
                    *s += u32::from(v);
                }
            }
        } else {
            let add = src.row(reflect101((y + r) as isize, h));
            let sub = src.row(reflect101(y as isize - r as isize - 1, h));
            for ((s, &a), &b) in sums.iter_mut().zip(add).zip(sub) {
                *s = (*s + u32::from(a)) - u32::from(b);
            }
        }
        let col = |x: isize| sums[reflect101(x, w)];
        let mut s: u32 = (0..k).map(|i| col(i as isize - r as isize)).sum();
        let out = dst.row_mut(y);
        for (x, o) in out.iter_mut().enumerate() {
            *o = ((s + area / 2) / area) as u8;
            s = s + col((x + r + 1) as isize) - col(x as isize - r as isize);
        }
    }
}

// ------------------------------------------------------------- median ----

/// Pixels per block of the median networks (one AVX-512 register of `u8`).
const LANES: usize = 64;

/// Something a comparator network can order: `lo` is the minimum, `hi` the
/// maximum (per lane for blocks; AND / OR for bit-sliced 0-1 tests).
trait Lane: Copy {
    fn lo(self, other: Self) -> Self;
    fn hi(self, other: Self) -> Self;
}

impl Lane for u8 {
    #[inline(always)]
    fn lo(self, other: Self) -> Self {
        self.min(other)
    }
    #[inline(always)]
    fn hi(self, other: Self) -> Self {
        self.max(other)
    }
}

/// [`LANES`] pixels in one value, so that networks run on whole registers.
#[derive(Clone, Copy)]
struct Block([u8; LANES]);

impl Lane for Block {
    #[inline(always)]
    fn lo(self, other: Self) -> Self {
        let mut r = self.0;
        for (a, &b) in r.iter_mut().zip(&other.0) {
            *a = (*a).min(b);
        }
        Block(r)
    }
    #[inline(always)]
    fn hi(self, other: Self) -> Self {
        let mut r = self.0;
        for (a, &b) in r.iter_mut().zip(&other.0) {
            *a = (*a).max(b);
        }
        Block(r)
    }
}

impl Block {
    #[inline(always)]
    fn load(s: &[u8]) -> Self {
        let mut b = [0u8; LANES];
        b.copy_from_slice(&s[..LANES]);
        Block(b)
    }
    #[inline(always)]
    fn store(self, s: &mut [u8]) {
        s[..LANES].copy_from_slice(&self.0);
    }
}

/// Compare-exchange: `a` gets the minimum, `b` the maximum.
macro_rules! cs {
    ($a:ident, $b:ident) => {
        let t = $a.lo($b);
        $b = $a.hi($b);
        $a = t;
    };
}
/// Only the minimum is needed later: `a = min(a, b)`.
macro_rules! lo {
    ($a:ident, $b:ident) => {
        $a = $a.lo($b);
    };
}
/// Only the maximum is needed later: `b = max(a, b)`.
macro_rules! hi {
    ($a:ident, $b:ident) => {
        $b = $a.hi($b);
    };
}

/// Sorts three values (ascending).
#[inline(always)]
fn sort3<T: Lane>(v: [T; 3]) -> [T; 3] {
    let [mut a, mut b, mut c] = v;
    cs!(a, b);
    cs!(a, c);
    cs!(b, c);
    [a, b, c]
}

/// The median of three values.
#[inline(always)]
fn med3<T: Lane>(a: T, b: T, c: T) -> T {
    a.lo(b).hi(a.hi(b).lo(c))
}

/// Sorts five values (ascending) with the 9-comparator network.
#[inline(always)]
fn sort5<T: Lane>(v: [T; 5]) -> [T; 5] {
    let [mut a, mut b, mut c, mut d, mut e] = v;
    cs!(a, b);
    cs!(d, e);
    cs!(c, e);
    cs!(c, d);
    cs!(a, d);
    cs!(a, c);
    cs!(b, e);
    cs!(b, d);
    cs!(b, c);
    [a, b, c, d, e]
}

/// The median of a 3×3 window given its three columns, each sorted
/// ascending: `med3(max of minima, med3 of medians, min of maxima)`.
#[inline(always)]
fn median9_sorted_columns<T: Lane>(c0: [T; 3], c1: [T; 3], c2: [T; 3]) -> T {
    let lo = c0[0].hi(c1[0]).hi(c2[0]);
    let hi = c0[2].lo(c1[2]).lo(c2[2]);
    let mid = med3(c0[1], c1[1], c2[1]);
    med3(lo, mid, hi)
}

/// The median (rank 12 of 25) of a 5×5 window given its five columns, each
/// sorted ascending (`cols[c][rank]`).
///
/// The network: Batcher's odd-even merges of columns (0, 1) and (2, 3),
/// of those two, and of the result with column 4, pruned by a greedy search
/// to the 66 comparators (108 min/max operations) the median still depends
/// on, for every input with sorted columns; the 0-1 principle test
/// `median25_network_is_exact` checks it on all 2^25 0-1 windows. Wire
/// `5·c + rank` starts as `cols[c][rank]`; the median ends on wire 14.
#[inline(always)]
#[allow(unused_assignments)] // values the median does not depend on are dropped
fn median25_sorted_columns<T: Lane>(cols: [[T; 5]; 5]) -> T {
    let [[mut w0, mut w1, mut w2, mut w3, mut w4], [mut w5, mut w6, mut w7, mut w8, mut w9], [mut w10, mut w11, mut w12, mut w13, mut w14], [mut w15, mut w16, mut w17, mut w18, mut w19], [w20, w21, w22, w23, w24]] =
        cols;
    cs!(w0, w5);
    cs!(w4, w9);
    cs!(w4, w5);
    cs!(w2, w7);
    cs!(w2, w4);
    cs!(w7, w5);
    cs!(w1, w6);
    cs!(w3, w8);
    cs!(w3, w6);
    cs!(w1, w2);
    cs!(w3, w4);
    cs!(w6, w7);
    cs!(w8, w5);
    cs!(w10, w15);
    cs!(w14, w19);
    cs!(w14, w15);
    cs!(w12, w17);
    cs!(w12, w14);
    cs!(w17, w15);
    cs!(w11, w16);
    cs!(w13, w18);
    cs!(w13, w16);
    cs!(w11, w12);
    cs!(w13, w14);
    cs!(w16, w17);
    cs!(w18, w15);
    hi!(w0, w10);
    cs!(w5, w15);
    cs!(w5, w10);
    cs!(w4, w14);
    hi!(w4, w5);
    cs!(w14, w10);
    hi!(w2, w12);
    lo!(w7, w17);
    cs!(w7, w12);
    hi!(w7, w5);
    cs!(w12, w14);
    hi!(w1, w11);
    cs!(w9, w19);
    cs!(w9, w11);
    cs!(w6, w16);
    hi!(w6, w9);
    cs!(w16, w11);
    hi!(w3, w13);
    lo!(w8, w18);
    cs!(w8, w13);
    cs!(w8, w9);
    cs!(w13, w16);
    cs!(w8, w5);
    cs!(w9, w12);
    cs!(w13, w14);
    lo!(w10, w20);
    hi!(w5, w10);
    lo!(w14, w24);
    lo!(w14, w10);
    lo!(w15, w22);
    lo!(w12, w15);
    hi!(w12, w14);
    lo!(w11, w21);
    hi!(w9, w11);
    lo!(w16, w11);
    lo!(w19, w23);
    lo!(w13, w19);
    hi!(w8, w13);
    lo!(w13, w16);
    hi!(w13, w14);
    w14
}

/// Reusable buffers of [`median_blur`].
#[derive(Clone, Debug, Default)]
pub struct MedianScratch {
    /// Sorted window columns, one row per rank, `r` replicated columns on
    /// each side.
    cols: Vec<u8>,
    /// Histogram of the large-window path.
    hist: Vec<u32>,
    /// Start offsets of the window rows of the large-window path.
    rows: Vec<usize>,
}

/// Median filter, `cv2.medianBlur(src, ksize)` for 8-bit planes.
///
/// * `ksize`: odd window size (1 copies the plane).
/// * `dst`: reset to the size of `src`; pixel `(x, y)` is the median (the
///   value of rank `⌊k²/2⌋`, counting from 0, of the sorted `k×k` window),
///   the window's pixels outside the image replaced by the nearest edge
///   pixel (indices clamped).
///
/// 3×3 and 5×5 run sorting networks on 64-pixel blocks (module
/// documentation); larger windows use a sliding histogram (`O(k)` per
/// pixel).
///
/// # Panics
/// When `ksize` is even.
pub fn median_blur(src: &Plane, dst: &mut Plane, ksize: usize, scratch: &mut MedianScratch) {
    assert!(ksize % 2 == 1, "median window size must be odd (got {ksize})");
    let (w, h) = (src.width(), src.height());
    dst.reset(w, h);
    if w == 0 || h == 0 {
        return;
    }
    match ksize {
        1 => dst.data_mut().copy_from_slice(src.data()),
        3 => median3(src, dst),
        5 => median5(src, dst, scratch),
        _ => median_hist(src, dst, ksize, scratch),
    }
}

/// 3×3 median.
///
/// Interior blocks (64 pixels whose windows lie inside the row) load the
/// three window rows at offsets −1, 0, +1 straight from the source, sort
/// the nine columns in registers and apply the sorted-columns rule: 30
/// `min`/`max` per block and no intermediate stores. The first and last
/// columns (and rows narrower than 66 pixels) take the same rule per pixel
/// with clamped indices.
fn median3(src: &Plane, dst: &mut Plane) {
    let (w, h) = (src.width(), src.height());
    for y in 0..h {
        let rows = [src.row(y.saturating_sub(1)), src.row(y), src.row((y + 1).min(h - 1))];
        let out = dst.row_mut(y);
        let pixel = |x: usize| {
            let col = |x: isize| {
                let x = x.clamp(0, w as isize - 1) as usize;
                sort3([rows[0][x], rows[1][x], rows[2][x]])
            };
            let x = x as isize;
            median9_sorted_columns(col(x - 1), col(x), col(x + 1))
        };
        if w < LANES + 2 {
            for (x, o) in out.iter_mut().enumerate() {
                *o = pixel(x);
            }
            continue;
        }
        let mut x = 1;
        loop {
            let at = x - 1;
            let m = median9_sorted_columns(
                sorted_col3(&rows, at),
                sorted_col3(&rows, at + 1),
                sorted_col3(&rows, at + 2),
            );
            m.store(&mut out[x..]);
            if x == w - 1 - LANES {
                break;
            }
            x = (x + LANES).min(w - 1 - LANES);
        }
        out[0] = pixel(0);
        out[w - 1] = pixel(w - 1);
    }
}

/// The sorted window column block of `rows` at column `x`.
#[inline(always)]
fn sorted_col3(rows: &[&[u8]; 3], x: usize) -> [Block; 3] {
    sort3([
        Block::load(&rows[0][x..]),
        Block::load(&rows[1][x..]),
        Block::load(&rows[2][x..]),
    ])
}

/// The five values `s[i·stride + x]`, `i = 0..5`, as blocks or bytes
/// (explicitly unrolled: `array::map` and `from_fn` are not always inlined).
#[inline(always)]
fn load5(s: &[u8], stride: usize, x: usize) -> [Block; 5] {
    [
        Block::load(&s[x..]),
        Block::load(&s[stride + x..]),
        Block::load(&s[2 * stride + x..]),
        Block::load(&s[3 * stride + x..]),
        Block::load(&s[4 * stride + x..]),
    ]
}

#[inline(always)]
fn get5(s: &[u8], stride: usize, x: usize) -> [u8; 5] {
    [
        s[x],
        s[stride + x],
        s[2 * stride + x],
        s[3 * stride + x],
        s[4 * stride + x],
    ]
}

/// 5×5 median: each window column sorted once per output row into five
/// rank rows (padded by replication), then the pruned selection network on
/// 64-pixel blocks of the five shifted column sets.
fn median5(src: &Plane, dst: &mut Plane, scratch: &mut MedianScratch) {
    let (w, h) = (src.width(), src.height());
    let stride = w + 4;
    let cols = &mut scratch.cols;
    cols.resize(5 * stride, 0);
    for y in 0..h {
        // The five window rows as one strided view: rows y−2..=y+2, clamped.
        let row_at = |j: usize| (y + j).saturating_sub(2).min(h - 1);
        let r: [&[u8]; 5] = [
            src.row(row_at(0)),
            src.row(row_at(1)),
            src.row(row_at(2)),
            src.row(row_at(3)),
            src.row(row_at(4)),
        ];
        let mut x = 0;
        while x + LANES <= w {
            let s = sort5([
                Block::load(&r[0][x..]),
                Block::load(&r[1][x..]),
                Block::load(&r[2][x..]),
                Block::load(&r[3][x..]),
                Block::load(&r[4][x..]),
            ]);
            for (rank, b) in s.iter().enumerate() {
                b.store(&mut cols[rank * stride + 2 + x..]);
            }
            x += LANES;
        }
        for x in x..w {
            let s = sort5([r[0][x], r[1][x], r[2][x], r[3][x], r[4][x]]);
            for (rank, &v) in s.iter().enumerate() {
                cols[rank * stride + 2 + x] = v;
            }
        }
        for row in cols.chunks_exact_mut(stride) {
            let (first, last) = (row[2], row[w + 1]);
            row[..2].fill(first);
            row[w + 2..].fill(last);
        }
        let out = dst.row_mut(y);
        let mut x = 0;
        while x + LANES <= w {
            let c = [
                load5(cols, stride, x),
                load5(cols, stride, x + 1),
                load5(cols, stride, x + 2),
                load5(cols, stride, x + 3),
                load5(cols, stride, x + 4),
            ];
            median25_sorted_columns(c).store(&mut out[x..]);
            x += LANES;
        }
        for (x, o) in out.iter_mut().enumerate().skip(x) {
            let c = [
                get5(cols, stride, x),
                get5(cols, stride, x + 1),
                get5(cols, stride, x + 2),
                get5(cols, stride, x + 3),
                get5(cols, stride, x + 4),
            ];
            *o = median25_sorted_columns(c);
        }
    }
}

/// Any odd window: Huang's sliding histogram along each row, the median
/// tracked by the count of window pixels below it.
fn median_hist(src: &Plane, dst: &mut Plane, k: usize, scratch: &mut MedianScratch) {
    let (w, h) = (src.width(), src.height());
    let r = k as isize / 2;
    let half = (k * k / 2) as u32;
    let MedianScratch { hist, rows, .. } = scratch;
    hist.resize(256, 0);
    let clamp = |v: isize, n: usize| v.clamp(0, n as isize - 1) as usize;
    for y in 0..h {
        hist.fill(0);
        rows.clear();
        rows.extend((-r..=r).map(|j| clamp(y as isize + j, h) * w));
        let data = src.data();
        for dx in -r..=r {
            let x = clamp(dx, w);
            for &row in rows.iter() {
                hist[usize::from(data[row + x])] += 1;
            }
        }
        let (mut m, mut below) = (0usize, 0u32);
        let out = dst.row_mut(y);
        for (x, o) in out.iter_mut().enumerate() {
            if x > 0 {
                let (gone, new) = (clamp(x as isize - r - 1, w), clamp(x as isize + r, w));
                for &row in rows.iter() {
                    let (a, b) = (usize::from(data[row + gone]), usize::from(data[row + new]));
                    hist[a] -= 1;
                    below -= u32::from(a < m);
                    hist[b] += 1;
                    below += u32::from(b < m);
                }
            }
            while below > half {
                m -= 1;
                below -= hist[m];
            }
            while below + hist[m] <= half {
                below += hist[m];
                m += 1;
            }
            *o = m as u8;
        }
    }
}

// ---------------------------------------------------------- bilateral ----

/// Reusable buffers and cached weights of [`bilateral_filter`].
#[derive(Clone, Debug, Default)]
pub struct BilateralScratch {
    /// `(radius, sigma_color bits, sigma_space bits)` of the cached weights.
    key: Option<(usize, u64, u64)>,
    /// Colour weight per absolute difference 0..=255.
    color: Vec<f32>,
    /// Taps in OpenCV's order: (row offset, column offset, space weight).
    taps: Vec<(isize, isize, f32)>,
    /// The offsets `(a, b)` with `a > 0`, or `a = 0` and `b > 0`: one of
    /// each pair `±(a, b)` of taps, whose colour weights are shared.
    half: Vec<(isize, isize)>,
    /// The source with `r` mirrored pixels on every side.
    padded: Vec<u8>,
    /// Colour-weight rows `D_o(py, px)`, a ring of `r + 1` padded rows per
    /// half-offset `o` (see [`bilateral_filter`]), then one row of `c[0]`.
    ring: Vec<f32>,
    /// Per tap of the current row: source offset, weight offset, space
    /// weight.
    plan: Vec<(usize, usize, f32)>,
    /// `|v − v0|` of one padded row.
    diff: Vec<u8>,
}

/// The window radius `cv2.bilateralFilter` uses: `d / 2` for `d > 0`,
/// otherwise `round_half_even(1.5 · sigma_space)`; at least 1.
pub fn bilateral_radius(d: usize, sigma_space: f64) -> usize {
    let r = if d > 0 {
        d / 2
    } else {
        (sigma_space * 1.5).round_ties_even().max(0.0) as usize
    };
    r.max(1)
}

impl BilateralScratch {
    fn prepare(&mut self, radius: usize, sigma_color: f64, sigma_space: f64) {
        let key = (radius, sigma_color.to_bits(), sigma_space.to_bits());
        if self.key == Some(key) {
            return;
        }
        let gc = -0.5 / (sigma_color * sigma_color);
        let gs = -0.5 / (sigma_space * sigma_space);
        self.color.clear();
        self.color.extend((0..256).map(|i| ((i * i) as f64 * gc).exp() as f32));
        self.taps.clear();
        self.half.clear();
        let r = radius as isize;
        for i in -r..=r {
            for j in -r..=r {
                let rho = ((i * i) as f64 + (j * j) as f64).sqrt();
                if rho > radius as f64 {
                    continue;
                }
                self.taps.push((i, j, (rho * rho * gs).exp() as f32));
                if i > 0 || (i == 0 && j > 0) {
                    self.half.push((i, j));
                }
            }
        }
        self.key = Some(key);
    }
}

/// Bilateral filter, `cv2.bilateralFilter(src, d, sigma_color,
/// sigma_space)` as computed by OpenCV 5.1's own code (see the module
/// documentation for the exact arithmetic, and for IPP's `d ≤ 5` path).
///
/// * `d`: window diameter; the radius is [`bilateral_radius`] (`d = 4` and
///   `d = 5` are both radius 2), the window the disc of that radius.
/// * `sigma_color`: range standard deviation (grey levels).
/// * `sigma_space`: spatial standard deviation (pixels).
/// * `dst`: reset to the size of `src`; a copy of `src` when either sigma
///   is at most 1e-6.
///
/// The colour weight of tap `+o` at pixel `p` and of tap `−o` at `p + o`
/// is the same number, `c[|v(p + o) − v(p)|]`; it is looked up once per
/// pair (rows `D_o`, kept for the output rows that use them) and
/// the sums are then accumulated in OpenCV's tap order, so the sharing
/// changes no bit of the result.
pub fn bilateral_filter(
    src: &Plane,
    dst: &mut Plane,
    d: usize,
    sigma_color: f64,
    sigma_space: f64,
    scratch: &mut BilateralScratch,
) {
    let (w, h) = (src.width(), src.height());
    dst.reset(w, h);
    if w == 0 || h == 0 {
        return;
    }
    if sigma_color <= 1e-6 || sigma_space <= 1e-6 {
        dst.data_mut().copy_from_slice(src.data());
        return;
    }
    let r = bilateral_radius(d, sigma_space);
    scratch.prepare(r, sigma_color, sigma_space);
    let BilateralScratch {
        color,
        taps,
        half,
        padded,
        ring,
        plan,
        diff,
        ..
    } = scratch;
    let color: &[f32; 256] = color[..].try_into().expect("256 colour weights");
    let pw = w + 2 * r;
    padded.resize(pw * (h + 2 * r), 0);
    for (py, prow) in padded.chunks_exact_mut(pw).enumerate() {
        let srow = src.row(reflect101(py as isize - r as isize, h));
        for (i, p) in prow[..r].iter_mut().enumerate() {
            *p = srow[reflect101(i as isize - r as isize, w)];
        }
        prow[r..r + w].copy_from_slice(srow);
        for (i, p) in prow[r + w..].iter_mut().enumerate() {
            *p = srow[reflect101((w + i) as isize, w)];
        }
    }
    let depth = r + 1;
    // One ring slot per (half-offset, row) and one constant row of c[0]
    // for the centre tap.
    let centre_slot = half.len() * depth * pw;
    ring.resize(centre_slot + pw, 0.0);
    ring[centre_slot..].fill(color[0]);
    diff.resize(pw, 0);
    let ri = r as isize;
    // Row `py` (image coordinates, -r ≤ py < h) of the padded source.
    let prow = |py: isize| &padded[(py + ri) as usize * pw..][..pw];
    let slot_of = |o: usize, py: isize| (o * depth + py.rem_euclid(depth as isize) as usize) * pw;
    // D_o(py, ·) for every half-offset o: padded columns px (index px + r)
    // where both px and px + b lie inside the padded row.
    let fill = |ring: &mut [f32], diff: &mut [u8], py: isize| {
        for (o, &(a, b)) in half.iter().enumerate() {
            let (lo, hi) = ((-b).max(0) as usize, (pw as isize - b.max(0)) as usize);
            let (centre, other) = (prow(py), prow(py + a));
            let other = &other[(lo as isize + b) as usize..(hi as isize + b) as usize];
            for ((d, &v), &c) in diff[lo..hi].iter_mut().zip(other).zip(&centre[lo..hi]) {
                *d = v.abs_diff(c);
            }
            let slot = slot_of(o, py);
            lookup(color, &diff[lo..hi], &mut ring[slot + lo..slot + hi]);
        }
    };
    for py in -ri..0 {
        fill(ring, diff, py);
    }
    for y in 0..h {
        let yi = y as isize;
        fill(ring, diff, yi);
        // Per tap, in OpenCV's order: where its source pixels and its
        // colour weights start (x = 0), and its space weight. Tap +o reads
        // D_o(y, x); tap −o (o = −(i, j)) reads D_o(y + i, x + j).
        plan.clear();
        for &(i, j, sw) in taps.iter() {
            let src_at = (yi + i + ri) as usize * pw + (ri + j) as usize;
            let weight_at = if (i, j) == (0, 0) {
                centre_slot
            } else if let Some(o) = half.iter().position(|&t| t == (i, j)) {
                slot_of(o, yi) + r
            } else {
                let o = half.iter().position(|&t| t == (-i, -j)).expect("paired tap");
                slot_of(o, yi + i) + (ri + j) as usize
            };
            plan.push((src_at, weight_at, sw));
        }
        let out = dst.row_mut(y);
        if w < BILATERAL_BLOCK {
            for (x, o) in out.iter_mut().enumerate() {
                let (mut s, mut ws) = (0.0f32, 0.0f32);
                for &(src_at, weight_at, sw) in plan.iter() {
                    let wt = sw * ring[weight_at + x];
                    ws += wt;
                    s = f32::from(padded[src_at + x]).mul_add(wt, s);
                }
                *o = round_to_u8(s / ws);
            }
            continue;
        }
        // Blocks of BILATERAL_BLOCK pixels, the last one shifted left to end
        // at the row's end (it recomputes a few pixels, identically).
        let mut x = 0;
        loop {
            bilateral_block(plan, padded, ring, x, &mut out[x..x + BILATERAL_BLOCK]);
            if x + BILATERAL_BLOCK == w {
                break;
            }
            x = (x + BILATERAL_BLOCK).min(w - BILATERAL_BLOCK);
        }
    }
}

/// Pixels per block of the bilateral accumulation: four 16-lane `f32`
/// registers each for the weighted sum and the sum of weights, enough
/// independent FMA chains to hide their latency.
const BILATERAL_BLOCK: usize = 64;

/// One block of bilateral output: every tap of `plan` accumulated in
/// order into block-sized sums kept in registers.
#[inline(always)]
fn bilateral_block(plan: &[(usize, usize, f32)], padded: &[u8], ring: &[f32], x: usize, out: &mut [u8]) {
    let mut s = [0.0f32; BILATERAL_BLOCK];
    let mut ws = [0.0f32; BILATERAL_BLOCK];
    for &(src_at, weight_at, sw) in plan {
        let v: &[u8; BILATERAL_BLOCK] = padded[src_at + x..][..BILATERAL_BLOCK].try_into().expect("block");
        let c: &[f32; BILATERAL_BLOCK] = ring[weight_at + x..][..BILATERAL_BLOCK].try_into().expect("block");
        for k in 0..BILATERAL_BLOCK {
            let wt = sw * c[k];
            ws[k] += wt;
            s[k] = f32::from(v[k]).mul_add(wt, s[k]);
        }
    }
    for ((o, &s), &ws) in out.iter_mut().zip(&s).zip(&ws) {
        *o = round_to_u8(s / ws);
    }
}

/// `q.round_ties_even() as u8` for `0 ≤ q ≤ 255`, in a form that
/// vectorises: adding 1.5·2^23 leaves a unit last place, so the float
/// addition itself rounds `q` to the nearest even integer, which is then
/// the low byte of the sum's bits.
#[inline(always)]
fn round_to_u8(q: f32) -> u8 {
    (q + 12_582_912.0).to_bits() as u8
}

/// `weight[x] = color[diff[x]]`: an 8-lane gather where the target has
/// AVX2 (the compiler does not vectorise table look-ups by itself; the
/// 16-lane AVX-512 gather measured slower on AMD Zen 4), else a plain loop.
#[inline]
fn lookup(color: &[f32; 256], diff: &[u8], weight: &mut [f32]) {
    let n = diff.len().min(weight.len());
    #[allow(unused_mut)]
    let mut x = 0;
    #[cfg(all(target_arch = "x86_64", target_feature = "avx2"))]
    {
        use std::arch::x86_64::{
            __m128i, _mm256_cvtepu8_epi32, _mm256_i32gather_ps, _mm256_storeu_ps, _mm_loadl_epi64,
        };
        while x + 8 <= n {
            // SAFETY: AVX2 is enabled at compile time (cfg above); the load
            // reads `diff[x..x + 8]`, the store writes `weight[x..x + 8]`,
            // and every index is a u8, inside `color`.
            unsafe {
                let d = _mm_loadl_epi64(diff.as_ptr().add(x) as *const __m128i);
                let v = _mm256_i32gather_ps::<4>(color.as_ptr(), _mm256_cvtepu8_epi32(d));
                _mm256_storeu_ps(weight.as_mut_ptr().add(x), v);
            }
            x += 8;
        }
    }
    for (wt, &d) in weight[x..n].iter_mut().zip(&diff[x..n]) {
        *wt = color[usize::from(d)];
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Bit-sliced 0-1 values: 64 independent inputs, min = AND, max = OR.
    impl Lane for u64 {
        fn lo(self, other: Self) -> Self {
            self & other
        }
        fn hi(self, other: Self) -> Self {
            self | other
        }
    }

    #[test]
    fn box_divider_is_exact_for_every_sum() {
        for k in (3..=15).step_by(2) {
            let area = k * k;
            let div = BoxDivider::new(area);
            for s in 0..=(255 * area) {
                let want = ((s + area / 2) / area) as u8;
                assert_eq!(div.apply(s as u16), want, "k {k} sum {s}");
            }
        }
    }

    #[test]
    fn sort_networks_sort_every_01_input() {
        for bits in 0u32..32 {
            let v: [u8; 5] = std::array::from_fn(|i| ((bits >> i) & 1) as u8);
            let s = sort5(v);
            assert!(s.windows(2).all(|p| p[0] <= p[1]), "{v:?} -> {s:?}");
        }
        for bits in 0u32..8 {
            let v: [u8; 3] = std::array::from_fn(|i| ((bits >> i) & 1) as u8);
            let s = sort3(v);
            assert!(s.windows(2).all(|p| p[0] <= p[1]), "{v:?} -> {s:?}");
        }
    }

    /// 0-1 principle: a comparator network selects the median of every
    /// input iff it does for every 0-1 input. All 2^9 inputs.
    #[test]
    fn median9_network_is_exact() {
        for bits in 0u32..512 {
            let v = |i: u32| ((bits >> i) & 1) as u8;
            let col = |c: u32| sort3([v(c), v(c + 3), v(c + 6)]);
            let want = u8::from(bits.count_ones() >= 5);
            assert_eq!(median9_sorted_columns(col(0), col(1), col(2)), want, "{bits:09b}");
        }
    }

    /// All 2^25 0-1 windows, 64 at a time (bit `b` of every word is one
    /// window: window index = 64·word + b).
    #[test]
    fn median25_network_is_exact() {
        for word in 0u32..(1 << 19) {
            // Pixel p of window (64·word + b) is bit p of that index: pixels
            // 0..6 vary with b, pixels 6..25 come from `word`.
            let pixel = |p: u32| -> u64 {
                if p < 6 {
                    (0..64u64).filter(|b| (b >> p) & 1 == 1).fold(0, |m, b| m | (1 << b))
                } else if (word >> (p - 6)) & 1 == 1 {
                    u64::MAX
                } else {
                    0
                }
            };
            let cols: [[u64; 5]; 5] =
                std::array::from_fn(|c| sort5(std::array::from_fn(|j| pixel((5 * j + c) as u32))));
            let got = median25_sorted_columns(cols);
            let mut want = 0u64;
            for b in 0..64u32 {
                let ones = (word << 6 | b).count_ones();
                if ones >= 13 {
                    want |= 1 << b;
                }
            }
            assert_eq!(got, want, "word {word}");
        }
    }

    fn naive_median(src: &Plane, k: usize) -> Plane {
        let (w, h) = (src.width(), src.height());
        let r = (k / 2) as isize;
        let mut out = Plane::new(w, h);
        let mut win = Vec::new();
        for y in 0..h {
            for x in 0..w {
                win.clear();
                for dy in -r..=r {
                    for dx in -r..=r {
                        let yy = (y as isize + dy).clamp(0, h as isize - 1) as usize;
                        let xx = (x as isize + dx).clamp(0, w as isize - 1) as usize;
                        win.push(src.get(xx, yy));
                    }
                }
                win.sort_unstable();
                out.data_mut()[y * w + x] = win[win.len() / 2];
            }
        }
        out
    }

    fn noise(w: usize, h: usize, seed: u32) -> Plane {
        let mut s = seed;
        let data = (0..w * h)
            .map(|_| {
                s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                (s >> 24) as u8
            })
            .collect();
        Plane::from_vec(w, h, data).unwrap()
    }

    #[test]
    fn median_matches_sorting_the_window() {
        let mut scratch = MedianScratch::default();
        let mut out = Plane::default();
        for (w, h) in [
            (1, 1),
            (2, 3),
            (5, 1),
            (1, 7),
            (63, 5),
            (64, 4),
            (65, 9),
            (66, 4),
            (67, 3),
            (130, 7),
            (200, 3),
        ] {
            let src = noise(w, h, (w * 31 + h) as u32);
            for k in [1, 3, 5, 7, 9] {
                median_blur(&src, &mut out, k, &mut scratch);
                assert_eq!(out, naive_median(&src, k), "{w}x{h} k {k}");
            }
        }
    }

    fn naive_box(src: &Plane, k: usize) -> Plane {
        let (w, h) = (src.width(), src.height());
        let r = (k / 2) as isize;
        let mut out = Plane::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let mut s = 0usize;
                for dy in -r..=r {
                    for dx in -r..=r {
                        s += usize::from(src.get(reflect101(x as isize + dx, w), reflect101(y as isize + dy, h)));
                    }
                }
                out.data_mut()[y * w + x] = ((s + k * k / 2) / (k * k)) as u8;
            }
        }
        out
    }

    #[test]
    fn box_matches_the_rounded_mean() {
        let mut scratch = BoxScratch::default();
        let mut out = Plane::default();
        for (w, h) in [(1, 1), (2, 3), (5, 1), (37, 23), (70, 9)] {
            let src = noise(w, h, (w * 7 + h) as u32);
            for k in [1, 3, 5, 7, 9, 15, 17, 21] {
                box_blur(&src, &mut out, k, &mut scratch);
                assert_eq!(out, naive_box(&src, k), "{w}x{h} k {k}");
            }
        }
        let white = Plane::from_vec(9, 8, vec![255; 72]).unwrap();
        for k in [3, 5, 15, 17] {
            box_blur(&white, &mut out, k, &mut scratch);
            assert_eq!(out, white, "k {k}");
        }
    }

    #[test]
    fn bilateral_keeps_constants_and_copies_for_tiny_sigma() {
        let mut scratch = BilateralScratch::default();
        let mut out = Plane::default();
        let flat = Plane::from_vec(11, 6, vec![93; 66]).unwrap();
        bilateral_filter(&flat, &mut out, 5, 50.0, 50.0, &mut scratch);
        assert_eq!(out, flat);
        let src = noise(13, 7, 5);
        bilateral_filter(&src, &mut out, 9, 0.0, 50.0, &mut scratch);
        assert_eq!(out, src);
    }

    #[test]
    fn bilateral_radius_rule() {
        assert_eq!(bilateral_radius(5, 50.0), 2);
        assert_eq!(bilateral_radius(4, 50.0), 2);
        assert_eq!(bilateral_radius(1, 50.0), 1);
        assert_eq!(bilateral_radius(0, 1.7), 3); // round(2.55)
        assert_eq!(bilateral_radius(0, 0.2), 1);
        assert_eq!(bilateral_radius(0, 1.0), 2); // round_half_even(1.5)
        assert_eq!(bilateral_radius(0, 3.0), 4); // round_half_even(4.5)
    }

    #[test]
    fn bilateral_taps_are_a_disc() {
        let mut s = BilateralScratch::default();
        s.prepare(2, 50.0, 50.0);
        assert_eq!(s.taps.len(), 13);
        s.prepare(3, 50.0, 50.0);
        assert_eq!(s.taps.len(), 29);
        assert_eq!(s.taps[0].0, -3);
    }

    #[test]
    fn filter_config_names() {
        let f: SmoothFilter = serde_json::from_str(r#"{"kind": "median", "ksize": 5}"#).unwrap();
        assert_eq!(f, SmoothFilter::Median { ksize: 5 });
        assert!(serde_json::from_str::<SmoothFilter>(r#"{"kind": "median", "size": 5}"#).is_err());
        assert_eq!(SmoothFilter::default().label(), "gaussian 5x5");
        let names: Vec<&str> = SmoothFilter::BENCH_SET.iter().map(|f| f.name()).collect();
        assert_eq!(names, ["box", "median", "median", "gaussian", "bilateral"]);
    }
}
