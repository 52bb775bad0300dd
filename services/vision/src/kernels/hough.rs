//! Probabilistic Hough transform for line segments, reproducing OpenCV 5.1's
//! `cv2.HoughLinesP` exactly (same segments, same order), see
//! [`ProbabilisticHough`].

use crate::Plane;

/// A detected segment from `(x1, y1)` to `(x2, y2)`, both end points on
/// edge pixels, in OpenCV's order (`Vec4i(x1, y1, x2, y2)`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub struct LineSegment {
    /// Column of the first end point.
    pub x1: i32,
    /// Row of the first end point.
    pub y1: i32,
    /// Column of the second end point.
    pub x2: i32,
    /// Row of the second end point.
    pub y2: i32,
}

/// Parameters of [`ProbabilisticHough::detect`], named and typed as in
/// `cv2.HoughLinesP(edges, rho, theta, threshold, minLineLength, maxLineGap)`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct HoughParams {
    /// Distance resolution of the accumulator in pixels (> 0); used as `f32`.
    pub rho: f64,
    /// Angle resolution in radians (> 0); used as `f32`.
    pub theta: f64,
    /// Minimum number of votes for a line.
    pub threshold: i32,
    /// Minimum segment extent: a segment is kept when its x extent or its y
    /// extent is at least this (rounded half to even), not its length.
    pub min_line_length: f64,
    /// Largest run of non-edge pixels allowed inside a segment (rounded half
    /// to even).
    pub max_line_gap: f64,
    /// Stop after this many segments (`usize::MAX`: no limit, as in OpenCV;
    /// 0 returns no segments).
    pub max_lines: usize,
}

impl Default for HoughParams {
    /// The pipeline's values: `HoughLinesP(edges, 1, pi/180, 60,
    /// minLineLength=60, maxLineGap=10)`, no limit on the count.
    fn default() -> Self {
        Self {
            rho: 1.0,
            theta: std::f64::consts::PI / 180.0,
            threshold: 60,
            min_line_length: 60.0,
            max_line_gap: 10.0,
            max_lines: usize::MAX,
        }
    }
}

/// OpenCV's `cv::RNG`: multiply-with-carry, 64-bit state.
#[derive(Clone, Copy, Debug)]
struct CvRng {
    state: u64,
}

impl CvRng {
    /// `cv::RNG(seed)`: a zero seed becomes `0xffffffff`.
    fn new(seed: u64) -> Self {
        Self {
            state: if seed == 0 { 0xffff_ffff } else { seed },
        }
    }

    /// `state = (state mod 2^32) · 4164903690 + (state >> 32)`; returns the
    /// low 32 bits of the new state.
    fn next_u32(&mut self) -> u32 {
        self.state = (self.state & 0xffff_ffff) * 4_164_903_690 + (self.state >> 32);
        self.state as u32
    }

    /// `rng.uniform(0, n)` for `n > 0`: `next() % n` (unsigned).
    fn below(&mut self, n: u32) -> u32 {
        self.next_u32() % n
    }
}

/// Number of angle bins for `theta` over `[0, pi)`: OpenCV's
/// `computeNumangle(0, pi, theta)`.
fn num_angles(theta: f64) -> usize {
    let pi = std::f64::consts::PI;
    let mut n = (pi / theta).floor() as i64 + 1;
    if n > 1 && (pi - (n - 1) as f64 * theta).abs() < theta / 2.0 {
        n -= 1;
    }
    n.max(1) as usize
}

