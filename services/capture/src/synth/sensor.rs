//! The camera sensor and encoder: auto-exposure, marine snow, signal-
//! dependent noise, sRGB encoding to bytes, and the JPEG round trip.
//!
//! Public so that renderers that ray-cast their own scene (the simulator)
//! finish their frames with the same sensor model as [`super::render`].

use image::codecs::jpeg::{JpegDecoder, JpegEncoder};
use image::{ExtendedColorType, ImageDecoder};
use pipetrack_common::FrameBuf;

use super::math::{fast_exp, round_bits};
use super::rng::{hash32, Rng};
use super::scene::{Rgb, Snow};
use super::water::LinearRgb;

/// Used entries of the sRGB table: index i stands for linear (i / 4096)².
const LUT_N: usize = 4097;

/// The linear → sRGB byte table, indexed by `√v · 4096` rounded; 65536 long so
/// that any u16 index is in range (entries above 4096 repeat 255).
#[derive(Clone, Debug)]
pub struct SrgbLut(Box<[u8; 65536]>);

impl SrgbLut {
    /// Builds the table with the sRGB transfer function (linear segment below
    /// 0.0031308, 1.055·v^(1/2.4) − 0.055 above), rounded to nearest.
    pub fn new() -> Self {
        let mut t = Box::new([255u8; 65536]);
        for (i, e) in t.iter_mut().take(LUT_N).enumerate() {
            let v = (i as f64 / (LUT_N - 1) as f64).powi(2);
            let s = if v <= 0.003_130_8 {
                12.92 * v
            } else {
                1.055 * v.powf(1.0 / 2.4) - 0.055
            };
            *e = (s * 255.0).round().clamp(0.0, 255.0) as u8;
        }
        SrgbLut(t)
    }
}

impl Default for SrgbLut {
    fn default() -> Self {
        Self::new()
    }
}

/// Mean Rec. 709 luminance of a linear image (accumulated in f64 per row).
pub fn mean_luma(img: &LinearRgb) -> f64 {
    let w = img.width;
    let mut total = 0.0f64;
    for ((r, g), b) in img.planes[0]
        .chunks_exact(w)
        .zip(img.planes[1].chunks_exact(w))
        .zip(img.planes[2].chunks_exact(w))
    {
        let mut acc = 0.0f32;
        for ((&r, &g), &b) in r.iter().zip(g).zip(b) {
            acc += 0.2126 * r + 0.7152 * g + 0.0722 * b;
        }
        total += acc as f64;
    }
    total / (img.width * img.height).max(1) as f64
}

/// Writes `gain × img` as sRGB RGB8 into `out` (same size; packed). Values
/// are clamped to [0, 1] and looked up at `√v · 4096` rounded to nearest
/// (ties to even; computed per row into `idx` by a vectorisable pass, then
/// gathered and interleaved).
pub fn encode_srgb(img: &LinearRgb, gain: f32, lut: &SrgbLut, idx: &mut Vec<u16>, out: &mut FrameBuf) {
    let w = img.width;
    let lut: &[u8; 65536] = &lut.0;
    let scale = (LUT_N - 1) as f32;
    idx.clear();
    idx.resize(3 * w, 0);
    for (y, dst) in out.data.chunks_exact_mut(3 * w).enumerate() {
        let (ir, rest) = idx.split_at_mut(w);
        let (ig, ib) = rest.split_at_mut(w);
        for (ix, p) in [&mut *ir, &mut *ig, &mut *ib].into_iter().zip(&img.planes) {
            for (o, &v) in ix.iter_mut().zip(&p[y * w..(y + 1) * w]) {
                *o = round_bits((v * gain).clamp(0.0, 1.0).sqrt() * scale) as u16;
            }
        }
        for (((px, &r), &g), &b) in dst.chunks_exact_mut(3).zip(ir.iter()).zip(ig.iter()).zip(ib.iter()) {
            px[0] = lut[r as usize];
            px[1] = lut[g as usize];
            px[2] = lut[b as usize];
        }
    }
}

