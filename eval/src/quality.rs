//! Objective image quality against a reference image: PSNR and SSIM of
//! 8-bit gray planes, and the synthetic frames with their noise-free
//! renderings and pipe masks that `pipetrack bench filters` / `thresholds`
//! score against.
//!
//! * [`psnr`]: `10·log10(255² / MSE)` dB over all pixels; `+∞` for
//!   identical planes.
//! * [`Ssim`]: the structural similarity of Wang, Bovik, Sheikh and
//!   Simoncelli (IEEE TIP 13(4), 2004) as in the authors' reference code:
//!   an 11×11 circular-symmetric Gaussian window with σ = 1.5 (weights
//!   `exp(−(i² + j²) / (2·1.5²))`, `|i|, |j| ≤ 5`, normalised to sum 1),
//!   `C1 = (0.01·255)²`, `C2 = (0.03·255)²`, local statistics
//!   `μ = w∗x`, `σx² = w∗x² − μx²`, `σxy = w∗(xy) − μx·μy` (population
//!   form), and the mean of the SSIM map over the windows that lie wholly
//!   inside the image (MATLAB `filter2(…, 'valid')`; no down-sampling).
//!   The same numbers as scikit-image's `structural_similarity(a, b,
//!   gaussian_weights=True, sigma=1.5, use_sample_covariance=False,
//!   data_range=255)` (checked in the tests to 1e-5).
//!
//! The window filtering runs in `f32` (separable, 11 taps each way, row
//! slices the compiler vectorises); the map is summed in `f64`.

use pipetrack_capture::synth;
use pipetrack_common::FrameBuf;
use pipetrack_vision::Plane;

use crate::synthetic::{scene_group, CaseTruth};

/// Mean squared difference of two planes of the same size (0 for empty
/// planes).
///
/// # Panics
/// When the sizes differ.
pub fn mse(a: &Plane, b: &Plane) -> f64 {
    assert_eq!(
        (a.width(), a.height()),
        (b.width(), b.height()),
        "mse: plane sizes differ"
    );
    if a.data().is_empty() {
        return 0.0;
    }
    let mut total = 0u64;
    for (ra, rb) in a.data().chunks(4096).zip(b.data().chunks(4096)) {
        // Per chunk in u32 (at most 4096 · 255²), then u64.
        let s: u32 = ra.iter().zip(rb).map(|(&x, &y)| u32::from(x.abs_diff(y)).pow(2)).sum();
        total += u64::from(s);
    }
    total as f64 / a.data().len() as f64
}

/// Peak signal-to-noise ratio of `a` against the reference `b`, dB:
/// `10·log10(255² / mse(a, b))`, `f64::INFINITY` when they are identical.
///
/// # Panics
/// When the sizes differ.
pub fn psnr(a: &Plane, b: &Plane) -> f64 {
    let m = mse(a, b);
    if m == 0.0 {
        f64::INFINITY
    } else {
        10.0 * (255.0f64 * 255.0 / m).log10()
    }
}

/// Side of the SSIM window, pixels.
pub const SSIM_WINDOW: usize = 11;
/// Standard deviation of the SSIM window's Gaussian, pixels.
pub const SSIM_SIGMA: f64 = 1.5;

/// SSIM with reusable buffers (module documentation for the definition).
/// Keep one and call [`Ssim::compute`] for every pair: after the first
/// pair of a given size nothing is allocated.
#[derive(Clone, Debug, Default)]
pub struct Ssim {
    /// The five input maps of one row: x, y, x², y², xy.
    maps: Vec<f32>,
    /// Ring of the last 11 horizontally filtered rows of the five maps.
    ring: Vec<f32>,
    /// The vertically filtered five maps of one output row.
    stats: Vec<f32>,
}

/// The 1-D window: 11 taps `exp(−i²/(2σ²))`, normalised to sum 1 (the 2-D
/// window is its outer product).
fn window() -> [f32; SSIM_WINDOW] {
    let r = (SSIM_WINDOW / 2) as i32;
    let raw: Vec<f64> = (-r..=r)
        .map(|i| (-f64::from(i * i) / (2.0 * SSIM_SIGMA * SSIM_SIGMA)).exp())
        .collect();
    let sum: f64 = raw.iter().sum();
    std::array::from_fn(|i| (raw[i] / sum) as f32)
}