/// A reusable probabilistic Hough transform: the accumulator, trigonometric
/// tables, edge point list and mask live here and are reused between calls
/// (nothing is allocated per call once a frame size and parameter set have
/// been seen).
///
/// # Rules (those of OpenCV's `HoughLinesProbabilistic`)
///
/// * `rho` and `theta` are used as `f32`, `irho = 1 / rho` (`f32`).
///   `numangle = floor(pi/theta) + 1`, minus one if the last angle is within
///   `theta/2` of `pi`; `numrho = round(f32(2(w + h) + 1) / rho)`.
///   Trig tables: `cos[n] = f32(cos(f64(n) · f64(theta)) · irho)`, `sin`
///   likewise, computed in `f64` and rounded to `f32`.
/// * A point `(x, y)` votes in every angle bin `n` for
///   `r = round(f32(x) · cos[n] + f32(y) · sin[n]) + (numrho - 1) / 2`
///   (two `f32` products and an `f32` sum, no fused multiply-add, rounded
///   half to even as `cvRound` does).
/// * Edge points (non-zero pixels of `edges`) are listed in raster order and
///   copied into a mask. Then, while points remain (`count` of them), the
///   point at `idx = next() % count` is taken from a `cv::RNG` seeded with
///   [`seed`](Self::seed) (default `u64::MAX`, OpenCV's `RNG((uint64)-1)`);
///   the slot is overwritten with the last listed point and `count`
///   decreases. Points no longer in the mask are skipped.
/// * The point votes; the best bin is the first angle `n` (lowest index)
///   holding the largest count. If that count is below `threshold` the next
///   point is taken.
/// * Otherwise the line through the point at that angle is walked in fixed
///   point with 16 fractional bits: along x if `|sin| > |cos|` (the other
///   coordinate starts at `(v << 16) + 2^15` and steps by
///   `round(cos · 65536 / |sin|)`), else along y with the roles swapped; first
///   in the positive then the negative direction. A walk stops at the image
///   border or when more than `max_line_gap` consecutive pixels are not in
///   the mask; the last mask pixel seen is that direction's end point.
/// * The segment is good when its x extent or its y extent is at least
///   `min_line_length`. Both directions are walked again up to their end
///   points, removing every mask pixel met; for a good segment each removed
///   pixel also takes back one vote in every angle bin (even pixels that
///   had not voted yet, so counts can go negative, as in OpenCV).
/// * Good segments are appended to the output as (end of the positive walk,
///   end of the negative walk) until `max_lines` are found.
///
/// # Limits
/// Width and height must be below 32768 (the 16-bit fixed point walk), as in
/// OpenCV.
#[derive(Clone, Debug)]
pub struct ProbabilisticHough {
    seed: u64,
    /// Parameters and size the tables below were built for.
    key: Option<(u32, u32, usize, usize)>,
    numangle: usize,
    numrho: usize,
    cos: Vec<f32>,
    sin: Vec<f32>,
    /// `n · numrho + (numrho - 1) / 2` per angle: where bin `r = 0` of angle
    /// `n` sits relative to its row start, plus the rho offset.
    row_offset: Vec<i32>,
    /// `numangle × numrho` vote counts, row per angle.
    accum: Vec<i32>,
    /// 1 where an edge point has not yet been taken by a segment.
    mask: Vec<u8>,
    /// Edge points `(x, y)` in raster order, then shuffled by removal.
    points: Vec<(i32, i32)>,
    /// Accumulator indices of the current point, one per angle.
    bins: Vec<i32>,
    /// Whether every vote value is small enough for the fast rounding.
    magic_round: bool,
}

impl Default for ProbabilisticHough {
    fn default() -> Self {
        Self::new()
    }
}

impl ProbabilisticHough {
    /// OpenCV's seed: `cv::RNG((uint64)-1)`.
    pub const DEFAULT_SEED: u64 = u64::MAX;

    /// A transform with OpenCV's seed, giving OpenCV's exact output.
    pub fn new() -> Self {
        Self::with_seed(Self::DEFAULT_SEED)
    }

    /// A transform whose point order comes from `cv::RNG(seed)` (a zero seed
    /// means `0xffffffff`, as in OpenCV). Each call to
    /// [`detect`](Self::detect) restarts the generator from this seed.
    pub fn with_seed(seed: u64) -> Self {
        Self {
            seed,
            key: None,
            numangle: 0,
            numrho: 0,
            cos: Vec::new(),
            sin: Vec::new(),
            row_offset: Vec::new(),
            accum: Vec::new(),
            mask: Vec::new(),
            points: Vec::new(),
            bins: Vec::new(),
            magic_round: false,
        }
    }

