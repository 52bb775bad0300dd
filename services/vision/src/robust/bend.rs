//! The tangent of a bending pipe at the middle row, from both edges fitted
//! as parabolas.
//!
//! A pipe that bends within the frame has edges that are curves, and the
//! convention measures it by its tangent and position where it crosses the
//! middle row. A straight line fitted to a curved edge (the accumulator's
//! peak, or a fit to the points near it) is a chord or a tangent somewhere
//! else along the bend, and its angle is off by the bend between there and
//! the middle row: up to 10° on the generator's strongest bends.
//!
//! [`fit_bend`] fits both edges at once in the frame of the pair's axis:
//! with `s` the distance up along the axis and `n` the distance across it
//! (to the right), edge `k` is `n = a_k + b_k·s + c·s²`. The two edges share
//! the bend `c` (the edges of a band bend together) and keep their own
//! slope `b_k` (perspective tapers a pipe). The fit runs in rounds; each
//! gathers the edge points within a tolerance of the previous round's
//! curves whose gradient agrees with the edge's sense and with the curve's
//! local normal, so that the fit grows along the edges from where the
//! straight lines touch them. The last rounds refit on the points near the
//! middle row only, so that the tangent is measured where it is: a parabola
//! through a straight leg and a corner's elbow beyond it would otherwise
//! turn it towards the elbow too early.
//!
//! [`fit_curve`] runs the growing rounds alone for a candidate pair before
//! it is ranked, so that a bending pipe can be verified along its curve
//! (its straight pair meets the edges over part of their length only).
//! Both work on a [`Corridor`]: the plane's edge points held by column,
//! loaded once per pass.

use pipetrack_common::geometry;

use super::lines::EdgePoint;
use super::LineHalf;

/// Tolerance (px, half resolution) of the growing rounds: the first gathers
/// around the straight lines, each later one around the curves before it,
/// until a round gathers the same points as the one before or
/// [`GROW_ROUNDS`] have run.
const GROW_TOL: f64 = 3.0;
const GROW_ROUNDS: usize = 8;
/// A candidate's curve ([`fit_curve`]) gives up after this many growing
/// rounds when its bend is still under [`EARLY_BEND_PX`] (px over half the
/// length its points span).
const EARLY_ROUND: usize = 2;
const EARLY_BEND_PX: f64 = 2.0;
/// A candidate's curve is fitted on every `CURVE_STRIDE`-th edge point of
/// its corridor (in the plane's scan order): half the work, and still a
/// point every 2 px or so along a clean edge.
const CURVE_STRIDE: usize = 2;
/// Least bend of a candidate's curve ([`fit_curve`]), px over half the
/// length its points span: a slighter one leaves the straight pair as it is.
const MIN_CURVE_BEND_PX: f64 = 4.0;
/// Tolerances of the rounds that then tighten the fit, on the points within
/// `band` rows of the middle row only.
const TIGHT_TOL: [f64; 2] = [2.5, 2.0];
/// A point's gradient must lie within this angle of the curve's normal, degrees.
const NORMAL_TOL_DEG: f32 = 20.0;
/// Fewest points on each edge for a round's fit.
const MIN_POINTS: usize = 12;
/// Largest bend accepted, 1/px at half resolution (the curvature 2c): well
/// beyond the strongest bend that still looks like one pipe across a frame.
const MAX_CURVATURE: f64 = 0.004;
/// Least bend that counts: the parabolas must leave their tangents by this
/// much over half the length their points span (px, half resolution); a
/// slighter bend is measurement noise on a straight pipe.
const MIN_BEND_PX: f64 = 1.0;
/// The corridor around each straight line that the rounds draw their points
/// from: `CORRIDOR_PX + CORRIDOR_BEND·s²/2` either side at `s` from the
/// middle (px, half resolution), room for a bend of curvature
/// `CORRIDOR_BEND` (1/px) that the line touches there. The generator's
/// strongest bends are 0.0016/px at half resolution.
const CORRIDOR_PX: f64 = 8.0;
const CORRIDOR_BEND: f64 = 0.002;
/// Scale of `s` inside the fit (keeps the normal equations well conditioned).
const S_SCALE: f64 = 100.0;

