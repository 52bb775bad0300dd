//! Pipe rendering: the band geometry shared with the truth, the pipe's
//! cylinder shading, cast shadow, burial and marine growth, plus the
//! line-like distractors (ropes, thin pipes), shadow edges and occluders.

use super::math::{fast_exp, sin_turns, smoothstep};
use super::scene::{Burial, LineFeature, Occluder, OccluderKind, PipeSpec, ShadowEdge};
use super::water::LinearRgb;

/// The geometry of a band along a quadratic centreline (see [`PipeSpec`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub(crate) struct Band {
    pub x0: f64,
    pub y0: f64,
    pub tx: f64,
    pub ty: f64,
    pub nx: f64,
    pub ny: f64,
    pub k: f64,
    pub w0: f64,
    pub taper: f64,
}

impl Band {
    pub fn new(anchor: [f64; 2], angle_deg: f64, width: f64, taper: f64, curvature: f64) -> Band {
        let (tx, ty) = pipetrack_common::geometry::axis_direction(angle_deg);
        Band {
            x0: anchor[0],
            y0: anchor[1],
            tx,
            ty,
            nx: -ty,
            ny: tx,
            k: curvature,
            w0: width.max(0.0),
            taper,
        }
    }

    pub fn of_pipe(p: &PipeSpec) -> Band {
        Band::new(p.anchor, p.angle_deg, p.width_px, p.taper, p.curvature)
    }

    /// Half the width across the axis at `s`.
    pub fn half_width(&self, s: f64) -> f64 {
        0.5 * self.w0 * (1.0 - self.taper * s).max(0.05)
    }

    /// Lateral position of the centreline at `s`.
    pub fn centre_l(&self, s: f64) -> f64 {
        0.5 * self.k * s * s
    }

    /// Lateral position of an edge (`side` ±1) at `s`.
    pub fn edge_l(&self, s: f64, side: f64) -> f64 {
        let m = self.k * s;
        self.centre_l(s) + side * self.half_width(s) * (1.0 + m * m).sqrt()
    }

    /// Image point at axis parameter `s`, lateral `l`.
    pub fn point(&self, s: f64, l: f64) -> [f64; 2] {
        [self.x0 + s * self.tx + l * self.nx, self.y0 + s * self.ty + l * self.ny]
    }

    /// (s, l) of an image point.
    pub fn local(&self, x: f64, y: f64) -> (f64, f64) {
        let (dx, dy) = (x - self.x0, y - self.y0);
        (dx * self.tx + dy * self.ty, dx * self.nx + dy * self.ny)
    }
}

/// For each row, a column range `[x0, x1)` holding every pixel within
/// `reach(s)` px of the centreline point at `s` (conservative: the union of
/// boxes around 4-px centreline segments, each grown by its larger reach plus
/// 8 px). Rows the band does not come near get an empty range.
pub(crate) fn row_spans(band: &Band, reach: impl Fn(f64) -> f64, w: usize, h: usize, spans: &mut Vec<(usize, usize)>) {
    spans.clear();
    spans.resize(h, (w, 0));
    let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
    let (sa, _) = band.local(cx, cy);
    let span = 1.5 * (w + h) as f64;
    let step = 4.0;
    let n = (2.0 * span / step).ceil() as usize;
    let mut prev: Option<([f64; 2], f64)> = None;
    for k in 0..=n {
        let s = sa - span + k as f64 * step;
        let p = band.point(s, band.centre_l(s));
        let r = reach(s);
        if let Some((q, rq)) = prev {
            let rr = r.max(rq) + 2.0 * step;
            let y0 = (p[1].min(q[1]) - rr).floor().max(0.0);
            let y1 = (p[1].max(q[1]) + rr).ceil().min(h as f64 - 1.0);
            let x0 = (p[0].min(q[0]) - rr).floor().max(0.0);
            let x1 = (p[0].max(q[0]) + rr).ceil() + 1.0;
            if y0 <= y1 && x0 < w as f64 && x1 > 0.0 {
                let (x0, x1) = (x0 as usize, (x1 as usize).min(w));
                for sp in &mut spans[y0 as usize..=y1 as usize] {
                    sp.0 = sp.0.min(x0);
                    sp.1 = sp.1.max(x1);
                }
            }
        }
        prev = Some((p, r));
    }
}

/// f32 copy of a band for per-pixel loops, with the row start values.
#[derive(Clone, Copy)]
struct BandF {
    tx: f32,
    nx: f32,
    k: f32,
    hw0: f32,
    taper: f32,
}