/// Adds marine snow to a linear image: `snow.count` specks at positions,
/// diameters (uniform in `size_px`) and brightnesses (uniform in
/// 0.4–1 × `brightness`) drawn from `seed`. A sharp speck adds
/// `brightness · clamp(d/2 + 0.5 − dist, 0, 1)`; an out-of-focus one (with
/// probability `blurred_fraction`) a Gaussian of σ = 0.6·d + 0.8 and half the
/// peak. The speck colour is 75 % white and 25 % the veiling light's hue.
pub fn add_snow(snow: &Snow, seed: u64, veil: Rgb, img: &mut LinearRgb) {
    let (w, h) = (img.width, img.height);
    let mut rng = Rng::new(seed ^ 0x51_0A_51_0A);
    let vmax = veil[0].max(veil[1]).max(veil[2]).max(1e-3);
    let tint = [
        0.75 + 0.25 * veil[0] / vmax,
        0.75 + 0.25 * veil[1] / vmax,
        0.75 + 0.25 * veil[2] / vmax,
    ];
    for _ in 0..snow.count {
        let x = rng.range(0.0, w as f64) as f32;
        let y = rng.range(0.0, h as f64) as f32;
        let d = rng.rangef(snow.size_px[0], snow.size_px[1].max(snow.size_px[0]));
        let b = snow.brightness * rng.rangef(0.4, 1.0);
        let blurred = rng.chance(snow.blurred_fraction as f64);
        let (reach, sigma, peak) = if blurred {
            let s = 0.6 * d + 0.8;
            (3.0 * s, s, 0.5 * b)
        } else {
            (0.5 * d + 1.0, 0.0, b)
        };
        let x0 = (x - reach).floor().max(0.0) as usize;
        let y0 = (y - reach).floor().max(0.0) as usize;
        let x1 = ((x + reach).ceil() as usize).min(w - 1);
        let y1 = ((y + reach).ceil() as usize).min(h - 1);
        for yy in y0..=y1 {
            for xx in x0..=x1 {
                let (dx, dy) = (xx as f32 - x, yy as f32 - y);
                let r2 = dx * dx + dy * dy;
                let v = if blurred {
                    peak * fast_exp(-0.5 * r2 / (sigma * sigma))
                } else {
                    peak * (0.5 * d + 0.5 - r2.sqrt()).clamp(0.0, 1.0)
                };
                let i = yy * w + xx;
                for (p, t) in img.planes.iter_mut().zip(tint) {
                    p[i] += v * t;
                }
            }
        }
    }
}

/// Adds sensor noise: to each linear value v (clamped at 0 for the variance)
/// a near-Gaussian sample (`rng::hash_gauss`, from a hash of the seed,
/// channel, row and column) times `√(read² + shot·v)`.
pub fn add_noise(read: f32, shot: f32, seed: u64, img: &mut LinearRgb) {
    let w = img.width;
    let r2 = read * read;
    for (c, p) in img.planes.iter_mut().enumerate() {
        let hc = hash32(seed as u32 ^ hash32((seed >> 32) as u32 ^ (c as u32).wrapping_mul(0x68E3_1DA4)));
        for (y, row) in p.chunks_exact_mut(w).enumerate() {
            let hb = hash32(y as u32 ^ hc);
            for (x, v) in row.iter_mut().enumerate() {
                let g = super::rng::hash_gauss(hash32((x as u32).wrapping_mul(0x632B_E5AB) ^ hb));
                let sd = (r2 + shot * v.max(0.0)).sqrt();
                *v += g * sd;
            }
        }
    }
}

/// Encodes `frame` (RGB8, packed) as JPEG at `quality` into `buf` and decodes
/// it back into `frame`. Returns false, leaving `frame` unchanged, if either
/// step fails (it does not for frames this crate makes).
pub(crate) fn jpeg_roundtrip(frame: &mut FrameBuf, quality: u8, buf: &mut Vec<u8>) -> bool {
    buf.clear();
    let (w, h) = (frame.meta.width, frame.meta.height);
    let mut enc = JpegEncoder::new_with_quality(&mut *buf, quality.clamp(1, 100));
    if enc.encode(&frame.data, w, h, ExtendedColorType::Rgb8).is_err() {
        return false;
    }
    let Ok(dec) = JpegDecoder::new(std::io::Cursor::new(&buf[..])) else {
        return false;
    };
    if dec.dimensions() != (w, h) || dec.total_bytes() != frame.data.len() as u64 {
        return false;
    }
    dec.read_image(&mut frame.data).is_ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lut_is_monotone_and_spans_the_range() {
        let l = SrgbLut::new();
        assert_eq!(l.0[0], 0);
        assert_eq!(l.0[LUT_N - 1], 255);
        assert!(l.0.windows(2).all(|p| p[0] <= p[1]));
        // Mid grey: linear 0.18 → sRGB ≈ 118.
        let mut img = LinearRgb::new(1, 1);
        for p in &mut img.planes {
            p[0] = 0.18;
        }
        let mut f = FrameBuf::new(1, 1, pipetrack_common::PixelFormat::Rgb8);
        encode_srgb(&img, 1.0, &l, &mut Vec::new(), &mut f);
        assert!((f.data[0] as i32 - 118).abs() <= 1, "{}", f.data[0]);
    }

    #[test]
    fn jpeg_roundtrip_keeps_size_and_approximates() {
        let (w, h) = (64u32, 48u32);
        let data: Vec<u8> = (0..w * h * 3).map(|i| ((i / 3) % 200) as u8).collect();
        let mut f = FrameBuf::from_vec(w, h, pipetrack_common::PixelFormat::Rgb8, data.clone()).unwrap();
        let mut buf = Vec::new();
        assert!(jpeg_roundtrip(&mut f, 90, &mut buf));
        assert_eq!(f.data.len(), data.len());
        let mad: f64 = f
            .data
            .iter()
            .zip(&data)
            .map(|(a, b)| (*a as f64 - *b as f64).abs())
            .sum::<f64>()
            / data.len() as f64;
        assert!(mad < 12.0, "{mad}");
        assert_ne!(f.data, data);
    }
}
