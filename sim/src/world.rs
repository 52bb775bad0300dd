//! The simulated world: the floor (pool or seabed), the pipe lying on it and
//! the water above it.
//!
//! Coordinates are the world frame of [`crate::scenario`]: x, y on the floor
//! in metres, z down, headings from +x toward +y.

use pipetrack_capture::synth::{Caustics, Lighting, SensorSpec, Snow, WaterSpec};

use crate::scenario::{MurkyPatch, Scenario, WorldKind};

/// Largest angle one arc step of a rounded corner turns, radians (5°).
const ARC_STEP_RAD: f64 = 5.0 * std::f64::consts::PI / 180.0;

/// A pipe's centreline: a polyline on the floor with its arc lengths.
#[derive(Clone, Debug, PartialEq)]
pub struct PipePath {
    /// Vertices, world frame, metres (corners already rounded).
    pub points: Vec<[f64; 2]>,
    /// Arc length from the start to each vertex, metres (`cum[0]` = 0).
    pub cum: Vec<f64>,
}

/// The point of a pipe nearest to a query point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Nearest {
    /// The nearest point of the centreline, world frame.
    pub point: [f64; 2],
    /// Its arc length from the pipe's start, metres.
    pub s: f64,
    /// Distance from the query point, metres.
    pub distance: f64,
    /// Direction of the pipe there (toward its end), radians from +x toward +y.
    pub heading_rad: f64,
    /// Index of the segment it lies on.
    pub segment: usize,
}

impl PipePath {
    /// The centreline through `points` with every interior corner replaced by
    /// a circular arc of radius `bend_radius_m` tangent to both legs.
    ///
    /// Rules: at a corner that turns by θ (> 10⁻⁶ rad) the arc starts and ends
    /// `d = r·tan(θ/2)` from the corner along each leg; when `d` exceeds half
    /// of either leg it is cut to that half and the radius shrinks to
    /// `d / tan(θ/2)`. The arc is drawn as ⌈θ / 5°⌉ chords. A radius of 0 or a
    /// straight corner keeps the vertex. Consecutive duplicate points (closer
    /// than 1e-9 m) are dropped.
    pub fn new(points: &[[f64; 2]], bend_radius_m: f64) -> PipePath {
        let mut pts: Vec<[f64; 2]> = Vec::with_capacity(points.len());
        for &p in points {
            if pts.last().is_none_or(|q| (p[0] - q[0]).hypot(p[1] - q[1]) > 1e-9) {
                pts.push(p);
            }
        }
        let mut out: Vec<[f64; 2]> = Vec::new();
        if let Some(&first) = pts.first() {
            out.push(first);
        }
        for i in 1..pts.len().saturating_sub(1) {
            let (a, b, c) = (pts[i - 1], pts[i], pts[i + 1]);
            let (l1, l2) = ((b[0] - a[0]).hypot(b[1] - a[1]), (c[0] - b[0]).hypot(c[1] - b[1]));
            let u1 = [(b[0] - a[0]) / l1, (b[1] - a[1]) / l1];
            let u2 = [(c[0] - b[0]) / l2, (c[1] - b[1]) / l2];
            let cross = u1[0] * u2[1] - u1[1] * u2[0];
            let dot = u1[0] * u2[0] + u1[1] * u2[1];
            let theta = cross.atan2(dot).abs();
            if bend_radius_m <= 0.0 || theta < 1e-6 {
                out.push(b);
                continue;
            }
            let half = (theta / 2.0).tan();
            let d = (bend_radius_m * half).min(0.5 * l1).min(0.5 * l2);
            let r = d / half;
            let t1 = [b[0] - u1[0] * d, b[1] - u1[1] * d];
            // Normal of the first leg, toward the inside of the turn.
            let sgn = cross.signum();
            let n1 = [-u1[1] * sgn, u1[0] * sgn];
            let centre = [t1[0] + n1[0] * r, t1[1] + n1[1] * r];
            let steps = (theta / ARC_STEP_RAD).ceil().max(1.0) as usize;
            for k in 0..=steps {
                let phi = theta * k as f64 / steps as f64;
                let (s, co) = phi.sin_cos();
                out.push([
                    centre[0] - n1[0] * r * co + u1[0] * r * s,
                    centre[1] - n1[1] * r * co + u1[1] * r * s,
                ]);
            }
        }
        if pts.len() > 1 {
            out.push(pts[pts.len() - 1]);
        }
        // Rounding can leave points that coincide with the next (d = half a leg).
        let mut dedup: Vec<[f64; 2]> = Vec::with_capacity(out.len());
        for p in out {
            if dedup.last().is_none_or(|q| (p[0] - q[0]).hypot(p[1] - q[1]) > 1e-9) {
                dedup.push(p);
            }
        }
        let mut cum = Vec::with_capacity(dedup.len());
        let mut acc = 0.0;
        for (i, p) in dedup.iter().enumerate() {
            if i > 0 {
                let q = dedup[i - 1];
                acc += (p[0] - q[0]).hypot(p[1] - q[1]);
            }
            cum.push(acc);
        }
        PipePath { points: dedup, cum }
    }