/// Both edges of a pair refitted as parabolas (see the module doc), given as
/// their tangent lines where each crosses the middle row.
///
/// Parameters: `corridor`, loaded with the half-resolution plane's edge
/// points ([`Corridor::load`]; it also holds the points near either line,
/// see [`CORRIDOR_PX`], which all rounds draw from); `left` and `right`,
/// the pair's straight edge lines (centred coordinates), left first; `sign`,
/// +1 when the pipe is brighter than the bed (its left edge rises); `band`,
/// how many rows either side of the middle row the tightening rounds keep.
///
/// Rounds: up to [`GROW_ROUNDS`] at [`GROW_TOL`], each gathering the points
/// near the curves of the round before (the straight lines at first) and
/// refitting; they stop early once a round gathers as many points on each
/// edge as the one before. Then one round at each of [`TIGHT_TOL`], on the
/// points within `band` rows of the middle row.
///
/// Result: the two tangent lines, left first, each through its edge's
/// middle-row crossing, with the angle taken within 90° of the input line's
/// (so `rho` keeps its side). `None` when:
/// - a round gathers fewer than [`MIN_POINTS`] points on either edge, or the
///   fit is singular;
/// - the bend the growing rounds fitted exceeds [`MAX_CURVATURE`], or is
///   below [`MIN_BEND_PX`] over the length they reached (a straight pipe:
///   its refined straight lines are the better measure);
/// - the axis runs within about 12° of the horizontal (the middle row is no
///   place to measure it);
/// - either edge's points in the last round do not reach past its
///   middle-row crossing on both sides (the tangent there would be
///   extrapolated).
pub(super) fn fit_bend(
    corridor: &mut Corridor,
    left: &LineHalf,
    right: &LineHalf,
    sign: f32,
    band: f64,
) -> Option<[LineHalf; 2]> {
    let fit = fit_rounds(corridor, left, right, sign, Some(band))?;
    let Rounds {
        o, u, m, model, span, ..
    } = fit;
    let lines = [left, right];
    let mut out = [LineHalf::default(); 2];
    for k in 0..2 {
        let s = middle_row_crossing(o, u, m, model[k])?;
        if s <= span[k][0] || s >= span[k][1] {
            return None;
        }
        out[k] = tangent_line(o, u, m, model[k], s, lines[k].angle);
    }
    Some(out)
}

/// Where edge `n = a + b·s + c·s²` (frame origin `o`, up `u`, across `m`,
/// centred coordinates) crosses the middle row (centred y = 0): its `s`,
/// by Newton's method from 0; `None` where the edge runs within about 12°
/// of the row or the method does not settle.
fn middle_row_crossing(o: (f64, f64), u: (f64, f64), m: (f64, f64), [a, b, c]: [f64; 3]) -> Option<f64> {
    let y_at = |s: f64| o.1 + s * u.1 + (a + b * s + c * s * s) * m.1;
    let dy_at = |s: f64| u.1 + (b + 2.0 * c * s) * m.1;
    let mut s = 0.0;
    for _ in 0..8 {
        let d = dy_at(s);
        if d.abs() < 0.2 {
            return None;
        }
        s -= y_at(s) / d;
    }
    (y_at(s).abs() <= 0.05).then_some(s)
}

/// The tangent line at the middle row of edge `n = a + b·s + c·s²` (frame
/// origin `o`, up `u`, across `m`, centred coordinates), its angle taken
/// within 90° of `was`; `None` as [`middle_row_crossing`].
pub(super) fn middle_row_tangent(
    o: (f32, f32),
    u: (f32, f32),
    m: (f32, f32),
    model: [f32; 3],
    was: f32,
) -> Option<LineHalf> {
    let f = |v: (f32, f32)| (v.0 as f64, v.1 as f64);
    let (o, u, m) = (f(o), f(u), f(m));
    let model = model.map(|v| v as f64);
    let s = middle_row_crossing(o, u, m, model)?;
    Some(tangent_line(o, u, m, model, s, was))
}

/// A candidate pair's edges as one bent band, for verifying it along the
/// curve: both edges grown as parabolas sharing one bend, as the growing
/// rounds of [`fit_bend`] do (no tightening rounds: the whole frame counts),
/// on every [`CURVE_STRIDE`]-th point of the corridor.
///
/// Parameters: `corridor`, loaded with the plane's edge points; `left` and
/// `right`, the pair's straight lines (centred coordinates), left first;
/// `sign`, +1 when the pipe is brighter than the bed.
///
/// Result: the edges' tangent lines at the axis frame's origin (the
/// midpoint of the straight lines' feet), the bend `c` (each edge is its
/// tangent line plus `c·s²` across the axis at `s` px up it from that
/// origin) and the origin. `None` as [`fit_bend`] for its growing rounds,
/// when the bend is under [`EARLY_BEND_PX`] after [`EARLY_ROUND`] rounds, and
/// when it is under [`MIN_CURVE_BEND_PX`] at the end.
pub(super) fn fit_curve(
    corridor: &mut Corridor,
    left: &LineHalf,
    right: &LineHalf,
    sign: f32,
) -> Option<([LineHalf; 2], f32, (f32, f32))> {
    let fit = fit_rounds(corridor, left, right, sign, None)?;
    if fit.bend_px < MIN_CURVE_BEND_PX {
        return None;
    }
    let lines = [left, right];
    let mut out = [LineHalf::default(); 2];
    for k in 0..2 {
        out[k] = tangent_line(fit.o, fit.u, fit.m, fit.model[k], 0.0, lines[k].angle);
    }
    Some((out, fit.model[0][2] as f32, (fit.o.0 as f32, fit.o.1 as f32)))
}

