//! Histograms, Otsu's threshold and binarisation of 8-bit planes.
//!
//! * [`histogram`] / [`histogram_rows`]: the one pixel-counting routine of the
//!   crate; [`crate::kernels::contrast`] (histogram equalisation, CLAHE tiles)
//!   and [`otsu_threshold`] all count through it.
//! * [`otsu_threshold`]: the threshold value `cv2.threshold(img, 0, 255,
//!   cv2.THRESH_BINARY + cv2.THRESH_OTSU)` returns, bit for bit (same `f64`
//!   operations in the same order, same tie-breaking).
//! * [`binarize`]: `cv2.threshold(img, t, 255, cv2.THRESH_BINARY)`.

use crate::Plane;

/// Counts the pixels of several rows (or any slices) into one 256-bin
/// histogram: bin `v` is the number of bytes equal to `v`.
///
/// `rows`: the slices to count, e.g. every row of a tile. The counting loop
/// spreads consecutive pixels over eight sub-histograms, so that runs of
/// equal pixels (common in smooth images) do not wait on one counter's
/// previous increment, and adds them up once at the end.
pub fn histogram_rows<'a, I>(rows: I) -> [u32; 256]
where
    I: IntoIterator<Item = &'a [u8]>,
{
    const SUB: usize = 8;
    let mut sub = [[0u32; 256]; SUB];
    for row in rows {
        let chunks = row.chunks_exact(SUB);
        let rest = chunks.remainder();
        for c in chunks {
            // One 8-byte load, one increment in each sub-histogram.
            let v = u64::from_le_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]);
            for (j, h) in sub.iter_mut().enumerate() {
                h[((v >> (8 * j)) & 0xff) as usize] += 1;
            }
        }
        for &p in rest {
            sub[0][p as usize] += 1;
        }
    }
    let mut hist = [0u32; 256];
    for h in &sub {
        for (t, &c) in hist.iter_mut().zip(h) {
            *t += c;
        }
    }
    hist
}

/// The 256-bin histogram of a plane: bin `v` is the number of pixels equal
/// to `v` (what `cv2.calcHist([img], [0], None, [256], [0, 256])` counts).
pub fn histogram(src: &Plane) -> [u32; 256] {
    histogram_rows(std::iter::once(src.data()))
}

/// Otsu's threshold of a histogram, computed exactly as OpenCV 5.1's
/// `getThreshVal_Otsu` does for 8-bit images.
///
/// With `N` the pixel count (sum of the bins), `p_i = h[i] / N` and
/// `mu = Σ i·h[i] / N` (all `f64`), the candidates `t = 0..=255` are visited
/// in order, keeping the class-0 weight `q1 = Σ_{i≤t} p_i` and mean `mu1`;
/// a candidate is skipped while `min(q1, 1−q1) < f32::EPSILON` or
/// `max(q1, 1−q1) > 1 − f32::EPSILON`; otherwise its between-class variance
/// `q1·q2·(mu1−mu2)²` is compared with the best so far. Ties: the first
/// (smallest) `t` reaching the maximum wins (strict `>`). Result: that `t`,
/// or 0 when no candidate has a positive variance (a constant or empty
/// image). Pixels are "foreground" when `> t` (see [`binarize`]).
pub fn otsu_threshold_from_histogram(hist: &[u32; 256]) -> u8 {
    let total: u64 = hist.iter().map(|&h| u64::from(h)).sum();
    if total == 0 {
        return 0;
    }
    let scale = 1.0 / total as f64;
    let mut mu = 0.0f64;
    for (i, &h) in hist.iter().enumerate() {
        mu += i as f64 * f64::from(h);
    }
    mu *= scale;
    let eps = f64::from(f32::EPSILON);
    let (mut mu1, mut q1) = (0.0f64, 0.0f64);
    let (mut max_sigma, mut max_val) = (0.0f64, 0u8);
    for (i, &h) in hist.iter().enumerate() {
        let p_i = f64::from(h) * scale;
        mu1 *= q1;
        q1 += p_i;
        let q2 = 1.0 - q1;
        if q1.min(q2) < eps || q1.max(q2) > 1.0 - eps {
            continue;
        }
        mu1 = (mu1 + i as f64 * p_i) / q1;
        let mu2 = (mu - q1 * mu1) / q2;
        let sigma = q1 * q2 * (mu1 - mu2) * (mu1 - mu2);
        if sigma > max_sigma {
            max_sigma = sigma;
            max_val = i as u8;
        }
    }
    max_val
}

/// Otsu's threshold of a plane: the value `t` that
/// `cv2.threshold(img, 0, 255, cv2.THRESH_BINARY + cv2.THRESH_OTSU)` returns
/// (as `u8`); see [`otsu_threshold_from_histogram`] for the exact rule.
/// An empty plane gives 0.
pub fn otsu_threshold(src: &Plane) -> u8 {
    otsu_threshold_from_histogram(&histogram(src))
}

/// Binary threshold: `dst = 255` where `src > thresh`, else `0`
/// (`cv2.threshold(img, thresh, 255, cv2.THRESH_BINARY)`).
///
/// `dst` is reset to the size of `src`; every pixel is written.
pub fn binarize(src: &Plane, thresh: u8, dst: &mut Plane) {
    dst.reset(src.width(), src.height());
    for (d, &s) in dst.data_mut().iter_mut().zip(src.data()) {
        // 0 or 255 without a branch: the comparison's 0/1 times 255.
        *d = u8::from(s > thresh).wrapping_neg();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn histogram_counts_every_pixel_once() {
        let data: Vec<u8> = (0..1003u32).map(|i| (i * 7 % 251) as u8).collect();
        let p = Plane::from_vec(17, 59, data.clone()).unwrap();
        let h = histogram(&p);
        let mut naive = [0u32; 256];
        for &v in &data {
            naive[v as usize] += 1;
        }
        assert_eq!(h, naive);
        assert_eq!(h.iter().sum::<u32>(), 1003);
    }

    #[test]
    fn histogram_rows_of_subrectangle() {
        let p = Plane::from_vec(4, 3, (0..12).collect()).unwrap();
        let h = histogram_rows((1..3).map(|y| &p.row(y)[1..3]));
        let expect: Vec<usize> = vec![5, 6, 9, 10];
        for (v, &c) in h.iter().enumerate() {
            assert_eq!(c, u32::from(expect.contains(&v)), "bin {v}");
        }
    }

    #[test]
    fn otsu_of_constant_and_empty_is_zero() {
        assert_eq!(otsu_threshold(&Plane::from_vec(3, 3, vec![77; 9]).unwrap()), 0);
        assert_eq!(otsu_threshold(&Plane::new(0, 0)), 0);
    }

    #[test]
    fn otsu_two_levels_splits_at_lower_level() {
        // Two levels 40 and 200: every t in 40..200 separates them with the
        // same variance; the first (40) wins.
        let mut d = vec![40u8; 50];
        d.extend(vec![200u8; 50]);
        let p = Plane::from_vec(10, 10, d).unwrap();
        assert_eq!(otsu_threshold(&p), 40);
    }

    #[test]
    fn binarize_is_strictly_greater() {
        let p = Plane::from_vec(4, 1, vec![9, 10, 11, 255]).unwrap();
        let mut d = Plane::default();
        binarize(&p, 10, &mut d);
        assert_eq!(d.data(), &[0, 0, 255, 255]);
    }
}