    /// Total length, metres.
    pub fn length(&self) -> f64 {
        self.cum.last().copied().unwrap_or(0.0)
    }

    /// The pipe's far end (its last point).
    pub fn end(&self) -> [f64; 2] {
        self.points.last().copied().unwrap_or([0.0, 0.0])
    }

    /// Number of segments.
    pub fn segments(&self) -> usize {
        self.points.len().saturating_sub(1)
    }

    /// The point at arc length `s` (clamped to [0, length]) and the
    /// direction there (of the segment containing it; at a vertex, of the
    /// segment that starts there).
    pub fn at(&self, s: f64) -> ([f64; 2], f64) {
        let n = self.segments();
        if n == 0 {
            return (self.end(), 0.0);
        }
        let s = s.clamp(0.0, self.length());
        let i = match self.cum.partition_point(|&c| c <= s) {
            0 => 0,
            k => (k - 1).min(n - 1),
        };
        let (a, b) = (self.points[i], self.points[i + 1]);
        let l = self.cum[i + 1] - self.cum[i];
        let t = ((s - self.cum[i]) / l).clamp(0.0, 1.0);
        (
            [a[0] + (b[0] - a[0]) * t, a[1] + (b[1] - a[1]) * t],
            (b[1] - a[1]).atan2(b[0] - a[0]),
        )
    }

    /// The centreline point nearest to `p`.
    ///
    /// Rules: every segment's nearest point (projection clamped to the
    /// segment) is compared; ties go to the earlier segment. The heading is
    /// that segment's direction. `None` for a path with no segment.
    pub fn nearest(&self, p: [f64; 2]) -> Option<Nearest> {
        let mut best: Option<Nearest> = None;
        for i in 0..self.segments() {
            let (a, b) = (self.points[i], self.points[i + 1]);
            let (dx, dy) = (b[0] - a[0], b[1] - a[1]);
            let l2 = dx * dx + dy * dy;
            let t = (((p[0] - a[0]) * dx + (p[1] - a[1]) * dy) / l2).clamp(0.0, 1.0);
            let q = [a[0] + dx * t, a[1] + dy * t];
            let d = (p[0] - q[0]).hypot(p[1] - q[1]);
            if best.is_none_or(|b| d < b.distance) {
                best = Some(Nearest {
                    point: q,
                    s: self.cum[i] + t * l2.sqrt(),
                    distance: d,
                    heading_rad: dy.atan2(dx),
                    segment: i,
                });
            }
        }
        best
    }
}

/// Everything the renderer and the dynamics need to know about the world.
#[derive(Clone, Debug, PartialEq)]
pub struct World {
    /// Pool or seabed.
    pub kind: WorldKind,
    /// Length, width, depth, metres.
    pub size_m: [f64; 3],
    /// Pool tile edge, metres.
    pub tile_m: f64,
    /// Seabed rocks per square metre.
    pub rocks_per_m2: f64,
    /// Seabed ripple wavelength, metres (0 = none).
    pub ripple_period_m: f64,
    /// The pipe's centreline.
    pub pipe: PipePath,
    /// The pipe's radius, metres.
    pub pipe_radius_m: f64,
    /// The pipe's linear albedo.
    pub pipe_albedo: [f32; 3],
    /// Buried stretches [from, to], metres of arc length.
    pub buried: Vec<[f64; 2]>,
    /// Background turbidity, [0, 1].
    pub turbidity: f64,
    /// Murkier patches.
    pub murky: Vec<MurkyPatch>,
    /// Uniform current, world (x, y), m/s.
    pub current_m_s: [f64; 2],
    /// Seed of textures and noise.
    pub seed: u64,
}

/// Length of the ramp at each end of a buried stretch over which the pipe
/// sinks into the sand, metres.
pub const BURIAL_RAMP_M: f64 = 0.08;

fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