/// The tangent line of edge `n = a + b·s + c·s²` (frame origin `o`, up `u`,
/// across `m`) at `s`, its angle taken within 90° of `was` (so `rho` keeps
/// its side).
fn tangent_line(o: (f64, f64), u: (f64, f64), m: (f64, f64), [a, b, c]: [f64; 3], s: f64, was: f32) -> LineHalf {
    let n = a + b * s + c * s * s;
    let p = (o.0 + s * u.0 + n * m.0, o.1 + s * u.1 + n * m.1);
    let slope = b + 2.0 * c * s;
    let d = (u.0 + slope * m.0, u.1 + slope * m.1);
    // Angle of the up direction d = (sin a, −cos a).
    let was = was as f64;
    let angle = was + geometry::angle_diff_deg(d.0.atan2(-d.1).to_degrees(), was);
    let r = angle.to_radians();
    LineHalf {
        angle: angle as f32,
        rho: (p.0 * r.cos() + p.1 * r.sin()) as f32,
    }
}

/// What the rounds fitted: the axis frame (origin `o`, up `u`, across `m`,
/// centred coordinates), each edge's `[a, b, c]`, and the `s` range of each
/// edge's points in the last round.
struct Rounds {
    o: (f64, f64),
    u: (f64, f64),
    m: (f64, f64),
    model: [[f64; 3]; 2],
    span: [[f64; 2]; 2],
    /// How far the grown parabolas leave their tangents over half the
    /// length their points span, px.
    bend_px: f64,
}

