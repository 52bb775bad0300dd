//! 3×3 binary/gray morphology, equal to OpenCV's `cv2.erode` / `cv2.dilate`
//! with `np.ones((3, 3), np.uint8)`, one iteration, default border.
//!
//! OpenCV's default border for erosion and dilation is a constant that never
//! wins (255 for the minimum, 0 for the maximum), so pixels outside the image
//! are simply ignored: an edge pixel is the minimum (maximum) of its 2×2, 2×3
//! or 3×2 neighbourhood inside the image. The result of a min/max filter is
//! unique, so "equal" is exact.
//!
//! The 3×3 minimum is computed separably: the minimum of the rows above, at
//! and below, then the minimum of three neighbouring columns of that, through
//! a stack block of at most 1024 columns; no heap memory is used beyond the
//! output.

use crate::Plane;

/// Columns per block of the separable pass (stack buffer size).
const BLOCK: usize = 1024;

/// The minimum (`MIN = true`) or maximum of two values.
#[inline(always)]
fn pick<const MIN: bool>(a: u8, b: u8) -> u8 {
    if MIN {
        a.min(b)
    } else {
        a.max(b)
    }
}

/// 3×3 minimum or maximum filter, outside pixels ignored.
fn morph3x3<const MIN: bool>(src: &Plane, dst: &mut Plane) {
    let (w, h) = (src.width(), src.height());
    dst.reset(w, h);
    if w == 0 || h == 0 {
        return;
    }
    // t[1..=n]: vertical extreme of columns x0..x1 of a block; t[0], t[n+1]:
    // of the neighbouring columns, or a copy of the edge column at the image
    // border (again neutral). Every element read is written first.
    let mut t = [0u8; BLOCK + 2];
    for (y, drow) in dst.data_mut().chunks_exact_mut(w).enumerate() {
        // Outside rows are ignored: repeating the edge row is the same thing
        // for a minimum or maximum.
        let up = src.row(y.saturating_sub(1));
        let mid = src.row(y);
        let down = src.row((y + 1).min(h - 1));
        let mut x0 = 0;
        while x0 < w {
            let x1 = (x0 + BLOCK).min(w);
            let n = x1 - x0;
            let col = |x: usize| pick::<MIN>(pick::<MIN>(up[x], mid[x]), down[x]);
            for (((o, &a), &b), &c) in t[1..=n]
                .iter_mut()
                .zip(&up[x0..x1])
                .zip(&mid[x0..x1])
                .zip(&down[x0..x1])
            {
                *o = pick::<MIN>(pick::<MIN>(a, b), c);
            }
            t[0] = if x0 == 0 { t[1] } else { col(x0 - 1) };
            t[n + 1] = if x1 == w { t[n] } else { col(x1) };
            let tb = &t[..n + 2];
            for (((o, &a), &b), &c) in drow[x0..x1].iter_mut().zip(tb).zip(&tb[1..]).zip(&tb[2..]) {
                *o = pick::<MIN>(pick::<MIN>(a, b), c);
            }
            x0 = x1;
        }
    }
}

/// Erosion with a 3×3 square: `dst(x, y)` is the minimum of `src` over the
/// 3×3 neighbourhood of `(x, y)` that lies inside the image, like
/// `cv2.erode(src, np.ones((3, 3), np.uint8))`.
///
/// `dst` is reset to the size of `src`; every pixel is written.
pub fn erode3x3(src: &Plane, dst: &mut Plane) {
    morph3x3::<true>(src, dst);
}

/// Dilation with a 3×3 square: `dst(x, y)` is the maximum of `src` over the
/// 3×3 neighbourhood of `(x, y)` that lies inside the image, like
/// `cv2.dilate(src, np.ones((3, 3), np.uint8))`.
///
/// `dst` is reset to the size of `src`; every pixel is written.
pub fn dilate3x3(src: &Plane, dst: &mut Plane) {
    morph3x3::<false>(src, dst);
}

/// Opening with a 3×3 square: [`erode3x3`] into `scratch`, then
/// [`dilate3x3`] of that into `dst`, like `cv2.dilate(cv2.erode(src, k), k)`
/// (which is also `cv2.morphologyEx(src, cv2.MORPH_OPEN, k)`).
///
/// `scratch` holds the eroded plane afterwards; keep it between calls so
/// nothing is allocated.
pub fn open3x3(src: &Plane, dst: &mut Plane, scratch: &mut Plane) {
    erode3x3(src, scratch);
    dilate3x3(scratch, dst);
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Straightforward 3×3 minimum/maximum over the pixels inside the image.
    fn naive(src: &Plane, min: bool) -> Plane {
        let (w, h) = (src.width(), src.height());
        let mut out = Plane::new(w, h);
        for y in 0..h {
            for x in 0..w {
                let mut v = if min { 255u8 } else { 0 };
                for yy in y.saturating_sub(1)..=(y + 1).min(h - 1) {
                    for xx in x.saturating_sub(1)..=(x + 1).min(w - 1) {
                        v = if min {
                            v.min(src.get(xx, yy))
                        } else {
                            v.max(src.get(xx, yy))
                        };
                    }
                }
                out.data_mut()[y * w + x] = v;
            }
        }
        out
    }

    #[test]
    fn matches_naive_across_block_boundaries_and_tiny_sizes() {
        let mut seed = 12345u32;
        for &(w, h) in &[
            (1, 1),
            (1, 4),
            (4, 1),
            (2, 2),
            (3, 5),
            (BLOCK + 3, 3),
            (2 * BLOCK, 2),
            (37, 23),
        ] {
            let data: Vec<u8> = (0..w * h)
                .map(|_| {
                    seed = seed.wrapping_mul(1_103_515_245).wrapping_add(12345);
                    (seed >> 16) as u8
                })
                .collect();
            let p = Plane::from_vec(w, h, data).unwrap();
            let mut d = Plane::default();
            erode3x3(&p, &mut d);
            assert_eq!(d, naive(&p, true), "erode {w}x{h}");
            dilate3x3(&p, &mut d);
            assert_eq!(d, naive(&p, false), "dilate {w}x{h}");
        }
    }
}
