//! Signed line voting: a Hough transform that keeps each edge point's
//! gradient direction, so a bright-to-dark edge and a dark-to-bright edge on
//! the same line vote in different accumulators.
//!
//! Parametrisation (chosen so that the axis-angle convention falls out
//! directly): a line at angle `a` from the image vertical (degrees,
//! −90 ≤ a < 90, in 1° bins) has the unit normal n = (cos a, sin a), which
//! points to the line's right when looking up the image. Its distance is
//! ρ = (p − c)·n for any point p on it, c the image centre, in bins of one
//! pixel. An edge point whose gradient g has g·n > 0 (brighter to the right)
//! votes in the `Rising` accumulator, otherwise in `Falling`.
//!
//! Each edge point votes only at the angles within ±[`SPREAD`] bins of its own
//! gradient direction, so texture with scattered gradient directions (marine
//! snow, gravel) spreads its votes thinly while a straight edge piles them in
//! one cell. Ragged edges also wander across neighbouring ρ bins, so peaks
//! and cell reads use the accumulator smoothed along ρ with weights
//! [1, 2, 1] (a cell's *smoothed* value is `a[ρ−1] + 2·a[ρ] + a[ρ+1]`, so
//! a clean line whose points share one ρ bin scores 2 per point).

/// Half-width of the angle window an edge point votes in, bins (degrees).
/// Real edges are ragged: their gradient directions scatter by several
/// degrees around the line's normal.
pub const SPREAD: i32 = 4;

/// Number of angle bins (1° each, −90..=89).
pub const ANGLES: usize = 180;

/// Angle bins each edge point votes in.
const WINDOW: usize = 2 * SPREAD as usize + 1;

/// Which way the intensity steps across a line, looking along +n (to the right).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Polarity {
    /// Darker on the left, brighter on the right.
    Rising = 0,
    /// Brighter on the left, darker on the right.
    Falling = 1,
}

/// An edge pixel: position (in the plane the gradients came from) and gradient.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EdgePoint {
    pub x: f32,
    pub y: f32,
    pub gx: f32,
    pub gy: f32,
}

/// A cell of the accumulator that is a local maximum.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Peak {
    /// Angle bin index (angle = bin − 90 degrees).
    pub angle_bin: usize,
    /// ρ in pixels (bin centre).
    pub rho: f32,
    pub polarity: Polarity,
    /// Smoothed votes (a clean line whose points share one ρ bin scores 2 per point).
    pub votes: u32,
}

impl Peak {
    /// The line's angle from the vertical, degrees.
    pub fn angle_deg(&self) -> f32 {
        self.angle_bin as f32 - 90.0
    }
}

/// The two accumulators and their trigonometric tables; reused between frames.
#[derive(Clone, Debug, Default)]
pub struct LineVoter {
    /// cos and sin of each angle bin's normal, and the bin's first cell in
    /// a polarity's accumulator, for bins 0..`ANGLES + WINDOW` with
    /// wrap-around (index i is bin i mod `ANGLES`): a point's window is one
    /// contiguous slice of each.
    cos: Vec<f32>,
    sin: Vec<f32>,
    rows: Vec<u32>,
    /// Each point's first voted bin (scratch of [`vote`](Self::vote)).
    first: Vec<u32>,
    /// `[polarity][angle][rho]`, flattened.
    acc: Vec<u16>,
    /// `acc` smoothed along ρ ([1, 2, 1], quarter votes).
    smooth: Vec<u16>,
    rhos: usize,
    rho_half: i32,
    width: usize,
    height: usize,
}

/// The direction of the gradient (gx, gy), degrees in −180..=180: the
/// angle of atan2(gy, gx), from a polynomial (Abramowitz & Stegun 4.4.47 on
/// the octant |y| ≤ |x|, then mirrored), within 0.001° of `f32::atan2`.
/// A voter bin therefore differs from exact rounding only for gradients
/// within 0.001° of a half-degree boundary. (0, 0) gives 0.
pub fn gradient_angle_deg(gy: f32, gx: f32) -> f32 {
    // Written with selects rather than early returns, so that a loop over
    // many points vectorises.
    let (ax, ay) = (gx.abs(), gy.abs());
    let (num, den) = (ax.min(ay), ax.max(ay));
    let z = if den == 0.0 { 0.0 } else { num / den };
    let z2 = z * z;
    let t = z
        * (0.999_977_26
            + z2 * (-0.332_623_47
                + z2 * (0.193_543_46 + z2 * (-0.116_432_87 + z2 * (0.052_653_32 - z2 * 0.011_721_2)))));
    let deg = t.to_degrees();
    let deg = if ay > ax { 90.0 - deg } else { deg };
    let deg = if gx < 0.0 { 180.0 - deg } else { deg };
    if gy < 0.0 {
        -deg
    } else {
        deg
    }
}