impl Ssim {
    /// Mean SSIM of `a` against `b` (symmetric), in `[-1, 1]`; NaN when the
    /// planes are smaller than the 11×11 window in either direction.
    ///
    /// # Panics
    /// When the sizes differ.
    pub fn compute(&mut self, a: &Plane, b: &Plane) -> f64 {
        assert_eq!(
            (a.width(), a.height()),
            (b.width(), b.height()),
            "ssim: plane sizes differ"
        );
        let (w, h) = (a.width(), a.height());
        if w < SSIM_WINDOW || h < SSIM_WINDOW {
            return f64::NAN;
        }
        let g = window();
        let ow = w - (SSIM_WINDOW - 1);
        let oh = h - (SSIM_WINDOW - 1);
        self.maps.resize(5 * w, 0.0);
        self.ring.resize(SSIM_WINDOW * 5 * ow, 0.0);
        self.stats.resize(5 * ow, 0.0);
        let c1 = (0.01f32 * 255.0).powi(2);
        let c2 = (0.03f32 * 255.0).powi(2);
        let mut total = 0.0f64;
        for y in 0..h {
            // The five maps of source row y, filtered horizontally into the ring.
            {
                let (mx, rest) = self.maps.split_at_mut(w);
                let (my, rest) = rest.split_at_mut(w);
                let (mxx, rest) = rest.split_at_mut(w);
                let (myy, mxy) = rest.split_at_mut(w);
                for (((((&pa, &pb), x), yv), (xx, yy)), xy) in a
                    .row(y)
                    .iter()
                    .zip(b.row(y))
                    .zip(mx.iter_mut())
                    .zip(my.iter_mut())
                    .zip(mxx.iter_mut().zip(myy.iter_mut()))
                    .zip(mxy.iter_mut())
                {
                    let (fa, fb) = (f32::from(pa), f32::from(pb));
                    *x = fa;
                    *yv = fb;
                    *xx = fa * fa;
                    *yy = fb * fb;
                    *xy = fa * fb;
                }
            }
            let slot = &mut self.ring[(y % SSIM_WINDOW) * 5 * ow..][..5 * ow];
            for (m, out) in self.maps.chunks_exact(w).zip(slot.chunks_exact_mut(ow)) {
                out.fill(0.0);
                for (k, &gk) in g.iter().enumerate() {
                    for (o, &v) in out.iter_mut().zip(&m[k..k + ow]) {
                        *o += gk * v;
                    }
                }
            }
            if y + 1 < SSIM_WINDOW {
                continue;
            }
            // Output row y − 10: the ring holds source rows y − 10 ..= y.
            let top = y + 1 - SSIM_WINDOW;
            self.stats.fill(0.0);
            for (k, &gk) in g.iter().enumerate() {
                let src = &self.ring[((top + k) % SSIM_WINDOW) * 5 * ow..][..5 * ow];
                for (s, &v) in self.stats.iter_mut().zip(src) {
                    *s += gk * v;
                }
            }
            let (mu_x, rest) = self.stats.split_at(ow);
            let (mu_y, rest) = rest.split_at(ow);
            let (e_xx, rest) = rest.split_at(ow);
            let (e_yy, e_xy) = rest.split_at(ow);
            let mut row_sum = 0.0f32;
            for ((((&mx, &my), &xx), &yy), &xy) in mu_x.iter().zip(mu_y).zip(e_xx).zip(e_yy).zip(e_xy) {
                let (vx, vy, cxy) = (xx - mx * mx, yy - my * my, xy - mx * my);
                let num = (2.0 * mx * my + c1) * (2.0 * cxy + c2);
                let den = (mx * mx + my * my + c1) * (vx + vy + c2);
                row_sum += num / den;
            }
            total += f64::from(row_sum);
        }
        total / (ow * oh) as f64
    }
}

/// SSIM of `a` against `b` with fresh buffers (see [`Ssim::compute`]).
pub fn ssim(a: &Plane, b: &Plane) -> f64 {
    Ssim::default().compute(a, b)
}

/// One synthetic frame with everything the quality benches score against.
#[derive(Clone, Debug)]
pub struct QualityCase {
    /// `synthNNNN`, as in [`crate::synthetic::synthetic_cases`].
    pub name: String,
    /// The degraded camera frame (RGB8).
    pub frame: FrameBuf,
    /// The same scene without sensor noise, snow and JPEG (RGB8).
    pub clean: FrameBuf,
    /// 1 where the visible pipe is, row-major.
    pub mask: Vec<u8>,
    /// The pipe's angle and offset, and the "level/floor" group.
    pub truth: CaseTruth,
}