fn lerp3(a: [f32; 3], b: [f32; 3], t: f32) -> [f32; 3] {
    [
        a[0] + (b[0] - a[0]) * t,
        a[1] + (b[1] - a[1]) * t,
        a[2] + (b[2] - a[2]) * t,
    ]
}

impl World {
    /// The world a (validated) scenario describes.
    pub fn from_scenario(sc: &Scenario) -> World {
        World {
            kind: sc.world.kind,
            size_m: sc.world.size_m,
            tile_m: sc.world.tile_m,
            rocks_per_m2: sc.world.rocks_per_m2,
            ripple_period_m: sc.world.ripple_period_m,
            pipe: PipePath::new(&sc.pipe.points_m, sc.pipe.bend_radius_m),
            pipe_radius_m: 0.5 * sc.pipe.diameter_m,
            pipe_albedo: sc.pipe.colour.albedo(),
            buried: sc.pipe.buried_m.clone(),
            turbidity: sc.water.turbidity,
            murky: sc.water.murky.clone(),
            current_m_s: sc.water.current_m_s,
            seed: sc.seed,
        }
    }

    /// How buried the pipe is at arc length `s`: 0 lying free … 1 fully
    /// under the sand. Each stretch [from, to] ramps in over
    /// [from − R/2, from + R/2] and out over [to − R/2, to + R/2] with a
    /// smoothstep (R = [`BURIAL_RAMP_M`]); overlapping stretches take the
    /// largest value.
    pub fn burial_at(&self, s: f64) -> f64 {
        let h = 0.5 * BURIAL_RAMP_M;
        self.buried
            .iter()
            .map(|b| smoothstep(b[0] - h, b[0] + h, s) * (1.0 - smoothstep(b[1] - h, b[1] + h, s)))
            .fold(0.0, f64::max)
    }

    /// Turbidity at floor point `p`: the largest of the background value and,
    /// for each murky patch at distance d from its centre, its turbidity
    /// times `1 − smoothstep(⅔·radius, radius, d)`.
    pub fn turbidity_at(&self, p: [f64; 2]) -> f64 {
        self.murky
            .iter()
            .map(|m| {
                let d = (p[0] - m.centre_m[0]).hypot(p[1] - m.centre_m[1]);
                m.turbidity * (1.0 - smoothstep(m.radius_m * 2.0 / 3.0, m.radius_m, d))
            })
            .fold(self.turbidity, f64::max)
    }

    /// The water optics for turbidity `t` (clamped to [0, 1]) at time `time_s`,
    /// for the synthetic generator's model
    /// ([`pipetrack_capture::synth::apply_water`]).
    ///
    /// Rules (linear in t between a clear and a murky end, Jerlov-like
    /// coefficients in m⁻¹ as in the synthetic generator's levels):
    /// - attenuation R, G, B: pool [0.30, 0.06, 0.05] → [0.90, 0.55, 0.60]
    ///   (fresh water: red goes first); seabed [0.40, 0.10, 0.12] →
    ///   [1.00, 0.70, 0.80] (coastal: green water, blue absorbed by
    ///   dissolved matter);
    /// - veiling light: pool [0.08, 0.42, 0.52]; seabed [0.05, 0.35, 0.45] →
    ///   [0.16, 0.36, 0.26];
    /// - backscatter 0.05 + 0.6 t; forward-scatter blur radius round(6 t) px,
    ///   mix 0.1 + 0.75 t;
    /// - caustics only in a pool: strength 0.35 (1 − t) (none below 0.02),
    ///   80 px cells, phase 0.25 turns per second;
    /// - light: in a pool, daylight from above (ambient 1, no lamp); on the
    ///   seabed, dim ambient 0.45 and the robot's lamp (0.8, beam centred 10 %
    ///   below the image centre, σ 0.45 of the width).
    pub fn water_spec(&self, t: f64, time_s: f64) -> WaterSpec {
        let t = t.clamp(0.0, 1.0) as f32;
        let pool = self.kind == WorldKind::Pool;
        let (att, veil) = if pool {
            (lerp3([0.30, 0.06, 0.05], [0.90, 0.55, 0.60], t), [0.08, 0.42, 0.52])
        } else {
            (
                lerp3([0.40, 0.10, 0.12], [1.00, 0.70, 0.80], t),
                lerp3([0.05, 0.35, 0.45], [0.16, 0.36, 0.26], t),
            )
        };
        let strength = 0.35 * (1.0 - t);
        WaterSpec {
            attenuation: att,
            veil,
            backscatter: 0.05 + 0.6 * t,
            blur_px: (6.0 * t).round() as u32,
            blur_mix: 0.1 + 0.75 * t,
            caustics: (pool && strength >= 0.02).then(|| Caustics {
                scale_px: 80.0,
                strength,
                phase: (0.25 * time_s).rem_euclid(1000.0) as f32,
            }),
            lighting: if pool {
                Lighting {
                    ambient: 1.0,
                    lamp: 0.0,
                    lamp_centre: [0.0, 0.0],
                    lamp_sigma: 0.5,
                }
            } else {
                Lighting {
                    ambient: 0.45,
                    lamp: 0.8,
                    lamp_centre: [0.0, 0.1],
                    lamp_sigma: 0.45,
                }
            },
        }
    }