/// The rounds of [`fit_bend`]: the growing rounds, then (with `band`) the
/// tightening rounds on the points within `band` rows of the middle row;
/// `None` as documented there (except the middle-row conditions).
fn fit_rounds(
    corridor: &mut Corridor,
    left: &LineHalf,
    right: &LineHalf,
    sign: f32,
    band: Option<f64>,
) -> Option<Rounds> {
    // The axis frame: up along the mean direction, across to its right, from
    // the midpoint of the two lines' feet.
    let mean = super::mean_angle(left.angle, right.angle).to_radians() as f64;
    let u = (mean.sin(), -mean.cos());
    let m = (mean.cos(), mean.sin());
    if u.1.abs() < 0.2 {
        return None;
    }
    let lines = [left, right];
    let foot = |l: &LineHalf| {
        let (nx, ny) = l.normal();
        (nx as f64 * l.rho as f64, ny as f64 * l.rho as f64)
    };
    let (fl, fr) = (foot(left), foot(right));
    let o = (0.5 * (fl.0 + fr.0), 0.5 * (fl.1 + fr.1));
    // Each straight line as n = a + b·s in that frame.
    let mut model = [[0f64; 3]; 2]; // per edge: a, b, c
    for (k, l) in lines.iter().enumerate() {
        let (nx, ny) = l.normal();
        let nrm = (nx as f64, ny as f64);
        let m_dot = m.0 * nrm.0 + m.1 * nrm.1;
        if m_dot.abs() < 0.3 {
            return None;
        }
        let a = (l.rho as f64 - (o.0 * nrm.0 + o.1 * nrm.1)) / m_dot;
        let dir = (nrm.1, -nrm.0); // along the line
        let (du, dm) = (dir.0 * u.0 + dir.1 * u.1, dir.0 * m.0 + dir.1 * m.1);
        if du.abs() < 1e-6 {
            return None;
        }
        model[k] = [a, dm / du, 0.0];
    }
    let cos_tol = (NORMAL_TOL_DEG as f64).to_radians().cos();
    // Rising (gradient along +m) on the left when the pipe is brighter.
    let rising = [sign > 0.0, sign <= 0.0];
    // The edge points in a corridor around the two lines, once, in the axis
    // frame, by edge (the sense of the gradient across the axis): s, n, the
    // unit gradient along m and along u, the centred row.
    corridor.clear();
    // A first, conservative test in f32 (half a pixel of slack) spares most
    // points the exact one.
    let (uf, mf) = ((u.0 as f32, u.1 as f32), (m.0 as f32, m.1 as f32));
    let (of, lines_f) = ((o.0 as f32, o.1 as f32), model.map(|[a, b, _]| (a as f32, b as f32)));
    let pts = &corridor.points;
    corridor.near.clear();
    corridor.near.extend(pts.x.iter().zip(&pts.y).map(|(&x, &y)| {
        let (x, y) = (x - of.0, y - of.1);
        let (sf, nf) = (x * uf.0 + y * uf.1, x * mf.0 + y * mf.1);
        let reach = (CORRIDOR_PX + 0.5) as f32 + 0.5 * CORRIDOR_BEND as f32 * sf * sf;
        ((nf - (lines_f[0].0 + lines_f[0].1 * sf)).abs() <= reach)
            | ((nf - (lines_f[1].0 + lines_f[1].1 * sf)).abs() <= reach)
    }));
    // A candidate's bend (no `band`) is judged on every CURVE_STRIDE-th
    // point of each edge.
    let stride = if band.is_none() { CURVE_STRIDE } else { 1 };
    let mut seen = [0usize; 2];
    for (i, _) in corridor.near.iter().enumerate().filter(|(_, &near)| near) {
        let (x, y) = (pts.x[i] as f64 - o.0, pts.y[i] as f64 - o.1);
        let s = x * u.0 + y * u.1;
        let n = x * m.0 + y * m.1;
        let reach = CORRIDOR_PX + 0.5 * CORRIDOR_BEND * s * s;
        // The sense of its gradient across the axis says which edge a
        // point can belong to.
        let (gx, gy) = (pts.gx[i] as f64, pts.gy[i] as f64);
        let g_m = gx * m.0 + gy * m.1;
        let k = usize::from((g_m > 0.0) != rising[0]);
        let [a, b, _] = model[k];
        if (n - (a + b * s)).abs() <= reach {
            if seen[k].is_multiple_of(stride) {
                corridor.edges[k].push(s, n, g_m, gx * u.0 + gy * u.1, y + o.1);
            }
            seen[k] += 1;
        }
    }
    for e in &mut corridor.edges {
        e.pad();
    }
    let mut span = [[f64::MAX, f64::MIN]; 2];
    let mut grown = span;
    let mut grown_c = 0.0;
    let mut last_count = [0usize; 2];
    let mut round = 0;
    let last_round = GROW_ROUNDS + if band.is_some() { TIGHT_TOL.len() } else { 0 };
    let band = band.unwrap_or(f64::MAX);
    while round < last_round {
        // The tightening rounds measure the tangent from the points within
        // `band` rows of the middle row only: a parabola through a straight
        // leg and the elbow beyond it (a corner) would bend the tangent
        // towards the elbow before the elbow reaches the middle row.
        let local = round >= GROW_ROUNDS;
        let tol = if round < GROW_ROUNDS {
            GROW_TOL
        } else {
            TIGHT_TOL[round - GROW_ROUNDS]
        };
        // Sums per edge for the normal equations of n = a_k + b_k s + c s²
        // (s scaled by S_SCALE): count, Σs, Σs², Σs³, Σs⁴, Σn, Σns, Σns².
        let mut sums = [[0f64; 8]; 2];
        let mut count = [0usize; 2];
        for k in 0..2 {
            let (e, n, sp) =
                corridor.edges[k].round(model[k], rising[k], tol, cos_tol, if local { band } else { f64::MAX });
            sums[k] = e;
            count[k] = n;
            span[k] = sp;
        }
        if count.iter().any(|&c| c < MIN_POINTS) {
            return None;
        }
        // Parameters [a0, a1, b0, b1, c].
        let [l, r] = sums;
        let ata = [
            [l[0], 0.0, l[1], 0.0, l[2]],
            [0.0, r[0], 0.0, r[1], r[2]],
            [l[1], 0.0, l[2], 0.0, l[3]],
            [0.0, r[1], 0.0, r[2], r[3]],
            [l[2], r[2], l[3], r[3], l[4] + r[4]],
        ];
        let atb = [l[5], r[5], l[6], r[6], l[7] + r[7]];
        let th = solve(ata, atb)?;
        let c = th[4] / (S_SCALE * S_SCALE);
        model = [[th[0], th[2] / S_SCALE, c], [th[1], th[3] / S_SCALE, c]];
        // Grown as far as it goes: on to the tightening rounds.
        round = if round < GROW_ROUNDS && count == last_count {
            GROW_ROUNDS
        } else {
            round + 1
        };
        last_count = count;
        // The grown fit: the last growing round's (the tightening rounds
        // that may follow are not judged for their bend).
        if round == GROW_ROUNDS {
            grown = span;
            grown_c = model[0][2];
        }
        // A candidate's band that shows no bend after the first rounds is
        // taken as straight (most are).
        if last_round == GROW_ROUNDS && round == EARLY_ROUND {
            let half = 0.25 * ((span[0][1] - span[0][0]) + (span[1][1] - span[1][0]));
            if model[0][2].abs() * half * half < EARLY_BEND_PX {
                return None;
            }
        }
    }
    if (2.0 * grown_c).abs() > MAX_CURVATURE {
        return None;
    }
    // A bend too slight to tell from the straight lines: they stand.
    let half = 0.25 * ((grown[0][1] - grown[0][0]) + (grown[1][1] - grown[1][0]));
    let bend_px = grown_c.abs() * half * half;
    if bend_px < MIN_BEND_PX {
        return None;
    }
    Some(Rounds {
        o,
        u,
        m,
        model,
        span,
        bend_px,
    })
}

