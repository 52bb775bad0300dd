//! Floor albedo textures baked once per world: a pool's tiles or a seabed's
//! sand, ripples and rocks, in world metres, with two box-filtered mip levels.
//!
//! A texture is a square of N × N texels (N a power of two) of `texel_m`
//! metres, repeating with period N·`texel_m` in x and y. Texels hold linear
//! albedo × 255 in RGB (the fourth byte is unused), so one texel is one
//! 32-bit load.

use crate::scenario::WorldKind;
use crate::world::{mix64, World};

/// Texels per side of level 0.
pub const TEXTURE_SIZE: usize = 2048;
/// Number of mip levels (level l has `TEXTURE_SIZE >> l` texels per side).
pub const MIP_LEVELS: usize = 3;

/// A baked, periodic floor texture with its mip levels.
#[derive(Clone, Debug)]
pub struct FloorTexture {
    /// Edge of a level-0 texel, metres.
    pub texel_m: f32,
    /// Level l: (`TEXTURE_SIZE >> l`)² texels, row-major, y rows.
    pub levels: [Vec<[u8; 4]>; MIP_LEVELS],
}

fn hash2(x: u32, y: u32, seed: u32) -> u32 {
    let h = (x.wrapping_mul(0x8DA6_B343) ^ y.wrapping_mul(0xD816_3841) ^ seed.wrapping_mul(0xCB1A_B31F))
        .wrapping_add(0x9E37_79B9);
    let h = (h ^ (h >> 16)).wrapping_mul(0x7FEB_352D);
    let h = (h ^ (h >> 15)).wrapping_mul(0x846C_A68B);
    h ^ (h >> 16)
}

fn unit(h: u32) -> f32 {
    (h >> 8) as f32 / (1u32 << 24) as f32
}

/// Periodic value noise in [−1, 1]: lattice values every `cell` texels
/// (a power of two dividing `n`), smoothstep-interpolated.
fn value_noise(x: usize, y: usize, cell: usize, n: usize, seed: u32) -> f32 {
    let p = (n / cell) as u32;
    let (ix, iy) = ((x / cell) as u32, (y / cell) as u32);
    let (fx, fy) = ((x % cell) as f32 / cell as f32, (y % cell) as f32 / cell as f32);
    let (sx, sy) = (fx * fx * (3.0 - 2.0 * fx), fy * fy * (3.0 - 2.0 * fy));
    let v = |i: u32, j: u32| 2.0 * unit(hash2(i % p, j % p, seed)) - 1.0;
    let a = v(ix, iy) + (v(ix + 1, iy) - v(ix, iy)) * sx;
    let b = v(ix, iy + 1) + (v(ix + 1, iy + 1) - v(ix, iy + 1)) * sx;
    a + (b - a) * sy
}

/// Sum of octaves of [`value_noise`] from `cell` down, halving cell and
/// amplitude each octave (normalised to [−1, 1]).
fn fbm(x: usize, y: usize, cell: usize, octaves: u32, n: usize, seed: u32) -> f32 {
    let (mut sum, mut amp, mut norm, mut c) = (0.0, 1.0, 0.0, cell);
    for o in 0..octaves {
        if c < 1 {
            break;
        }
        sum += amp * value_noise(x, y, c, n, seed.wrapping_add(o * 0x1234_5677));
        norm += amp;
        amp *= 0.5;
        c /= 2;
    }
    sum / norm
}

fn to_texel(c: [f32; 3]) -> [u8; 4] {
    let q = |v: f32| (v.clamp(0.0, 1.0) * 255.0 + 0.5) as u8;
    [q(c[0]), q(c[1]), q(c[2]), 255]
}