    /// The sensor for turbidity `t` (clamped to [0, 1]) on frame `frame`.
    ///
    /// Rules: exposure target 0.18; read noise σ 0.002 + 0.012 t; shot noise
    /// 0.0001 + 0.001 t per unit signal; marine snow on the seabed 40 + 600 t
    /// specks, in a pool 200 t specks when t > 0.2 (none otherwise), 1–3.5 px,
    /// brightness 0.25, 40 % out of focus; no JPEG. The noise and snow seed is
    /// a hash of the world's seed and the frame number, so every frame differs
    /// and a run is reproducible.
    pub fn sensor_spec(&self, t: f64, frame: u64) -> SensorSpec {
        let t = t.clamp(0.0, 1.0) as f32;
        let count = match self.kind {
            WorldKind::Seabed => (40.0 + 600.0 * t) as u32,
            WorldKind::Pool if t > 0.2 => (200.0 * t) as u32,
            WorldKind::Pool => 0,
        };
        SensorSpec {
            exposure: 0.18,
            read_noise: 0.002 + 0.012 * t,
            shot_noise: 0.0001 + 0.001 * t,
            snow: (count > 0).then_some(Snow {
                count,
                size_px: [1.0, 3.5],
                brightness: 0.25,
                blurred_fraction: 0.4,
            }),
            jpeg_quality: None,
            seed: mix64(self.seed ^ frame.wrapping_mul(0x9E37_79B9_7F4A_7C15)),
        }
    }
}

/// SplitMix64 finaliser: a well-mixed 64-bit hash of `x`.
pub fn mix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rounded_corner_is_tangent_and_shorter() {
        let sharp = PipePath::new(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], 0.0);
        assert_eq!(sharp.points.len(), 3);
        assert!((sharp.length() - 2.0).abs() < 1e-12);
        let round = PipePath::new(&[[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]], 0.3);
        // The arc replaces 2·0.3 of straight pipe with a quarter circle.
        let want = 2.0 - 0.6 + std::f64::consts::FRAC_PI_2 * 0.3;
        assert!((round.length() - want).abs() < 2e-3, "{}", round.length());
        // Every arc point is 0.3 m from the centre (0.7, 0.3).
        for p in &round.points[1..round.points.len() - 1] {
            assert!(((p[0] - 0.7).hypot(p[1] - 0.3) - 0.3).abs() < 1e-9, "{p:?}");
        }
        let n = round.nearest([0.5, -0.2]).unwrap();
        assert!((n.distance - 0.2).abs() < 1e-12 && n.heading_rad.abs() < 1e-12);
        let (p, h) = round.at(round.length());
        assert!((p[0] - 1.0).abs() < 1e-12 && (p[1] - 1.0).abs() < 1e-12);
        assert!((h - std::f64::consts::FRAC_PI_2).abs() < 1e-9);
    }

    #[test]
    fn burial_ramps_smoothly() {
        let mut w = World::from_scenario(&Scenario::builtin_default());
        w.buried = vec![[1.0, 1.5]];
        assert_eq!(w.burial_at(0.5), 0.0);
        assert_eq!(w.burial_at(1.25), 1.0);
        assert!((w.burial_at(1.0) - 0.5).abs() < 1e-12);
        assert!((w.burial_at(1.5) - 0.5).abs() < 1e-12);
    }

    #[test]
    fn murky_patch_blends_in() {
        let mut w = World::from_scenario(&Scenario::builtin_default());
        w.turbidity = 0.1;
        w.murky = vec![MurkyPatch {
            centre_m: [0.0, 0.0],
            radius_m: 3.0,
            turbidity: 0.8,
        }];
        assert_eq!(w.turbidity_at([0.0, 1.0]), 0.8);
        assert_eq!(w.turbidity_at([5.0, 0.0]), 0.1);
        let mid = w.turbidity_at([2.5, 0.0]);
        assert!(mid > 0.1 && mid < 0.8);
    }
}
