//! Floor textures: sand (mottling and grain), ripples, rocks, seagrass
//! patches and tiled pool floors with lane stripes, rendered as linear RGB
//! albedo (already multiplied by their own small-scale shading, such as the
//! slope lighting of ripples or the dome shading of rocks).
//!
//! Everything is a deterministic function of the [`FloorSpec`] (its seed
//! decides the noise lattices and rock placement).

use super::math::{sin_turns, smooth01, smoothstep};
use super::rng::{hash2, hash32, mix64, Rng};
use super::scene::{FloorSpec, Rocks, Tiles};
use super::water::LinearRgb;

/// Scratch buffers for lattice noise (reused between frames).
#[derive(Default, Debug, Clone)]
pub(crate) struct NoiseScratch {
    lattice: Vec<f32>,
    xf: Vec<f32>,
    row: Vec<f32>,
}

/// Adds `amp ×` value noise with lattice spacing `cell` px (rounded to a
/// whole number ≥ 2) to a `w`×`h` plane (row-major). Lattice values are
/// uniform in [−1, 1) from `seed`; between lattice points the value is
/// interpolated with smoothstep weights in x and y. Pixel (x, y) sits at
/// lattice coordinate (x/cell, y/cell). With a whole-pixel cell the x weights
/// repeat in every cell, so the inner loop is a plain vectorisable blend.
pub(crate) fn add_value_noise(
    plane: &mut [f32],
    w: usize,
    h: usize,
    cell: f32,
    seed: u32,
    amp: f32,
    ns: &mut NoiseScratch,
) {
    let c = (cell.round() as usize).max(2);
    let gw = w.div_ceil(c) + 2;
    let gh = h.div_ceil(c) + 2;
    let hs = hash32(seed ^ 0xA5A5_5A5A);
    ns.lattice.clear();
    ns.lattice.extend((0..gw * gh).map(|i| {
        let v = hash32((i as u32).wrapping_mul(0x27D4_EB2F) ^ hs);
        (v >> 8) as f32 * (2.0 / 16_777_216.0) - 1.0
    }));
    // Smoothstep weights of the c positions inside a cell.
    ns.xf.clear();
    ns.xf.extend((0..c).map(|k| smooth01(k as f32 / c as f32)));
    ns.row.clear();
    ns.row.resize(gw, 0.0);
    for (y, out) in plane.chunks_exact_mut(w).take(h).enumerate() {
        let j = y / c;
        let ty = smooth01((y % c) as f32 / c as f32);
        let r0 = &ns.lattice[j * gw..(j + 1) * gw];
        let r1 = &ns.lattice[(j + 1) * gw..(j + 2) * gw];
        for ((o, &a), &b) in ns.row.iter_mut().zip(r0).zip(r1) {
            *o = amp * (a + (b - a) * ty);
        }
        for (i, seg) in out.chunks_mut(c).enumerate() {
            let (a, b) = (ns.row[i], ns.row[i + 1]);
            let d = b - a;
            for (o, &t) in seg.iter_mut().zip(&ns.xf) {
                *o += a + d * t;
            }
        }
    }
}

/// Parameters of fractal value noise (see [`add_fbm`]).
#[derive(Clone, Copy, Debug)]
pub(crate) struct Fbm {
    /// Cell of the coarsest layer, px.
    pub scale: f32,
    /// Number of layers.
    pub octaves: u32,
    /// Seed of the first layer (layer o uses `seed + o·0x9E37`).
    pub seed: u32,
    /// Sum of the layer amplitudes.
    pub amp: f32,
}

/// Adds fractal value noise: `octaves` layers with cells `scale, scale/2, …`
/// (never below 2 px) and amplitudes `1, ½, ¼, …`, normalised so that the
/// amplitudes sum to `amp`.
pub(crate) fn add_fbm(plane: &mut [f32], w: usize, h: usize, fbm: Fbm, ns: &mut NoiseScratch) {
    let Fbm {
        scale,
        octaves,
        seed,
        amp,
    } = fbm;
    let total: f32 = (0..octaves).map(|o| 0.5f32.powi(o as i32)).sum();
    let mut cell = scale;
    for o in 0..octaves {
        add_value_noise(
            plane,
            w,
            h,
            cell.max(2.0),
            seed.wrapping_add(o * 0x9E37),
            amp * 0.5f32.powi(o as i32) / total,
            ns,
        );
        cell *= 0.5;
    }
}

/// Scratch planes of the floor renderer.
#[derive(Default, Debug, Clone)]
pub(crate) struct FloorScratch {
    pub noise: NoiseScratch,
    a: Vec<f32>,
    b: Vec<f32>,
    c: Vec<f32>,
}