impl BandF {
    fn new(b: &Band) -> Self {
        BandF {
            tx: b.tx as f32,
            nx: b.nx as f32,
            k: b.k as f32,
            hw0: 0.5 * b.w0 as f32,
            taper: b.taper as f32,
        }
    }
}

/// (s, l) at column 0 of row `y`, in f64 then rounded to f32 (keeps
/// precision for large frames).
fn row_start(b: &Band, y: usize) -> (f32, f32) {
    let (s, l) = b.local(0.0, y as f64);
    (s as f32, l as f32)
}

/// Per-pixel band quantities.
struct Px {
    /// Axis parameter.
    s: f32,
    /// Lateral offset from the centreline (in the (s, l) frame).
    e: f32,
    /// √(1 + (k s)²).
    sec: f32,
    /// Half width across the axis.
    hw: f32,
    /// Perpendicular distance outside the nearest edge, px (≤ 0 inside).
    dist: f32,
}

#[inline(always)]
fn band_px(b: &BandF, s0: f32, l0: f32, x: f32) -> Px {
    let s = s0 + x * b.tx;
    let l = l0 + x * b.nx;
    let m = b.k * s;
    let sec = (1.0 + m * m).sqrt();
    let hw = b.hw0 * (1.0 - b.taper * s).max(0.05);
    let e = l - 0.5 * b.k * s * s;
    let dist = e.abs() / sec - hw;
    Px { s, e, sec, hw, dist }
}

/// Burial weight in [0, 1] at axis parameter `s` and lateral offset `e`
/// (1 = the floor shows instead of the pipe): the largest over the
/// stretches of `smoothstep(from − ramp, from, s') · (1 − smoothstep(to,
/// to + ramp, s'))` with `s' = s + 0.25·ramp·sin 2π(e/53 + from/100) +
/// 3·sin 2π(e/11 + from/37)` (px): a gentle bend plus a little roughness
/// that keep the sand's boundary from being a straight cut.
#[inline(always)]
pub(crate) fn burial_weight(stretches: &[Burial], s: f32, e: f32) -> f32 {
    let mut b = 0.0f32;
    for st in stretches {
        let ramp = st.ramp_px.max(0.5);
        let ss = s
            + 0.25 * ramp * sin_turns(e * (1.0 / 53.0) + st.from_px * 0.01)
            + 3.0 * sin_turns(e * (1.0 / 11.0) + st.from_px * (1.0 / 37.0));
        let v = smoothstep(st.from_px - ramp, st.from_px, ss) * (1.0 - smoothstep(st.to_px, st.to_px + ramp, ss));
        b = b.max(v);
    }
    b
}