    /// The seed of the point order.
    pub fn seed(&self) -> u64 {
        self.seed
    }

    /// Changes the seed for later calls.
    pub fn set_seed(&mut self, seed: u64) {
        self.seed = seed;
    }

    /// Builds the tables for `(rho, theta)` and a `w`×`h` image, unless they
    /// are already built for them.
    fn prepare(&mut self, rho: f32, theta: f32, w: usize, h: usize) {
        let key = (rho.to_bits(), theta.to_bits(), w, h);
        if self.key == Some(key) {
            return;
        }
        let irho = 1.0f32 / rho;
        let numangle = num_angles(theta as f64);
        let numrho = ((2 * (w + h) + 1) as f32 / rho).round_ties_even() as usize;
        assert!(
            numangle.saturating_mul(numrho) < i32::MAX as usize,
            "Hough accumulator too large"
        );
        self.numangle = numangle;
        self.numrho = numrho;
        self.cos.clear();
        self.sin.clear();
        self.row_offset.clear();
        for n in 0..numangle {
            let a = n as f64 * theta as f64;
            self.cos.push((a.cos() * irho as f64) as f32);
            self.sin.push((a.sin() * irho as f64) as f32);
            self.row_offset.push((n * numrho + (numrho - 1) / 2) as i32);
        }
        // |x cos + y sin| <= (w + h) / rho; the fast rounding needs < 2^22.
        self.magic_round = ((w + h) as f64 * irho as f64) < (1u32 << 21) as f64;
        self.bins.resize(numangle, 0);
        self.accum.resize(numangle * numrho, 0);
        self.key = Some(key);
    }

    /// Accumulator index of point `(x, y)` for every angle, into `bins`.
    #[inline]
    fn compute_bins(&mut self, x: i32, y: i32) {
        let (xf, yf) = (x as f32, y as f32);
        let n = self.bins.len();
        let (cos, sin, off) = (&self.cos[..n], &self.sin[..n], &self.row_offset[..n]);
        let bins = self.bins.iter_mut().zip(cos).zip(sin).zip(off);
        if self.magic_round {
            // Adding 1.5 · 2^23 rounds |v| < 2^22 to an integer, half to
            // even, in the low mantissa bits: the same as `cvRound`, and it
            // vectorises (a saturating `as i32` does not).
            const MAGIC: f32 = 12_582_912.0;
            let magic_bits = MAGIC.to_bits() as i32;
            for (((b, &c), &s), &o) in bins {
                let v = xf * c + yf * s;
                *b = ((v + MAGIC).to_bits() as i32 - magic_bits) + o;
            }
        } else {
            for (((b, &c), &s), &o) in bins {
                *b = (xf * c + yf * s).round_ties_even() as i32 + o;
            }
        }
    }