/// The standard synthetic set (`n` frames from `seed`, the same frames and
/// names as [`crate::synthetic::synthetic_cases`]), rendered lazily with
/// their clean versions and pipe masks.
pub fn quality_cases(n: usize, seed: u64) -> impl Iterator<Item = QualityCase> {
    let specs = synth::standard_set(n, seed);
    let mut out: Option<synth::SynthFrame> = None;
    specs.into_iter().enumerate().map(move |(i, spec)| {
        let sf = out.get_or_insert_with(|| synth::SynthFrame::new(spec.width, spec.height));
        synth::render(&spec, sf);
        let t = &sf.truth;
        QualityCase {
            name: format!("synth{i:04}"),
            frame: sf.frame.clone(),
            clean: sf.clean.clone(),
            mask: sf.mask.clone(),
            truth: CaseTruth {
                pipe: t.pipe_present.then_some((t.angle_deg, Some(t.offset_px))),
                group: scene_group(&spec),
                shape: None,
            },
        }
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Integer test images that the Python check reproduces exactly.
    fn img(w: usize, h: usize, kind: u32) -> Plane {
        let mut p = Plane::new(w, h);
        for y in 0..h as i64 {
            for x in 0..w as i64 {
                let a = ((x * x + 3 * y * y) / 7 + 5 * x) % 256;
                let v = match kind {
                    0 => a,
                    1 => (a + (x * 31 + y * 17) % 81 - 40).clamp(0, 255),
                    _ => (a / 32) * 32 + 16,
                };
                p.data_mut()[y as usize * w + x as usize] = v as u8;
            }
        }
        p
    }

    /// Values printed by scikit-image 0.26.0 for the same images:
    /// `structural_similarity(a, b, gaussian_weights=True, sigma=1.5,
    /// use_sample_covariance=False, data_range=255)` and
    /// `peak_signal_noise_ratio(a, b, data_range=255)`.
    #[test]
    fn matches_scikit_image() {
        let cases = [
            (64, 48, 1, 0.8753721463748092, 21.107423992239806),
            (64, 48, 2, 0.9742896684440786, 28.8171983911933),
            (37, 23, 1, 0.7195675781289611, 21.074688751735028),
            (37, 23, 2, 0.9323312627806952, 28.81003836966166),
            (11, 11, 1, 0.36043433799867697, 21.209183338793697),
            (11, 11, 2, 0.7835636688988155, 28.62281155668947),
        ];
        let mut s = Ssim::default();
        for (w, h, kind, want_ssim, want_psnr) in cases {
            let (a, b) = (img(w, h, 0), img(w, h, kind));
            let got = s.compute(&a, &b);
            assert!(
                (got - want_ssim).abs() < 1e-5,
                "{w}x{h} kind {kind}: ssim {got} vs {want_ssim}"
            );
            let p = psnr(&a, &b);
            assert!(
                (p - want_psnr).abs() < 1e-9,
                "{w}x{h} kind {kind}: psnr {p} vs {want_psnr}"
            );
        }
    }

    #[test]
    fn identical_planes_are_perfect() {
        let a = img(40, 30, 0);
        assert_eq!(psnr(&a, &a), f64::INFINITY);
        assert!((ssim(&a, &a) - 1.0).abs() < 1e-6);
        assert!(ssim(&img(10, 30, 0), &img(10, 30, 1)).is_nan());
    }

    #[test]
    fn psnr_of_a_constant_offset() {
        let a = Plane::from_vec(8, 8, vec![100; 64]).unwrap();
        let b = Plane::from_vec(8, 8, vec![110; 64]).unwrap();
        // MSE 100: 10·log10(65025 / 100).
        assert!((psnr(&a, &b) - 10.0 * (650.25f64).log10()).abs() < 1e-12);
    }

    #[test]
    fn ssim_is_symmetric_and_drops_with_distortion() {
        let a = img(64, 48, 0);
        let (b1, b2) = (img(64, 48, 1), img(64, 48, 2));
        let mut s = Ssim::default();
        assert!((s.compute(&a, &b1) - s.compute(&b1, &a)).abs() < 1e-6);
        assert!(s.compute(&a, &b1) < s.compute(&a, &b2));
    }
}