impl LineVoter {
    /// Prepares the accumulators for a `width`×`height` plane and clears them.
    pub fn reset(&mut self, width: usize, height: usize) {
        let bin_angle = |i: usize| ((i % ANGLES) as f32 - 90.0).to_radians();
        if self.cos.len() != ANGLES + WINDOW {
            self.cos = (0..ANGLES + WINDOW).map(|i| bin_angle(i).cos()).collect();
            self.sin = (0..ANGLES + WINDOW).map(|i| bin_angle(i).sin()).collect();
        }
        let half_diag = ((width * width + height * height) as f32).sqrt() / 2.0;
        self.rho_half = half_diag.ceil() as i32 + 1;
        self.rhos = 2 * self.rho_half as usize + 1;
        if self.rows.get(1) != Some(&(self.rhos as u32)) {
            self.rows = (0..ANGLES + WINDOW)
                .map(|i| ((i % ANGLES) * self.rhos) as u32)
                .collect();
        }
        self.width = width;
        self.height = height;
        self.acc.clear();
        self.acc.resize(2 * ANGLES * self.rhos, 0);
        self.smooth.clear();
        self.smooth.resize(2 * ANGLES * self.rhos, 0);
    }

    /// Computes the ρ-smoothed accumulator; call after the last [`vote`](Self::vote).
    pub fn finish(&mut self) {
        let rhos = self.rhos;
        for (src, dst) in self.acc.chunks_exact(rhos).zip(self.smooth.chunks_exact_mut(rhos)) {
            dst[0] = 2 * src[0] + src[1];
            dst[rhos - 1] = src[rhos - 2] + 2 * src[rhos - 1];
            for ((d, w), _) in dst[1..rhos - 1].iter_mut().zip(src.windows(3)).zip(0..) {
                *d = w[0].saturating_add(w[1].saturating_mul(2)).saturating_add(w[2]);
            }
        }
    }

    /// Number of ρ bins per angle.
    pub fn rho_bins(&self) -> usize {
        self.rhos
    }

    /// Casts the votes of every point. Call [`reset`](Self::reset) first.
    ///
    /// The point's own angle bin is `round(atan2(gy, gx))` (by
    /// [`gradient_angle_deg`]) folded into −90..89 (the normal n or −n,
    /// whichever has cos ≥ 0); the polarity is decided at each voted angle by
    /// the sign of g·n (0 counts as `Falling`); ρ is rounded half up (ρ is
    /// offset by half the diagonal, so it is never negative here).
    pub fn vote(&mut self, points: &[EdgePoint]) {
        let (cx, cy) = ((self.width as f32 - 1.0) / 2.0, (self.height as f32 - 1.0) / 2.0);
        let half = self.rho_half as f32 + 0.5;
        let falling = (ANGLES * self.rhos) as u32;
        // Each point's first voted bin, in 0..180 (its own bin, round half
        // away from zero, minus SPREAD, wrapped: bin 180 is −90°), in one
        // branch-free pass over the points; the window's bins wrap through
        // the extended tables.
        self.first.clear();
        self.first.extend(points.iter().map(|p| {
            let a = gradient_angle_deg(p.gy, p.gx);
            let folded = if a >= 90.0 {
                a - 180.0
            } else if a < -90.0 {
                a + 180.0
            } else {
                a
            };
            // −90 ≤ folded < 90: the bin before wrapping is in −SPREAD..=180−SPREAD.
            let bin = folded.round() as i32 + 90 - SPREAD;
            (if bin < 0 { bin + ANGLES as i32 } else { bin }) as u32
        }));
        for (p, &first) in points.iter().zip(&self.first) {
            let first = first as usize;
            let (dx, dy) = (p.x - cx, p.y - cy);
            let window = first..first + WINDOW;
            let (cos, sin, rows) = (&self.cos[window.clone()], &self.sin[window.clone()], &self.rows[window]);
            // The window's cells, computed lane-parallel, then counted.
            let mut cells = [0u32; WINDOW];
            for (k, cell) in cells.iter_mut().enumerate() {
                let (c, s) = (cos[k], sin[k]);
                let rho = dx * c + dy * s;
                let pol = u32::from(p.gx * c + p.gy * s <= 0.0);
                *cell = pol * falling + rows[k] + (rho + half) as u32;
            }
            // No overflow: a cell counts points within one pixel of one
            // line through the plane, far fewer than 65535.
            for &cell in &cells {
                self.acc[cell as usize] += 1;
            }
        }
    }