/// The edge points of a pair's corridor, per edge, by column (see
/// [`fit_bend`]'s rounds), padded to a whole number of [`LANES`] with
/// points no round takes; scratch space reused between frames.
#[derive(Clone, Debug, Default)]
pub(super) struct Corridor {
    /// The plane's edge points, loaded once per pass and frame.
    points: PointColumns,
    edges: [Columns; 2],
    /// Per edge point, whether the first test keeps it.
    near: Vec<bool>,
}

impl Corridor {
    /// Loads a plane's edge points (plane coordinates; `(cx, cy)` the
    /// plane's centre) for the fits that follow.
    pub(super) fn load(&mut self, points: &[EdgePoint], (cx, cy): (f32, f32)) {
        let p = &mut self.points;
        for v in [&mut p.x, &mut p.y, &mut p.gx, &mut p.gy] {
            v.clear();
            v.resize(points.len(), 0.0);
        }
        let cols = p.x.iter_mut().zip(&mut p.y).zip(&mut p.gx).zip(&mut p.gy);
        for ((((x, y), gx), gy), e) in cols.zip(points) {
            let inv = 1.0 / (e.gx * e.gx + e.gy * e.gy).sqrt().max(1e-9);
            (*x, *y, *gx, *gy) = (e.x - cx, e.y - cy, e.gx * inv, e.gy * inv);
        }
    }

    fn clear(&mut self) {
        for e in &mut self.edges {
            e.clear();
        }
    }
}

/// Edge points by column: centred position and unit gradient.
#[derive(Clone, Debug, Default)]
struct PointColumns {
    x: Vec<f32>,
    y: Vec<f32>,
    gx: Vec<f32>,
    gy: Vec<f32>,
}

/// Lanes of a round's sums (one AVX-512 register of f64).
const LANES: usize = 8;

/// One edge's corridor points: distance `s` up the axis and `n` across it,
/// the unit gradient's components along `m` and `u`, and the centred row.
#[derive(Clone, Debug, Default)]
struct Columns {
    s: Vec<f64>,
    n: Vec<f64>,
    g_m: Vec<f64>,
    g_u: Vec<f64>,
    y: Vec<f64>,
}

impl Columns {
    fn clear(&mut self) {
        for v in [&mut self.s, &mut self.n, &mut self.g_m, &mut self.g_u, &mut self.y] {
            v.clear();
        }
    }

    fn push(&mut self, s: f64, n: f64, g_m: f64, g_u: f64, y: f64) {
        self.s.push(s);
        self.n.push(n);
        self.g_m.push(g_m);
        self.g_u.push(g_u);
        self.y.push(y);
    }

    /// Pads the columns to a whole number of [`LANES`] with points far
    /// across the axis, which no round takes.
    fn pad(&mut self) {
        while !self.s.len().is_multiple_of(LANES) {
            self.s.push(0.0);
            self.n.push(1e9);
            self.g_m.push(0.0);
            self.g_u.push(0.0);
            self.y.push(0.0);
        }
    }