    /// Finds line segments in `edges` (non-zero pixels are edge points) into
    /// `out` (cleared first), following the rules in the
    /// [type documentation](ProbabilisticHough).
    ///
    /// * `edges`: the binary edge map, e.g. a Canny output.
    /// * `params`: see [`HoughParams`].
    /// * `out`: receives the segments, in OpenCV's order.
    ///
    /// # Panics
    /// If `rho` or `theta` is not positive and finite, or the image is 32768
    /// pixels or more in either direction.
    pub fn detect(&mut self, edges: &Plane, params: &HoughParams, out: &mut Vec<LineSegment>) {
        out.clear();
        let rho = params.rho as f32;
        let theta = params.theta as f32;
        assert!(rho > 0.0 && rho.is_finite(), "rho must be positive");
        assert!(theta > 0.0 && theta.is_finite(), "theta must be positive");
        let (w, h) = (edges.width(), edges.height());
        assert!(w < 32768 && h < 32768, "image too large for the fixed point walk");
        if w == 0 || h == 0 || params.max_lines == 0 {
            return;
        }
        self.prepare(rho, theta, w, h);
        let threshold = params.threshold;
        let line_length = params.min_line_length.round_ties_even() as i32;
        let line_gap = params.max_line_gap.round_ties_even() as i32;
        let (wi, hi) = (w as i32, h as i32);

        self.accum.fill(0);
        self.mask.resize(w * h, 0);
        self.points.clear();
        for (y, (src, mask)) in edges.data().chunks(w).zip(self.mask.chunks_mut(w)).enumerate() {
            for (m, &e) in mask.iter_mut().zip(src) {
                *m = (e != 0) as u8;
            }
            collect_points(mask, y as i32, &mut self.points);
        }

        let mut rng = CvRng::new(self.seed);
        let mut count = self.points.len();
        while count > 0 {
            let idx = rng.below(count as u32) as usize;
            let (j, i) = self.points[idx];
            self.points[idx] = self.points[count - 1];
            count -= 1;
            if self.mask[i as usize * w + j as usize] == 0 {
                continue;
            }

            // Vote; the best bin is the first angle with the largest count.
            self.compute_bins(j, i);
            let mut max_val = threshold - 1;
            let mut max_n = 0usize;
            for (n, &b) in self.bins.iter().enumerate() {
                let cell = &mut self.accum[b as usize];
                *cell += 1;
                if *cell > max_val {
                    max_val = *cell;
                    max_n = n;
                }
            }
            if max_val < threshold {
                continue;
            }

            let walk = Walk::new(j, i, -self.sin[max_n], self.cos[max_n]);
            let mut ends = [(j, i); 2];
            for (k, end) in ends.iter_mut().enumerate() {
                let mut gap = 0;
                let (mut x, mut y, dx, dy) = walk.start(k);
                loop {
                    let (px, py) = walk.pixel(x, y);
                    if px < 0 || px >= wi || py < 0 || py >= hi {
                        break;
                    }
                    if self.mask[py as usize * w + px as usize] != 0 {
                        gap = 0;
                        *end = (px, py);
                    } else {
                        gap += 1;
                        if gap > line_gap {
                            break;
                        }
                    }
                    x += dx;
                    y += dy;
                }
            }

            let good = (ends[1].0 - ends[0].0).abs() >= line_length || (ends[1].1 - ends[0].1).abs() >= line_length;

            for (k, &end) in ends.iter().enumerate() {
                let (mut x, mut y, dx, dy) = walk.start(k);
                loop {
                    let (px, py) = walk.pixel(x, y);
                    let at = py as usize * w + px as usize;
                    if self.mask[at] != 0 {
                        if good {
                            self.compute_bins(px, py);
                            for &b in &self.bins {
                                self.accum[b as usize] -= 1;
                            }
                        }
                        self.mask[at] = 0;
                    }
                    if (px, py) == end {
                        break;
                    }
                    x += dx;
                    y += dy;
                }
            }

            if good {
                out.push(LineSegment {
                    x1: ends[0].0,
                    y1: ends[0].1,
                    x2: ends[1].0,
                    y2: ends[1].1,
                });
                if out.len() >= params.max_lines {
                    return;
                }
            }
        }
    }
}

/// Appends `(x, y)` of every set pixel of mask row `row` (row index `y`).
fn collect_points(row: &[u8], y: i32, points: &mut Vec<(i32, i32)>) {
    const CHUNK: usize = 32;
    for (c, chunk) in row.chunks(CHUNK).enumerate() {
        if chunk.iter().fold(0u8, |acc, &v| acc | v) == 0 {
            continue;
        }
        for (i, &v) in chunk.iter().enumerate() {
            if v != 0 {
                points.push(((c * CHUNK + i) as i32, y));
            }
        }
    }
}

/// The fixed-point walk along a line through `(x0, y0)` with direction
/// `(a, b) = (-sin, cos)` of the line's normal angle.
#[derive(Clone, Copy, Debug)]
struct Walk {
    /// Step along x (one whole pixel per step) rather than along y.
    along_x: bool,
    x0: i32,
    y0: i32,
    dx0: i32,
    dy0: i32,
}

impl Walk {
    const SHIFT: u32 = 16;