/// Draws the pipe (cast shadow on the floor first, then the shaded band
/// composited with its anti-aliased coverage × (1 − burial)) and writes
/// `mask` = 1 where the pixel centre lies inside the band (`dist ≤ 0`) and
/// the burial weight is below 0.5 (other pixels untouched). `growth` is a
/// noise plane in [−1, 1] (used only when the pipe has growth): growth
/// covers the pipe with weight `0.85·smoothstep(th − 0.06, th + 0.06, g)`,
/// `th = 0.75·(0.5 − coverage)`.
/// Returns the number of pixel centres inside the band, buried or not.
pub(crate) fn render_pipe(
    p: &PipeSpec,
    img: &mut LinearRgb,
    mask: &mut [u8],
    growth: &[f32],
    spans: &mut Vec<(usize, usize)>,
) -> usize {
    let (w, h) = (img.width, img.height);
    let band = Band::of_pipe(p);
    let sh_reach = p.shadow.as_ref().map_or(0.0, |s| 2.0 * s.width_frac.max(0.0) as f64);
    row_spans(
        &band,
        |s| {
            let m = band.k * s;
            band.half_width(s) * ((1.0 + m * m).sqrt() + sh_reach) + 3.0
        },
        w,
        h,
        spans,
    );
    let bf = BandF::new(&band);
    let lu = p.light_side.clamp(-0.95, 0.95);
    let lz = (1.0 - lu * lu).sqrt();
    let uh = lu / (lu * lu + (lz + 1.0) * (lz + 1.0)).sqrt();
    let amb = p.ambient.clamp(0.0, 1.0);
    let (sh_side, sh_frac, sh_str) = match &p.shadow {
        Some(s) => (s.side.signum(), s.width_frac.max(0.01), s.strength.clamp(0.0, 1.0)),
        None => (1.0, 1.0, 0.0),
    };
    let (gcol, gth, gon) = match &p.growth {
        Some(g) => (g.colour, (0.5 - g.coverage.clamp(0.0, 1.0)) * 0.75, 1.0f32),
        None => ([0.0; 3], 0.0, 0.0),
    };
    let col = p.colour;
    let mut count = 0usize;
    for (y, &(xa, xb)) in spans.iter().enumerate().take(h) {
        let (s0, l0) = row_start(&band, y);
        let rs = y * w..(y + 1) * w;
        let [pr, pg, pb] = &mut img.planes;
        let (pr, pg, pb) = (&mut pr[rs.clone()], &mut pg[rs.clone()], &mut pb[rs.clone()]);
        let mrow = &mut mask[rs.clone()];
        let grow = if gon > 0.0 { &growth[rs.clone()] } else { &[][..] };
        for x in xa..xb {
            let q = band_px(&bf, s0, l0, x as i32 as f32);
            if q.dist > 2.0 * q.hw * sh_frac + 2.0 {
                continue; // beyond the band and its shadow
            }
            let bur = burial_weight(&p.burial, q.s, q.e);
            let mut fr = pr[x];
            let mut fg = pg[x];
            let mut fb = pb[x];
            if sh_str > 0.0 && sh_side * q.e > 0.0 {
                let ds = sh_side * q.e / q.sec - q.hw;
                let sw = 2.0 * q.hw * sh_frac;
                let f = 1.0 - sh_str * (1.0 - smoothstep(0.15 * sw, sw, ds)) * (1.0 - bur);
                fr *= f;
                fg *= f;
                fb *= f;
            }
            let cov = (0.5 - q.dist).clamp(0.0, 1.0);
            let a = cov * (1.0 - bur);
            if a > 0.0 {
                let u = (q.e / (q.hw * q.sec)).clamp(-1.0, 1.0);
                let nz = (1.0 - u * u).max(0.0).sqrt();
                let lam = (u * lu + nz * lz).max(0.0);
                let shade = amb + (1.0 - amb) * lam;
                let d = (u - uh) * 7.0;
                let spec = p.specular * fast_exp(-d * d);
                let (mut ar, mut ag, mut ab) = (col[0], col[1], col[2]);
                let mut sp = spec;
                if gon > 0.0 {
                    let gv = grow[x];
                    let g = 0.85 * smoothstep(gth - 0.06, gth + 0.06, gv);
                    let t = 0.75 + 1.2 * (gv - gth).abs();
                    ar += (gcol[0] * t - ar) * g;
                    ag += (gcol[1] * t - ag) * g;
                    ab += (gcol[2] * t - ab) * g;
                    sp *= 1.0 - g;
                }
                fr += (ar * shade + sp - fr) * a;
                fg += (ag * shade + sp - fg) * a;
                fb += (ab * shade + sp - fb) * a;
            }
            pr[x] = fr;
            pg[x] = fg;
            pb[x] = fb;
            let inside = q.dist <= 0.0;
            count += inside as usize;
            if inside && bur < 0.5 {
                mrow[x] = 1;
            }
        }
    }
    count
}

/// Draws a rope or thin pipe: the band (no taper) with anti-aliased
/// coverage, optional cylinder shading, and the pattern
/// `smoothstep(−0.35, 0.35, sin 2π·(s + twist·1.5·e)/period)` mixing
/// `colour` (pattern ≈ 0) and `colour2` (≈ 1).
pub(crate) fn render_line(f: &LineFeature, img: &mut LinearRgb, spans: &mut Vec<(usize, usize)>) {
    let (w, h) = (img.width, img.height);
    let band = Band::new(f.anchor, f.angle_deg, f.width_px, 0.0, f.curvature);
    row_spans(
        &band,
        |s| {
            let m = band.k * s;
            band.half_width(s) * (1.0 + m * m).sqrt() + 3.0
        },
        w,
        h,
        spans,
    );
    let bf = BandF::new(&band);
    let inv_p = if f.period_px > 0.0 { 1.0 / f.period_px } else { 0.0 };
    let tw = if f.twist { 1.5 } else { 0.0 };
    for (y, &(xa, xb)) in spans.iter().enumerate().take(h) {
        let (s0, l0) = row_start(&band, y);
        let rs = y * w..(y + 1) * w;
        let [pr, pg, pb] = &mut img.planes;
        let (pr, pg, pb) = (&mut pr[rs.clone()], &mut pg[rs.clone()], &mut pb[rs]);
        for x in xa..xb {
            let q = band_px(&bf, s0, l0, x as i32 as f32);
            let cov = (0.5 - q.dist).clamp(0.0, 1.0);
            if cov <= 0.0 {
                continue;
            }
            let pat = if inv_p > 0.0 {
                smoothstep(-0.35, 0.35, sin_turns((q.s + tw * q.e) * inv_p))
            } else {
                0.0
            };
            let shade = if f.cylinder {
                let u = (q.e / (q.hw * q.sec).max(0.5)).clamp(-1.0, 1.0);
                0.45 + 0.55 * (1.0 - u * u).max(0.0).sqrt() + 0.15 * u
            } else {
                1.0
            };
            let c = [
                (f.colour[0] + (f.colour2[0] - f.colour[0]) * pat) * shade,
                (f.colour[1] + (f.colour2[1] - f.colour[1]) * pat) * shade,
                (f.colour[2] + (f.colour2[2] - f.colour[2]) * pat) * shade,
            ];
            pr[x] += (c[0] - pr[x]) * cov;
            pg[x] += (c[1] - pg[x]) * cov;
            pb[x] += (c[2] - pb[x]) * cov;
        }
    }
}