fn seed32(seed: u64, k: u64) -> u32 {
    mix64(seed.wrapping_add(k.wrapping_mul(0x9E37_79B9_7F4A_7C15))) as u32
}

/// Renders the floor's albedo into `img` (every pixel written).
pub(crate) fn render_floor(f: &FloorSpec, img: &mut LinearRgb, fs: &mut FloorScratch) {
    let (w, h) = (img.width, img.height);
    let n = w * h;
    for p in [&mut fs.a, &mut fs.b, &mut fs.c] {
        p.clear();
        p.resize(n, 0.0);
    }
    // a: relative brightness (mottling, fine structure, ripples).
    let mottle = Fbm {
        scale: f.mottle_scale_px,
        octaves: 4,
        seed: seed32(f.seed, 1),
        amp: f.mottle,
    };
    add_fbm(&mut fs.a, w, h, mottle, &mut fs.noise);
    add_value_noise(&mut fs.a, w, h, 2.5, seed32(f.seed, 2), f.grain * 0.8, &mut fs.noise);
    // c: hue variation / ripple amplitude modulation / blade warp.
    add_value_noise(
        &mut fs.c,
        w,
        h,
        f.mottle_scale_px * 1.3,
        seed32(f.seed, 3),
        1.0,
        &mut fs.noise,
    );

    if let Some(t) = &f.tiles {
        render_tiles(t, f, img, fs);
        return;
    }

    if let Some(r) = &f.ripples {
        let period = r.period_px.max(2.0);
        add_value_noise(
            &mut fs.b,
            w,
            h,
            (period * 3.0).max(40.0),
            seed32(f.seed, 4),
            1.0,
            &mut fs.noise,
        );
        add_value_noise(
            &mut fs.b,
            w,
            h,
            (period * 1.2).max(16.0),
            seed32(f.seed, 5),
            0.4,
            &mut fs.noise,
        );
        let (sa, ca) = (r.angle_deg as f64).to_radians().sin_cos();
        let (sa, ca) = (sa as f32 / period, ca as f32 / period);
        let wav = r.waviness_px / period;
        for y in 0..h {
            let row_a = &mut fs.a[y * w..(y + 1) * w];
            let row_b = &fs.b[y * w..(y + 1) * w];
            let row_c = &fs.c[y * w..(y + 1) * w];
            let base = y as f32 * sa;
            for (x, ((a, &b), &c)) in row_a.iter_mut().zip(row_b).zip(row_c).enumerate() {
                let ph = x as i32 as f32 * ca + base + wav * b;
                // Asymmetric profile: a steeper lee side than stoss side.
                let p = sin_turns(ph) + 0.3 * sin_turns(2.0 * ph + 0.25);
                *a += r.contrast * (0.8 + 0.35 * c) * p;
            }
        }
    }

    // Sand colour: base × (1 + a) × hue tint × per-pixel grain.
    let hue = [0.10 * f.mottle + 0.02, 0.03, -0.08 * f.mottle - 0.02];
    let hb0 = seed32(f.seed, 6);
    for y in 0..h {
        let hb = hash32(y as u32 ^ hb0);
        let range = y * w..(y + 1) * w;
        let (ra, rc) = (&fs.a[range.clone()], &fs.c[range.clone()]);
        let [pr, pg, pb] = &mut img.planes;
        let (pr, pg, pb) = (&mut pr[range.clone()], &mut pg[range.clone()], &mut pb[range]);
        for (x, ((((r, g), b), &a), &c)) in pr
            .iter_mut()
            .zip(pg.iter_mut())
            .zip(pb.iter_mut())
            .zip(ra)
            .zip(rc)
            .enumerate()
        {
            let gr = (hash32((x as u32).wrapping_mul(0x632B_E5AB) ^ hb) >> 8) as f32 * (2.0 / 16_777_216.0) - 1.0;
            let t = (1.0 + a) * (1.0 + f.grain * 0.6 * gr);
            *r = (f.sand_colour[0] * t * (1.0 + hue[0] * c)).clamp(0.0, 1.0);
            *g = (f.sand_colour[1] * t * (1.0 + hue[1] * c)).clamp(0.0, 1.0);
            *b = (f.sand_colour[2] * t * (1.0 + hue[2] * c)).clamp(0.0, 1.0);
        }
    }

    if let Some(p) = &f.patches {
        fs.b.fill(0.0);
        let patches = Fbm {
            scale: p.scale_px,
            octaves: 3,
            seed: seed32(f.seed, 7),
            amp: 1.0,
        };
        add_fbm(&mut fs.b, w, h, patches, &mut fs.noise);
        let th = (0.5 - p.coverage.clamp(0.0, 1.0)) * 0.75;
        let (sa, ca) = (p.blade_angle_deg as f64).to_radians().sin_cos();
        // Blades: fine streaks across the blade direction's normal.
        let (sa, ca) = (sa as f32 / 5.0, ca as f32 / 5.0);
        let hb0 = seed32(f.seed, 8);
        for y in 0..h {
            let hb = hash32(y as u32 ^ hb0);
            let range = y * w..(y + 1) * w;
            let (rb, rc, ra) = (&fs.b[range.clone()], &fs.c[range.clone()], &fs.a[range.clone()]);
            let [pr, pg, pb] = &mut img.planes;
            let (pr, pg, pb) = (&mut pr[range.clone()], &mut pg[range.clone()], &mut pb[range]);
            let base = y as f32 * sa;
            for (x, (((((r, g), b), &m), &c), &fine)) in pr
                .iter_mut()
                .zip(pg.iter_mut())
                .zip(pb.iter_mut())
                .zip(rb)
                .zip(rc)
                .zip(ra)
                .enumerate()
            {
                let pm = smoothstep(th - 0.06, th + 0.06, m);
                let gr = (hash32((x as u32).wrapping_mul(0x632B_E5AB) ^ hb) >> 8) as f32 * (2.0 / 16_777_216.0) - 1.0;
                let bl = sin_turns(x as i32 as f32 * ca + base + 3.0 * c + 25.0 * fine);
                let t = (0.8 + 0.2 * bl) * (1.0 + 0.3 * gr) * (1.0 + 0.8 * (m - th)) * (1.0 + 3.0 * fine);
                *r += (p.colour[0] * t - *r) * pm;
                *g += (p.colour[1] * t - *g) * pm;
                *b += (p.colour[2] * t - *b) * pm;
            }
        }
    }

    if let Some(r) = &f.rocks {
        render_rocks(r, f.seed, &fs.a, img);
    }
}