    fn new(j: i32, i: i32, a: f32, b: f32) -> Self {
        let one = (1i32 << Self::SHIFT) as f32;
        let half = 1i32 << (Self::SHIFT - 1);
        if a.abs() > b.abs() {
            Walk {
                along_x: true,
                x0: j,
                y0: (i << Self::SHIFT) + half,
                dx0: if a > 0.0 { 1 } else { -1 },
                dy0: (b * one / a.abs()).round_ties_even() as i32,
            }
        } else {
            Walk {
                along_x: false,
                x0: (j << Self::SHIFT) + half,
                y0: i,
                dx0: (a * one / b.abs()).round_ties_even() as i32,
                dy0: if b > 0.0 { 1 } else { -1 },
            }
        }
    }

    /// Start position and step of direction `k` (0 forward, 1 backward).
    fn start(&self, k: usize) -> (i32, i32, i32, i32) {
        if k == 0 {
            (self.x0, self.y0, self.dx0, self.dy0)
        } else {
            (self.x0, self.y0, -self.dx0, -self.dy0)
        }
    }

    /// The pixel `(column, row)` of a walk position.
    #[inline]
    fn pixel(&self, x: i32, y: i32) -> (i32, i32) {
        if self.along_x {
            (x, y >> Self::SHIFT)
        } else {
            (x >> Self::SHIFT, y)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn magic_rounding_is_cv_round() {
        let mut h = ProbabilisticHough::new();
        h.prepare(1.0, std::f32::consts::PI / 180.0, 640, 480);
        assert!(h.magic_round);
        let mut exact = vec![0; h.bins.len()];
        for y in (0..480).step_by(7) {
            for x in (0..640).step_by(5) {
                h.magic_round = false;
                h.compute_bins(x, y);
                exact.copy_from_slice(&h.bins);
                h.magic_round = true;
                h.compute_bins(x, y);
                assert_eq!(h.bins, exact, "point {x},{y}");
            }
        }
        // Ties go to even, as cvRound (SSE2 cvtss2si) does.
        const MAGIC: f32 = 12_582_912.0;
        let round = |v: f32| (v + MAGIC).to_bits() as i32 - MAGIC.to_bits() as i32;
        assert_eq!(
            [round(2.5), round(3.5), round(-2.5), round(-0.5), round(0.49999997)],
            [2, 4, -2, 0, 0]
        );
    }

    #[test]
    fn detect_is_the_same_with_either_rounding() {
        let (w, h) = (200usize, 150usize);
        let mut data = vec![0u8; w * h];
        for t in 0..140 {
            data[(5 + t) * w + 20 + t / 3] = 255; // steep line
            data[(70 + t / 4) * w + 10 + t] = 255; // shallow line
            data[(t * 7919 % h) * w + t * 104_729 % w] = 255; // scattered points
        }
        let edges = Plane::from_vec(w, h, data).unwrap();
        let params = HoughParams {
            threshold: 30,
            min_line_length: 30.0,
            max_line_gap: 4.0,
            ..HoughParams::default()
        };
        let mut hough = ProbabilisticHough::new();
        let mut fast = Vec::new();
        hough.detect(&edges, &params, &mut fast);
        assert!(hough.magic_round && fast.len() >= 2, "{fast:?}");
        // Same key, so `prepare` keeps the flag forced off.
        hough.magic_round = false;
        let mut slow = Vec::new();
        hough.detect(&edges, &params, &mut slow);
        assert!(!hough.magic_round);
        assert_eq!(fast, slow);
    }

    #[test]
    fn rng_follows_cv_rng() {
        // state' = lo32(state) * 4164903690 + hi32(state)
        let mut r = CvRng::new(u64::MAX);
        let s1 = 0xffff_ffffu64 * 4_164_903_690 + 0xffff_ffff;
        assert_eq!(r.next_u32(), s1 as u32);
        let s2 = (s1 & 0xffff_ffff) * 4_164_903_690 + (s1 >> 32);
        assert_eq!(r.next_u32(), s2 as u32);
        assert_eq!(CvRng::new(0).state, 0xffff_ffff);
        assert_eq!(num_angles(std::f32::consts::PI as f64 / 180.0), 180);
        assert_eq!(num_angles((std::f64::consts::PI / 180.0) as f32 as f64), 180);
    }
}