/// Darkens the half-plane beyond a shadow edge: factor
/// `1 − strength·smoothstep(−soft, soft, d)` with d the signed distance
/// `(x − cx)·cos a + (y − cy)·sin a − offset`.
pub(crate) fn render_shadow_edge(s: &ShadowEdge, img: &mut LinearRgb) {
    let (w, h) = (img.width, img.height);
    let (cx, cy) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
    let (sa, ca) = (s.angle_deg as f64).to_radians().sin_cos();
    let (sa, ca) = (sa as f32, ca as f32);
    let soft = s.softness_px.max(0.5);
    for p in &mut img.planes {
        for (y, row) in p.chunks_exact_mut(w).take(h).enumerate() {
            let base = (y as f32 - cy) * sa - s.offset_px;
            for (x, v) in row.iter_mut().enumerate() {
                let d = (x as i32 as f32 - cx) * ca + base;
                *v *= 1.0 - s.strength * smoothstep(-soft, soft, d);
            }
        }
    }
}

/// Coverage (anti-aliased, in [0, 1]) of an occluder at image point (x, y),
/// and a surface normal there (nx, ny, nz).
///
/// Shapes, in the occluder's frame (a along `angle_deg` in units of the
/// first semi-axis, b across in units of the second): a rock is
/// ρ = √(a² + b²) ≤ 1 + 0.12 cos(3θ + φ) + 0.07 cos(5θ + 2φ) (θ = atan2(b, a),
/// φ = `lumpiness_phase`); a fish is the ellipse ρ ≤ 1 plus a tail triangle
/// 0 ≤ −a − 0.85 ≤ 0.6, |b| ≤ 1.6·(−a − 0.85). Coverage is
/// `clamp(distance inside · (smaller semi-axis) + 0.5, 0, 1)`.
pub(crate) fn occluder_at(o: &Occluder, x: f64, y: f64) -> (f32, [f32; 3]) {
    let (ux, uy) = pipetrack_common::geometry::axis_direction(o.angle_deg);
    let (vx, vy) = (-uy, ux);
    let (rx, ry) = (o.radius_px[0].max(0.5), o.radius_px[1].max(0.5));
    let (dx, dy) = (x - o.centre[0], y - o.centre[1]);
    let a = (dx * ux + dy * uy) / rx;
    let b = (dx * vx + dy * vy) / ry;
    let rho = a.hypot(b);
    let rmin = rx.min(ry);
    let (cov, rim) = match o.kind {
        OccluderKind::Rock => {
            let th = b.atan2(a);
            let ph = o.lumpiness_phase;
            let lump = 1.0 + 0.12 * (3.0 * th + ph).cos() + 0.07 * (5.0 * th + 2.0 * ph).cos();
            (((lump - rho) * rmin + 0.5).clamp(0.0, 1.0), lump)
        }
        OccluderKind::Fish => {
            let body = ((1.0 - rho) * rmin + 0.5).clamp(0.0, 1.0);
            let at = -a - 0.85;
            let tail = ((1.6 * at - b.abs()) * ry + 0.5).clamp(0.0, 1.0)
                * ((0.6 - at) * rx + 0.5).clamp(0.0, 1.0)
                * (at * rx + 0.5).clamp(0.0, 1.0);
            (body.max(tail), 1.0)
        }
    };
    // Dome normal from the body coordinates.
    let q = (rho / rim).min(1.0);
    let (na, nb) = if rho > 0.0 {
        (a / rho * q, b / rho * q)
    } else {
        (0.0, 0.0)
    };
    let nxi = (na * ux + nb * vx) * 0.85;
    let nyi = (na * uy + nb * vy) * 0.85;
    let nz = (1.0 - nxi * nxi - nyi * nyi).max(0.0).sqrt();
    (cov as f32, [nxi as f32, nyi as f32, nz as f32])
}