/// Direction of the light for floor shading (from the upper left, above).
const FLOOR_LIGHT: [f32; 3] = [-0.35, -0.45, 0.82];

/// The outline of a lumpy blob: semi-axes, rotation and the amplitudes and
/// phases of its 2nd and 3rd angular harmonics.
#[derive(Clone, Copy, Debug)]
pub(crate) struct Outline {
    pub centre: [f64; 2],
    pub radius: [f64; 2],
    pub angle: f64,
    pub lump: [f32; 2],
    pub phase: [f32; 2],
}

fn render_rocks(r: &Rocks, seed: u64, tex: &[f32], img: &mut LinearRgb) {
    let (w, h) = (img.width as f64, img.height as f64);
    let mut rng = Rng::new(seed ^ 0x0D0C_0B0A_0908_0706);
    for _ in 0..r.count {
        let u = rng.f64();
        let rx = r.radius_px[0] as f64 + (r.radius_px[1] - r.radius_px[0]) as f64 * u * u;
        let ry = rx * rng.range(0.5, 1.0);
        let o = Outline {
            centre: [rng.range(-rx, w + rx), rng.range(-rx, h + rx)],
            radius: [rx, ry],
            angle: rng.range(0.0, std::f64::consts::PI),
            lump: [rng.rangef(0.0, 0.14), rng.rangef(0.0, 0.1)],
            phase: [
                rng.rangef(0.0, std::f32::consts::TAU),
                rng.rangef(0.0, std::f32::consts::TAU),
            ],
        };
        // Albedo: the mean colour, scaled and tinted per rock (some grey, some
        // browner), never above 1.
        let k = 1.0 + r.jitter * rng.rangef(-1.0, 1.0);
        let grey = rng.rangef(0.0, 0.6);
        let mean = (r.colour[0] + r.colour[1] + r.colour[2]) / 3.0;
        let colour = [0, 1, 2].map(|c| {
            let v = r.colour[c] + (mean - r.colour[c]) * grey;
            (v * k * rng.rangef(0.92, 1.08)).clamp(0.0, 1.0)
        });
        let speck = rng.rangef(0.05, 0.3);
        let hs = rng.next_u64() as u32;
        // Contact shadow: the outline shifted away from the light, darkening.
        let mut sh = o;
        sh.centre = [
            o.centre[0] - FLOOR_LIGHT[0] as f64 * 0.35 * rx,
            o.centre[1] - FLOOR_LIGHT[1] as f64 * 0.35 * rx,
        ];
        sh.radius = [rx * 1.08, ry * 1.08];
        blob(img, &sh, |_, _, _, cov, px| {
            let f = 1.0 - 0.55 * cov;
            for v in px.iter_mut() {
                *v *= f;
            }
        });
        blob(img, &o, |i, _x, n, cov, px| {
            let lam = (n[0] * FLOOR_LIGHT[0] + n[1] * FLOOR_LIGHT[1] + n[2] * FLOOR_LIGHT[2]).max(0.0);
            let shade = 0.2 + 0.95 * lam;
            let hx = hash32((i as u32).wrapping_mul(0x632B_E5AB) ^ hs);
            let gr = (1.0 + speck * ((hx >> 8) as f32 * (2.0 / 16_777_216.0) - 1.0)) * (1.0 + 2.5 * tex[i]);
            for (v, c) in px.iter_mut().zip(colour) {
                *v += (c * shade * gr - *v) * cov;
            }
        });
    }
}