impl FloorTexture {
    /// Bakes the texture of `world`'s floor (kind, tile size, rock density,
    /// ripples, seed).
    ///
    /// - Pool: 2 mm texels (4.1 m period, larger than the pool, so the floor
    ///   never repeats). Mid-blue tiles (linear [0.33, 0.52, 0.64]) of
    ///   `tile_m` with their origin at the pool's corner, each tile's
    ///   brightness jittered ±4 % by a hash of its index, 5 mm off-white grout
    ///   lines ([0.60, 0.62, 0.60]) with 1-texel smooth edges, ±3 %
    ///   low-frequency mottling.
    /// - Seabed: 4 mm texels (8.2 m period). Pale sand × (1 + 0.18 · fbm at
    ///   0.5 m) × (1 + 0.06 · grain) × ripples (1 + 0.10 · sin, crests at the
    ///   ripple wavelength, wave vector rounded so the texture stays
    ///   periodic, bent by the fbm), plus `rocks_per_m2` × area rocks of
    ///   radius 3–12 cm with lumpy outlines, top-lit shading and a soft dark
    ///   ring of sand around them. Positions and sizes come from the world's
    ///   seed.
    ///
    /// Mip levels 1 and 2 are 2 × 2 box averages of the level above.
    pub fn bake(world: &World) -> FloorTexture {
        let n = TEXTURE_SIZE;
        let seed = mix64(world.seed ^ 0x7E47_0E55) as u32;
        let mut lvl0 = vec![[0u8; 4]; n * n];
        let texel_m = match world.kind {
            WorldKind::Pool => {
                let texel = 0.002f32;
                let tile = world.tile_m as f32;
                let grout_half = 0.0025f32;
                for (y, row) in lvl0.chunks_exact_mut(n).enumerate() {
                    for (x, t) in row.iter_mut().enumerate() {
                        let (wx, wy) = ((x as f32 + 0.5) * texel, (y as f32 + 0.5) * texel);
                        let (tx, ty) = (wx / tile, wy / tile);
                        let (ix, iy) = (tx.floor(), ty.floor());
                        let (fx, fy) = ((tx - ix) * tile, (ty - iy) * tile);
                        let edge = fx.min(tile - fx).min(fy).min(tile - fy);
                        let g = ((grout_half + 0.5 * texel - edge) / texel).clamp(0.0, 1.0);
                        let jit = 1.0 + 0.08 * (unit(hash2(ix as i32 as u32, iy as i32 as u32, seed)) - 0.5);
                        let mot = 1.0 + 0.03 * fbm(x, y, 256, 3, n, seed ^ 0xA5A5);
                        let tile_c = [0.33 * jit * mot, 0.52 * jit * mot, 0.64 * jit * mot];
                        let grout_c = [0.60 * mot, 0.62 * mot, 0.60 * mot];
                        *t = to_texel([
                            tile_c[0] + (grout_c[0] - tile_c[0]) * g,
                            tile_c[1] + (grout_c[1] - tile_c[1]) * g,
                            tile_c[2] + (grout_c[2] - tile_c[2]) * g,
                        ]);
                    }
                }
                texel
            }
            WorldKind::Seabed => {
                let texel = 0.004f32;
                let span = n as f32 * texel;
                let sand = [0.48f32, 0.40, 0.27];
                let (kx, ky) = if world.ripple_period_m > 0.0 {
                    // Crests running roughly 30° off the x axis, wave counts
                    // rounded to whole numbers over the period.
                    let a = 30f32.to_radians();
                    let waves = span / world.ripple_period_m as f32;
                    ((waves * a.cos()).round() / span, (waves * a.sin()).round() / span)
                } else {
                    (0.0, 0.0)
                };
                let ripple = if world.ripple_period_m > 0.0 { 0.10 } else { 0.0 };
                let mut shade = vec![0f32; n * n];
                for (y, row) in shade.chunks_exact_mut(n).enumerate() {
                    for (x, s) in row.iter_mut().enumerate() {
                        let (wx, wy) = (x as f32 * texel, y as f32 * texel);
                        let big = fbm(x, y, 128, 4, n, seed);
                        let grain = 2.0 * unit(hash2(x as u32, y as u32, seed ^ 0x51)) - 1.0;
                        let phase = kx * wx + ky * wy + 0.35 * big;
                        let rip = 1.0 + ripple * (std::f32::consts::TAU * phase).sin();
                        *s = (1.0 + 0.18 * big) * (1.0 + 0.06 * grain) * rip;
                    }
                }
                // Rocks: a soft dark ring, then the rock itself.
                let area = (span * span) as f64;
                let count = (world.rocks_per_m2 * area).round() as usize;
                let mut h = mix64(world.seed ^ 0x0_C0C5);
                let mut next = || {
                    h = mix64(h);
                    (h >> 40) as f32 / (1u64 << 24) as f32
                };
                let mut rocks = Vec::with_capacity(count);
                for _ in 0..count {
                    rocks.push((
                        next() * span,
                        next() * span,
                        0.03 + 0.09 * next() * next(),
                        [
                            next() * std::f32::consts::TAU,
                            next() * std::f32::consts::TAU,
                            0.7 + 0.5 * next(),
                        ],
                    ));
                }
                let mut col = vec![[0f32; 3]; n * n];
                for (c, &s) in col.iter_mut().zip(&shade) {
                    *c = [sand[0] * s, sand[1] * s, sand[2] * s];
                }
                for &(cx, cy, r, [p2, p3, tone]) in &rocks {
                    let reach = 1.5 * r;
                    let (x0, x1) = (
                        ((cx - reach) / texel).floor() as i64,
                        ((cx + reach) / texel).ceil() as i64,
                    );
                    let (y0, y1) = (
                        ((cy - reach) / texel).floor() as i64,
                        ((cy + reach) / texel).ceil() as i64,
                    );
                    for ty in y0..=y1 {
                        for tx in x0..=x1 {
                            let (dx, dy) = (tx as f32 * texel - cx, ty as f32 * texel - cy);
                            let d = dx.hypot(dy);
                            let th = dy.atan2(dx);
                            let rr = r * (1.0 + 0.15 * (2.0 * th + p2).sin() + 0.10 * (3.0 * th + p3).sin());
                            let i = (ty.rem_euclid(n as i64) as usize) * n + tx.rem_euclid(n as i64) as usize;
                            if d < rr {
                                let u = d / rr;
                                let lit = 1.0 - 0.45 * u * u;
                                let noise = 1.0 + 0.15 * fbm(i % n, i / n, 8, 2, n, seed ^ 0xBEEF);
                                let base = [0.26 * tone, 0.25 * tone, 0.23 * tone];
                                let e = ((rr - d) / texel).clamp(0.0, 1.0);
                                let c = &mut col[i];
                                for k in 0..3 {
                                    c[k] += (base[k] * lit * noise - c[k]) * e;
                                }
                            } else if d < 1.3 * rr {
                                let f = 1.0 - 0.3 * (1.0 - (d - rr) / (0.3 * rr));
                                let c = &mut col[i];
                                for v in c.iter_mut() {
                                    *v *= f;
                                }
                            }
                        }
                    }
                }
                for (t, c) in lvl0.iter_mut().zip(&col) {
                    *t = to_texel(*c);
                }
                texel
            }
        };
        let lvl1 = downsample(&lvl0, n);
        let lvl2 = downsample(&lvl1, n / 2);
        FloorTexture {
            texel_m,
            levels: [lvl0, lvl1, lvl2],
        }
    }
}

/// 2 × 2 box average of an `n` × `n` level (rounded to nearest).
fn downsample(src: &[[u8; 4]], n: usize) -> Vec<[u8; 4]> {
    let m = n / 2;
    let mut out = vec![[0u8; 4]; m * m];
    for (y, row) in out.chunks_exact_mut(m).enumerate() {
        let (r0, r1) = (&src[2 * y * n..(2 * y + 1) * n], &src[(2 * y + 1) * n..(2 * y + 2) * n]);
        for (x, o) in row.iter_mut().enumerate() {
            for k in 0..4 {
                let s = r0[2 * x][k] as u32 + r0[2 * x + 1][k] as u32 + r1[2 * x][k] as u32 + r1[2 * x + 1][k] as u32;
                o[k] = ((s + 2) / 4) as u8;
            }
        }
    }
    out
}