/// Draws an occluder over everything and clears `mask` where its coverage
/// is at least 0.5.
pub(crate) fn render_occluder(o: &Occluder, img: &mut LinearRgb, mask: &mut [u8]) {
    let (w, h) = (img.width, img.height);
    let r = o.radius_px[0].max(o.radius_px[1]) * 1.5 + 2.0;
    let x0 = (o.centre[0] - r).floor().max(0.0) as usize;
    let y0 = (o.centre[1] - r).floor().max(0.0) as usize;
    let x1 = ((o.centre[0] + r).ceil() as i64).min(w as i64 - 1);
    let y1 = ((o.centre[1] + r).ceil() as i64).min(h as i64 - 1);
    if x1 < x0 as i64 || y1 < y0 as i64 {
        return;
    }
    let light = [-0.3f32, -0.4, 0.866];
    for y in y0..=y1 as usize {
        for x in x0..=x1 as usize {
            let (cov, n) = occluder_at(o, x as f64, y as f64);
            if cov <= 0.0 {
                continue;
            }
            let lam = (n[0] * light[0] + n[1] * light[1] + n[2] * light[2]).max(0.0);
            let mut shade = 0.25 + 0.9 * lam;
            if o.kind == OccluderKind::Fish {
                // Darker back along the fish's spine.
                shade *= 0.8 + 0.3 * (1.0 - n[2]).min(1.0);
            } else {
                // Speckled, pitted rock surface.
                let hv = super::rng::hash32((x as u32).wrapping_mul(0x632B_E5AB) ^ super::rng::hash32(y as u32));
                shade *= 0.8 + 0.4 * ((hv >> 8) as f32 / 16_777_216.0);
            }
            let i = y * w + x;
            for (p, c) in img.planes.iter_mut().zip(o.colour) {
                p[i] += (c * shade - p[i]) * cov;
            }
            if cov >= 0.5 {
                mask[i] = 0;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_edges_are_half_width_from_centre_when_straight() {
        let b = Band::new([100.0, 50.0], 30.0, 40.0, 0.0, 0.0);
        let c = b.point(10.0, b.centre_l(10.0));
        let e = b.point(10.0, b.edge_l(10.0, 1.0));
        assert!(((e[0] - c[0]).hypot(e[1] - c[1]) - 20.0).abs() < 1e-9);
        let (s, l) = b.local(e[0], e[1]);
        assert!((s - 10.0).abs() < 1e-9 && (l - 20.0).abs() < 1e-9);
    }

    #[test]
    fn burial_is_one_inside_and_zero_far_outside() {
        let st = [Burial {
            from_px: 0.0,
            to_px: 50.0,
            ramp_px: 10.0,
        }];
        assert_eq!(burial_weight(&st, 25.0, 0.0), 1.0);
        assert_eq!(burial_weight(&st, 100.0, 0.0), 0.0);
        assert_eq!(burial_weight(&st, -30.0, 3.0), 0.0);
    }

    #[test]
    fn fish_has_a_tail_and_rock_is_lumpy() {
        let mut o = Occluder {
            kind: OccluderKind::Fish,
            centre: [0.0, 0.0],
            radius_px: [20.0, 8.0],
            angle_deg: 90.0, // length along +x
            colour: [0.5; 3],
            lumpiness_phase: 0.0,
        };
        assert_eq!(occluder_at(&o, 0.0, 0.0).0, 1.0);
        assert_eq!(occluder_at(&o, -24.0, 0.0).0, 1.0); // tail
        assert_eq!(occluder_at(&o, 24.0, 0.0).0, 0.0); // nose side: nothing
        o.kind = OccluderKind::Rock;
        o.radius_px = [20.0, 20.0];
        // Lump at θ = 0 (cos 0 terms add up): 1.19 × 20 ≈ 23.8 px.
        assert!(occluder_at(&o, 23.0, 0.0).0 > 0.5);
    }
}