/// Visits the pixels of a lumpy blob, calling `f(index, x, normal, cov,
/// [r, g, b])` with a dome normal and the anti-aliased coverage in (0, 1].
///
/// Inside test, in the blob's frame (a along `angle` in units of the first
/// semi-axis, b across in units of the second): ρ = √(a² + b²) ≤
/// 1 + L₂ cos(2θ + φ₂) + L₃ cos(3θ + φ₃), with the harmonics computed from
/// cos θ = a/ρ, sin θ = b/ρ (no trigonometric calls). Coverage
/// `clamp((lump − ρ)·min semi-axis + 0.5, 0, 1)`.
pub(crate) fn blob(img: &mut LinearRgb, o: &Outline, mut f: impl FnMut(usize, usize, [f32; 3], f32, &mut [f32; 3])) {
    let (w, h) = (img.width, img.height);
    let rmax = o.radius[0].max(o.radius[1]) * 1.3 + 1.0;
    let c = o.centre;
    let x0 = (c[0] - rmax).floor().max(0.0) as usize;
    let x1 = ((c[0] + rmax).ceil() as i64).min(w as i64 - 1);
    let y0 = (c[1] - rmax).floor().max(0.0) as usize;
    let y1 = ((c[1] + rmax).ceil() as i64).min(h as i64 - 1);
    if x1 < x0 as i64 || y1 < y0 as i64 {
        return;
    }
    let (sa, ca) = o.angle.sin_cos();
    let (sa, ca) = (sa as f32, ca as f32);
    let (irx, iry) = (1.0 / o.radius[0] as f32, 1.0 / o.radius[1] as f32);
    let rmin = o.radius[0].min(o.radius[1]) as f32;
    let (c2, s2) = (o.phase[0].cos(), o.phase[0].sin());
    let (c3, s3) = (o.phase[1].cos(), o.phase[1].sin());
    for y in y0..=y1 as usize {
        let dy = (y as f64 - c[1]) as f32;
        for x in x0..=x1 as usize {
            let dx = (x as f64 - c[0]) as f32;
            let a = (dx * ca + dy * sa) * irx;
            let b = (-dx * sa + dy * ca) * iry;
            let rho = (a * a + b * b).sqrt();
            let (ct, st) = if rho > 1e-6 { (a / rho, b / rho) } else { (1.0, 0.0) };
            let (cos2, sin2) = (ct * ct - st * st, 2.0 * ct * st);
            let (cos3, sin3) = (ct * (ct * ct - 3.0 * st * st), st * (3.0 * ct * ct - st * st));
            let lump = 1.0 + o.lump[0] * (cos2 * c2 - sin2 * s2) + o.lump[1] * (cos3 * c3 - sin3 * s3);
            let cov = ((lump - rho) * rmin + 0.5).clamp(0.0, 1.0);
            if cov <= 0.0 {
                continue;
            }
            // Dome normal in image axes (flattened a little).
            let q = (rho / lump).min(1.0) * 0.85;
            let (la, lb) = (ct * q, st * q);
            let nx = la * ca - lb * sa;
            let ny = la * sa + lb * ca;
            let nz = (1.0 - (nx * nx + ny * ny)).max(0.0).sqrt();
            let i = y * w + x;
            let mut px = [img.planes[0][i], img.planes[1][i], img.planes[2][i]];
            f(i, x, [nx, ny, nz], cov, &mut px);
            img.planes[0][i] = px[0];
            img.planes[1][i] = px[1];
            img.planes[2][i] = px[2];
        }
    }
}