    /// One round on this edge: the sums of the normal equations (count,
    /// Σs, Σs², Σs³, Σs⁴, Σn, Σns, Σns², s scaled by [`S_SCALE`]) over the
    /// points within `tol` of the parabola `model` whose gradient lies within
    /// the angle of `cos_tol` of its normal in the edge's sense (`rising`:
    /// towards +n) and whose row is within `band` of the middle row; their
    /// count and their range of `s`. Branch-free over [`LANES`] lanes.
    fn round(
        &self,
        [a, b, c]: [f64; 3],
        rising: bool,
        tol: f64,
        cos_tol: f64,
        band: f64,
    ) -> ([f64; 8], usize, [f64; 2]) {
        let sense = if rising { 1.0 } else { -1.0 };
        let cos2 = cos_tol * cos_tol;
        let mut acc = [[0f64; LANES]; 8];
        let mut lo = [f64::MAX; LANES];
        let mut hi = [f64::MIN; LANES];
        let mut w = [0f64; LANES];
        for (k, s) in self.s.chunks_exact(LANES).enumerate() {
            let at = k * LANES..(k + 1) * LANES;
            let (n, g_m, g_u, y) = (
                &self.n[at.clone()],
                &self.g_m[at.clone()],
                &self.g_u[at.clone()],
                &self.y[at],
            );
            for j in 0..LANES {
                let r = n[j] - (a + b * s[j] + c * s[j] * s[j]);
                // The gradient within the tolerance of the curve's normal
                // towards +n at s, m − f'(s)·u (unnormalised: compared squared).
                let slope = b + 2.0 * c * s[j];
                let along = sense * (g_m[j] - slope * g_u[j]);
                let ok = (r.abs() <= tol)
                    & (along > 0.0)
                    & (along * along >= cos2 * (1.0 + slope * slope))
                    & (y[j].abs() <= band);
                w[j] = if ok { 1.0 } else { 0.0 };
            }
            for j in 0..LANES {
                let ss = s[j] * (1.0 / S_SCALE);
                let s2 = ss * ss;
                let wn = w[j] * n[j];
                acc[0][j] += w[j];
                acc[1][j] += w[j] * ss;
                acc[2][j] += w[j] * s2;
                acc[3][j] += w[j] * s2 * ss;
                acc[4][j] += w[j] * s2 * s2;
                acc[5][j] += wn;
                acc[6][j] += wn * ss;
                acc[7][j] += wn * s2;
                // Out-of-band points give ±MAX, which leave the range as it is.
                lo[j] = lo[j].min(s[j] + (1.0 - w[j]) * f64::MAX);
                hi[j] = hi[j].max(s[j] - (1.0 - w[j]) * f64::MAX);
            }
        }
        let sums = acc.map(|lanes| lanes.iter().sum::<f64>());
        let span = [
            lo.iter().copied().fold(f64::MAX, f64::min),
            hi.iter().copied().fold(f64::MIN, f64::max),
        ];
        (sums, sums[0] as usize, span)
    }
}