    /// Smoothed votes in one cell (2 per point of a clean line).
    pub fn votes(&self, polarity: Polarity, angle_bin: usize, rho: f32) -> u32 {
        let r = (rho + self.rho_half as f32).round();
        if r < 0.0 || r as usize >= self.rhos {
            return 0;
        }
        self.smooth[((polarity as usize) * ANGLES + angle_bin) * self.rhos + r as usize] as u32
    }

    /// Appends to `out` the local maxima of the smoothed accumulator (over the 3×3 neighbourhood in angle and ρ, angle wrapping at ±90° with ρ mirrored and polarity swapped) with
    /// at least `min_votes` votes, strongest first, at most `max_peaks`.
    ///
    /// Ties: a cell is a maximum when no neighbour is greater and no
    /// neighbour earlier in scan order (angle, then ρ) is equal, so a plateau
    /// yields one peak, its first cell.
    pub fn peaks(&self, min_votes: u32, max_peaks: usize, out: &mut Vec<Peak>) {
        out.clear();
        let rhos = self.rhos;
        let at = |pol: usize, a: isize, r: isize| -> u16 {
            // Wrap in angle: bin −1 is bin 179 with ρ and polarity flipped.
            let (mut pol, mut a, mut r) = (pol, a, r);
            if a < 0 || a >= ANGLES as isize {
                a = a.rem_euclid(ANGLES as isize);
                r = rhos as isize - 1 - r;
                pol ^= 1;
            }
            if r < 0 || r >= rhos as isize {
                return 0;
            }
            self.smooth[(pol * ANGLES + a as usize) * rhos + r as usize]
        };
        for pol in 0..2 {
            for a in 0..ANGLES {
                let row = &self.smooth[(pol * ANGLES + a) * rhos..][..rhos];
                // Almost every cell is below `min_votes`: skip 32 at a time.
                let least = min_votes.clamp(1, u16::MAX as u32 + 1);
                for (c, chunk) in row.chunks(32).enumerate() {
                    if (chunk.iter().fold(0, |m, &v| m.max(v)) as u32) < least {
                        continue;
                    }
                    for (j, &v) in chunk.iter().enumerate() {
                        let r = 32 * c + j;
                        if (v as u32) < least {
                            continue;
                        }
                        let mut is_max = true;
                        'n: for da in -1isize..=1 {
                            for dr in -1isize..=1 {
                                if da == 0 && dr == 0 {
                                    continue;
                                }
                                let u = at(pol, a as isize + da, r as isize + dr);
                                let earlier = da < 0 || (da == 0 && dr < 0);
                                if u > v || (u == v && earlier) {
                                    is_max = false;
                                    break 'n;
                                }
                            }
                        }
                        if is_max {
                            out.push(Peak {
                                angle_bin: a,
                                rho: r as f32 - self.rho_half as f32,
                                polarity: if pol == 0 { Polarity::Rising } else { Polarity::Falling },
                                votes: v as u32,
                            });
                        }
                    }
                }
            }
        }
        out.sort_unstable_by(|p, q| {
            q.votes
                .cmp(&p.votes)
                .then(p.angle_bin.cmp(&q.angle_bin))
                .then(p.rho.total_cmp(&q.rho))
        });
        out.truncate(max_peaks);
    }

    /// cos and sin of an angle bin's normal.
    pub fn normal(&self, angle_bin: usize) -> (f32, f32) {
        (self.cos[angle_bin], self.sin[angle_bin])
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Edge points of a vertical edge at x = x0 over all rows, gradient +x.
    fn vertical_edge(x0: f32, h: usize, gx: f32) -> Vec<EdgePoint> {
        (0..h)
            .map(|y| EdgePoint {
                x: x0,
                y: y as f32,
                gx,
                gy: 0.0,
            })
            .collect()
    }

    #[test]
    fn a_vertical_rising_edge_peaks_at_angle_zero() {
        let mut v = LineVoter::default();
        v.reset(100, 80);
        v.vote(&vertical_edge(60.0, 80, 50.0));
        v.finish();
        let mut peaks = Vec::new();
        v.peaks(10, 4, &mut peaks);
        let p = peaks[0];
        assert_eq!(p.angle_deg(), 0.0);
        assert_eq!(p.polarity, Polarity::Rising);
        // Centre x = 49.5; ρ = 10.5 rounds to bin 11 (half-way rounds away from zero) or 10.
        assert!((p.rho - 10.5).abs() <= 0.5, "{}", p.rho);
        // All 80 points fall in one bin: smoothed 2·80.
        assert_eq!(p.votes, 160);
    }

    #[test]
    fn a_falling_edge_votes_in_the_other_accumulator() {
        let mut v = LineVoter::default();
        v.reset(100, 80);
        v.vote(&vertical_edge(30.0, 80, -50.0));
        v.finish();
        let mut peaks = Vec::new();
        v.peaks(10, 4, &mut peaks);
        assert_eq!(peaks[0].polarity, Polarity::Falling);
        assert_eq!(peaks[0].angle_deg(), 0.0);
    }

    #[test]
    fn a_tilted_edge_gives_its_axis_angle() {
        // A line at 30° from the vertical, top leaning right: direction
        // (sin 30, −cos 30); its right normal (cos 30, sin 30).
        let a = 30f32.to_radians();
        let (dx, dy) = (a.sin(), -a.cos());
        let (nx, ny) = (a.cos(), a.sin());
        let pts: Vec<_> = (-40..40)
            .map(|t| EdgePoint {
                x: 50.0 + t as f32 * dx,
                y: 40.0 + t as f32 * dy,
                gx: nx,
                gy: ny,
            })
            .collect();
        let mut v = LineVoter::default();
        v.reset(100, 80);
        v.vote(&pts);
        v.finish();
        let mut peaks = Vec::new();
        v.peaks(10, 1, &mut peaks);
        assert_eq!(peaks[0].angle_deg(), 30.0);
        assert_eq!(peaks[0].polarity, Polarity::Rising);
    }

    #[test]
    fn scattered_gradients_make_no_strong_peak() {
        // 200 points with gradient directions spread over all angles.
        let pts: Vec<_> = (0..200)
            .map(|i| {
                let t = i as f32 * 2.399; // golden angle, radians
                EdgePoint {
                    x: (i * 37 % 100) as f32,
                    y: (i * 53 % 80) as f32,
                    gx: t.cos(),
                    gy: t.sin(),
                }
            })
            .collect();
        let mut v = LineVoter::default();
        v.reset(100, 80);
        v.vote(&pts);
        v.finish();
        let mut peaks = Vec::new();
        v.peaks(1, 1, &mut peaks);
        assert!(peaks[0].votes <= 4 * 6, "{}", peaks[0].votes);
    }

    #[test]
    fn the_fast_gradient_angle_is_within_a_thousandth_of_a_degree() {
        let mut worst = 0f32;
        for gy in (-1020..=1020).step_by(7) {
            for gx in (-1020..=1020).step_by(5) {
                let (x, y) = (gx as f32, gy as f32);
                let exact = y.atan2(x).to_degrees();
                let mut d = (gradient_angle_deg(y, x) - exact).abs();
                if d > 180.0 {
                    d = 360.0 - d; // ±180 are the same direction
                }
                worst = worst.max(d);
            }
        }
        assert!(worst < 1e-3, "worst error {worst}°");
        assert_eq!(gradient_angle_deg(0.0, 0.0), 0.0);
        assert_eq!(gradient_angle_deg(0.0, 5.0), 0.0);
        assert_eq!(gradient_angle_deg(5.0, 0.0), 90.0);
        assert_eq!(gradient_angle_deg(-5.0, 0.0), -90.0);
        assert_eq!(gradient_angle_deg(0.0, -5.0), 180.0);
    }
}