fn render_tiles(t: &Tiles, f: &FloorSpec, img: &mut LinearRgb, fs: &mut FloorScratch) {
    let (w, h) = (img.width, img.height);
    let (cx, cy) = ((w as f32 - 1.0) / 2.0, (h as f32 - 1.0) / 2.0);
    let (sa, ca) = (t.angle_deg as f64).to_radians().sin_cos();
    let (sa, ca) = (sa as f32, ca as f32);
    let size = t.size_px.max(4.0);
    let inv = 1.0 / size;
    let half_grout = 0.5 * t.grout_px;
    let (lane, lsa, lca, loff, lhalf, lsp) = match &t.lanes {
        Some(l) => {
            let (s, c) = (l.angle_deg as f64).to_radians().sin_cos();
            (
                l.colour,
                s as f32,
                c as f32,
                l.offset_px,
                0.5 * l.width_px,
                l.spacing_px,
            )
        }
        None => ([0.0; 3], 0.0, 1.0, 0.0, -1.0, 0.0),
    };
    let ts = seed32(f.seed, 9);
    let hb0 = seed32(f.seed, 10);
    for y in 0..h {
        let yy = y as f32 - cy;
        let hb = hash32(y as u32 ^ hb0);
        let range = y * w..(y + 1) * w;
        let ra = &fs.a[range.clone()];
        let [pr, pg, pb] = &mut img.planes;
        let (pr, pg, pb) = (&mut pr[range.clone()], &mut pg[range.clone()], &mut pb[range]);
        for (x, (((r, g), b), &a)) in pr.iter_mut().zip(pg.iter_mut()).zip(pb.iter_mut()).zip(ra).enumerate() {
            let xx = x as i32 as f32 - cx;
            let u = xx * ca + yy * sa + t.phase_px[0];
            let v = -xx * sa + yy * ca + t.phase_px[1];
            let iu = (u * inv).floor();
            let iv = (v * inv).floor();
            let fu = u - iu * size;
            let fv = v - iv * size;
            let d = fu.min(size - fu).min(fv).min(size - fv);
            let gcov = (half_grout + 0.5 - d).clamp(0.0, 1.0);
            let th = hash2(iu as i32 as u32, (iv as i32 as u32) ^ ts);
            let tj = (th >> 8) as f32 * (2.0 / 16_777_216.0) - 1.0;
            let gr = (hash32((x as u32).wrapping_mul(0x632B_E5AB) ^ hb) >> 8) as f32 * (2.0 / 16_777_216.0) - 1.0;
            let k = (1.0 + t.jitter * tj) * (1.0 + a) * (1.0 + 0.5 * f.grain * gr);
            let mut wl = xx * lca + yy * lsa - loff;
            if lsp > 0.0 {
                wl -= lsp * (wl / lsp).round();
            }
            let lcov = (lhalf + 0.5 - wl.abs()).clamp(0.0, 1.0);
            let tile = [
                t.colour[0] + (lane[0] - t.colour[0]) * lcov,
                t.colour[1] + (lane[1] - t.colour[1]) * lcov,
                t.colour[2] + (lane[2] - t.colour[2]) * lcov,
            ];
            *r = (tile[0] * k + (t.grout_colour[0] - tile[0] * k) * gcov).clamp(0.0, 1.0);
            *g = (tile[1] * k + (t.grout_colour[1] - tile[1] * k) * gcov).clamp(0.0, 1.0);
            *b = (tile[2] * k + (t.grout_colour[2] - tile[2] * k) * gcov).clamp(0.0, 1.0);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn value_noise_is_bounded_and_seeded() {
        let (w, h) = (97, 61);
        let mut ns = NoiseScratch::default();
        let mut a = vec![0.0; w * h];
        add_value_noise(&mut a, w, h, 13.0, 5, 1.0, &mut ns);
        assert!(a.iter().all(|v| (-1.0..=1.0).contains(v)));
        let mut b = vec![0.0; w * h];
        add_value_noise(&mut b, w, h, 13.0, 5, 1.0, &mut ns);
        assert_eq!(a, b);
        let mut c = vec![0.0; w * h];
        add_value_noise(&mut c, w, h, 13.0, 6, 1.0, &mut ns);
        assert_ne!(a, c);
        // Smooth: neighbours differ by far less than the range.
        let max_step = a
            .chunks_exact(w)
            .flat_map(|r| r.windows(2).map(|p| (p[1] - p[0]).abs()))
            .fold(0.0, f32::max);
        assert!(max_step < 0.5, "{max_step}");
    }
}