/// Solves `a·x = b` by Gaussian elimination with partial pivoting; `None`
/// when a pivot is below 1e-9 of the largest entry (singular).
fn solve<const N: usize>(mut a: [[f64; N]; N], mut b: [f64; N]) -> Option<[f64; N]> {
    let scale = a.iter().flatten().fold(0f64, |s, v| s.max(v.abs()));
    if scale == 0.0 {
        return None;
    }
    for col in 0..N {
        let piv = (col..N).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs()))?;
        if a[piv][col].abs() < 1e-9 * scale {
            return None;
        }
        a.swap(col, piv);
        b.swap(col, piv);
        let (top, rest) = a.split_at_mut(col + 1);
        let pivot_row = &top[col];
        for (k, row) in rest.iter_mut().enumerate() {
            let f = row[col] / pivot_row[col];
            for (x, p) in row[col..].iter_mut().zip(&pivot_row[col..]) {
                *x -= f * p;
            }
            b[col + 1 + k] -= f * b[col];
        }
    }
    let mut x = [0f64; N];
    for row in (0..N).rev() {
        let mut v = b[row];
        for j in row + 1..N {
            v -= a[row][j] * x[j];
        }
        x[row] = v / a[row][row];
    }
    Some(x)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Plane size of the tests (half resolution of 640×480) and its centre.
    const C: (f32, f32) = (159.5, 119.5);

    /// Rows either side of the middle row of the last rounds (the detector's
    /// `refine_band` of 0.21 at 240 rows).
    const BAND: f64 = 50.4;

    /// An edge's middle-row point (centred) and tangent angle, degrees.
    type EdgeTruth = ((f64, f64), f64);

    /// The edge point at centred (x, y) with gradient 40·`g` (`g` a unit
    /// direction), in plane coordinates.
    fn edge_point(x: f64, y: f64, g: (f64, f64)) -> EdgePoint {
        EdgePoint {
            x: (x + C.0 as f64) as f32,
            y: (y + C.1 as f64) as f32,
            gx: (40.0 * g.0) as f32,
            gy: (40.0 * g.1) as f32,
        }
    }

    /// Edge points of a band on the quadratic centreline
    /// `anchor + s·t + (k s²/2)·n` (t up at `angle_deg`, n to its right),
    /// `width` across, over `s` in `range` every 0.5 px; bright on a dark bed
    /// (left edge rising). Returns the points (plane coordinates) and each
    /// edge's true middle-row point and tangent angle.
    fn band(angle_deg: f64, offset: f64, k: f64, width: f64, range: (f64, f64)) -> (Vec<EdgePoint>, [EdgeTruth; 2]) {
        let a = angle_deg.to_radians();
        let (t, n) = ((a.sin(), -a.cos()), (a.cos(), a.sin()));
        let edge = |s: f64, side: f64| {
            let l = k * s * s / 2.0 + side * width / 2.0;
            (offset + s * t.0 + l * n.0, s * t.1 + l * n.1)
        };
        let tangent = |s: f64| (t.0 + k * s * n.0, t.1 + k * s * n.1);
        let mut pts = Vec::new();
        let mut s = range.0;
        while s <= range.1 {
            for side in [-1.0, 1.0] {
                let (x, y) = edge(s, side);
                let d = tangent(s);
                // Along the normal to the right of the tangent, (−d.y, d.x),
                // on the left edge (rising), against it on the right.
                pts.push(edge_point(x, y, (d.1 * side, -d.0 * side)));
            }
            s += 0.5;
        }
        let truth = [-1.0, 1.0].map(|side| {
            // Middle-row crossing by bisection on s.
            let (mut lo, mut hi) = (-200.0, 200.0);
            for _ in 0..80 {
                let mid = 0.5 * (lo + hi);
                if (edge(mid, side).1 > 0.0) == (edge(lo, side).1 > 0.0) {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            let d = tangent(lo);
            (edge(lo, side), d.0.atan2(-d.1).to_degrees())
        });
        (pts, truth)
    }

    /// A corridor loaded with `pts`.
    fn loaded(pts: &[EdgePoint]) -> Corridor {
        let mut c = Corridor::default();
        c.load(pts, C);
        c
    }

    /// Each edge's points fitted as one straight line (what the accumulator
    /// and the straight refit give): left edge first.
    fn straight_lines(pts: &[EdgePoint]) -> [LineHalf; 2] {
        [0usize, 1].map(|k| {
            let side: Vec<(f32, f32)> = pts.iter().skip(k).step_by(2).map(|p| (p.x - C.0, p.y - C.1)).collect();
            let like = LineHalf { angle: 0.0, rho: 0.0 };
            super::super::fit_line(&side, &like).unwrap()
        })
    }

    fn crossing_x(l: &LineHalf) -> f64 {
        l.rho as f64 / (l.angle as f64).to_radians().cos()
    }

    /// Each line's angle within `angle_tol` degrees and middle-row crossing
    /// within `x_tol` px of its edge's truth.
    fn assert_measures(lines: &[LineHalf; 2], truth: &[EdgeTruth; 2], angle_tol: f64, x_tol: f64) {
        for (l, &((x, _), angle)) in lines.iter().zip(truth) {
            assert!((l.angle as f64 - angle).abs() < angle_tol, "{l:?} vs {angle}");
            assert!((crossing_x(l) - x).abs() < x_tol, "{l:?} vs x {x}");
        }
    }

    #[test]
    fn a_bending_band_is_measured_by_its_tangents_at_the_middle_row() {
        let (pts, truth) = band(20.0, 30.0, 0.0015, 30.0, (-150.0, 50.0));
        let lines = straight_lines(&pts);
        // The straight fits are off by more than the hit tolerance's half...
        for (l, (_, angle)) in lines.iter().zip(truth) {
            assert!((l.angle as f64 - angle).abs() > 1.5, "{l:?} vs {angle}");
        }
        // ... the parabolas are not.
        let out = fit_bend(&mut loaded(&pts), &lines[0], &lines[1], 1.0, BAND).expect("a fit");
        assert_measures(&out, &truth, 0.2, 0.3);
    }

    #[test]
    fn a_candidates_curve_follows_both_edges_and_a_straight_band_has_none() {
        // The generator's strongest bend at half resolution, k = 0.0016/px,
        // over the whole frame height.
        let k = 0.0016;
        let (pts, _) = band(20.0, 30.0, k, 30.0, (-120.0, 120.0));
        let lines = straight_lines(&pts);
        let ([l, r], c, o) = fit_curve(&mut loaded(&pts), &lines[0], &lines[1], 1.0).expect("a bent band");
        assert!((c as f64 - k / 2.0).abs() < 0.05 * k / 2.0, "bend {c} vs {}", k / 2.0);
        // Every edge point lies on its tangent line plus c·s² (s up the axis
        // from `o`, across it along the lines' mean normal).
        let mean = super::super::mean_angle(l.angle, r.angle).to_radians();
        let (u, m) = ((mean.sin(), -mean.cos()), (mean.cos(), mean.sin()));
        let worst = pts
            .iter()
            .map(|p| {
                let (x, y) = (p.x - C.0, p.y - C.1);
                let s = (x - o.0) * u.0 + (y - o.1) * u.1;
                let line = if p.gx * m.0 + p.gy * m.1 > 0.0 { &l } else { &r };
                let (nx, ny) = line.normal();
                // Distance across the axis from the tangent line, less the bend.
                let d = (x * nx + y * ny - line.rho) / (nx * m.0 + ny * m.1);
                (d - c * s * s).abs()
            })
            .fold(0f32, f32::max);
        assert!(worst < 0.6, "an edge point {worst} px off its curve");
        let (pts, _) = band(-35.0, -50.0, 0.0, 24.0, (-120.0, 120.0));
        let lines = straight_lines(&pts);
        assert!(fit_curve(&mut loaded(&pts), &lines[0], &lines[1], 1.0).is_none());
    }

    #[test]
    fn a_straight_band_leaves_its_straight_lines_standing() {
        let (pts, _) = band(-35.0, -50.0, 0.0, 24.0, (-120.0, 120.0));
        let lines = straight_lines(&pts);
        assert!(fit_bend(&mut loaded(&pts), &lines[0], &lines[1], 1.0, BAND).is_none());
        // A bend that just counts over that length (k·120²/2 ≥ 1 px) is fitted.
        let (pts, truth) = band(-35.0, -50.0, 0.0002, 24.0, (-120.0, 120.0));
        let lines = straight_lines(&pts);
        let out = fit_bend(&mut loaded(&pts), &lines[0], &lines[1], 1.0, BAND).expect("a fit");
        assert_measures(&out, &truth, 0.05, 0.1);
    }

    #[test]
    fn a_corner_beyond_the_band_does_not_turn_the_tangent() {
        // A straight vertical leg up to 55 rows above the middle row (just
        // beyond the band), then an elbow of 200 px radius turning right (a
        // pool corner seen from above): the tangent at the middle row is the
        // leg's.
        let (r, w) = (200.0f64, 24.0);
        let mut pts = Vec::new();
        for i in 0..=238 {
            let y = 119.0 - i as f64; // from the bottom row to the top row
            for side in [-1.0, 1.0] {
                let (x0, y0) = if y >= -55.0 {
                    (side * w / 2.0, y)
                } else {
                    // On the elbow: the centre of its arc is r to the right of
                    // the leg's end; the angle turned so far is φ.
                    let phi = ((-55.0 - y) / (r - side * w / 2.0)).min(1.2);
                    let rr = r - side * w / 2.0;
                    (r - rr * phi.cos(), -55.0 - rr * phi.sin())
                };
                // The left edge rises (gradient to the right of up).
                pts.push(edge_point(x0, y0, (-side, 0.0)));
            }
        }
        // The detector's straight lines are fitted near the middle row.
        let near: Vec<EdgePoint> = pts
            .iter()
            .copied()
            .filter(|p| (p.y - C.1).abs() as f64 <= BAND)
            .collect();
        let lines = straight_lines(&near);
        let out = fit_bend(&mut loaded(&pts), &lines[0], &lines[1], 1.0, BAND);
        // Either the straight lines stand (None) or the tangent is the leg's.
        let measured = out.unwrap_or(lines);
        for (l, x) in measured.iter().zip([-w / 2.0, w / 2.0]) {
            assert!(l.angle.abs() < 0.1, "{l:?}");
            assert!((crossing_x(l) - x).abs() < 0.2, "{l:?} vs x {x}");
        }
        // What this guards: the same fit on the whole edges, elbow included,
        // turns the tangent towards the elbow.
        let whole = fit_bend(&mut loaded(&pts), &lines[0], &lines[1], 1.0, f64::MAX).expect("a fit");
        assert!(whole.iter().all(|l| l.angle > 0.5), "{whole:?}");
    }

    #[test]
    fn edges_that_stop_short_of_the_middle_row_give_none() {
        // Only above the middle row (s > 0 is up).
        let (pts, _) = band(10.0, 0.0, 0.001, 30.0, (30.0, 140.0));
        let lines = straight_lines(&pts);
        assert!(fit_bend(&mut loaded(&pts), &lines[0], &lines[1], 1.0, BAND).is_none());
    }

    #[test]
    fn edges_of_the_other_sense_are_not_gathered() {
        // The same band called darker than its bed: no point agrees.
        let (pts, _) = band(10.0, 0.0, 0.001, 30.0, (-120.0, 120.0));
        let lines = straight_lines(&pts);
        assert!(fit_bend(&mut loaded(&pts), &lines[0], &lines[1], -1.0, BAND).is_none());
    }

    #[test]
    fn a_nearly_horizontal_pair_gives_none() {
        let (pts, _) = band(85.0, 0.0, 0.0, 30.0, (-150.0, 150.0));
        let lines = straight_lines(&pts);
        assert!(fit_bend(&mut loaded(&pts), &lines[0], &lines[1], 1.0, BAND).is_none());
    }

    #[test]
    fn solve_finds_the_solution_and_refuses_a_singular_system() {
        let a = [[2.0, 1.0, 0.0], [1.0, 3.0, 1.0], [0.0, 1.0, 4.0]];
        let x = [1.0, -2.0, 0.5];
        let b = [0, 1, 2].map(|i| (0..3).map(|j| a[i][j] * x[j]).sum::<f64>());
        let got = solve(a, b).unwrap();
        for (g, e) in got.iter().zip(x) {
            assert!((g - e).abs() < 1e-12, "{got:?}");
        }
        assert!(solve([[1.0, 2.0], [2.0, 4.0]], [1.0, 2.0]).is_none());
    }
}
