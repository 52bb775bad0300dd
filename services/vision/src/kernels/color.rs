//! Colour to gray conversion, bit-exact with OpenCV 5.1's
//! `cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)` (and `COLOR_RGB2GRAY`) for 8-bit
//! pixels.
//!
//! OpenCV 5.1 converts 8-bit colour to gray in 15-bit fixed point:
//!
//! ```text
//! Y = (3735·B + 19235·G + 9798·R + 2^14) >> 15
//! ```
//!
//! (the weights 0.114, 0.587, 0.299 scaled by 2^15 and adjusted so they sum
//! to exactly 2^15; rounding is half up). This formula was checked against
//! the installed OpenCV on all 2^24 colours (no difference); the older 14-bit
//! weights (1868, 9617, 4899) differ on 43 864 of them.

use pipetrack_common::{Frame, PixelFormat};

use crate::Plane;

/// Fixed-point weight of blue (of 2^15).
pub const GRAY_WEIGHT_B: u32 = 3735;
/// Fixed-point weight of green (of 2^15).
pub const GRAY_WEIGHT_G: u32 = 19235;
/// Fixed-point weight of red (of 2^15).
pub const GRAY_WEIGHT_R: u32 = 9798;
/// Fractional bits of the weights.
pub const GRAY_SHIFT: u32 = 15;

/// Converts an interleaved 8-bit image to gray.
///
/// * `src`: the pixels; row `y` starts at byte `y * stride` and holds
///   `width * format.bytes_per_pixel()` bytes (padding after it is ignored).
/// * `width`, `height`: size in pixels; `stride`: bytes from one row to the
///   next.
/// * `format`: [`PixelFormat::Bgr8`] and [`PixelFormat::Rgb8`] are converted
///   with `Y = (3735·B + 19235·G + 9798·R + 16384) >> 15` (the module doc
///   says why these numbers); [`PixelFormat::Gray8`] is copied unchanged.
/// * `dst`: reset to `width`×`height`; every pixel is written.
///
/// # Panics
/// When `stride` is smaller than a row or `src` is shorter than
/// `stride * (height - 1) + row bytes`.
pub fn to_gray(src: &[u8], width: usize, height: usize, stride: usize, format: PixelFormat, dst: &mut Plane) {
    let row_bytes = width * format.bytes_per_pixel();
    dst.reset(width, height);
    if width == 0 || height == 0 {
        return;
    }
    assert!(
        stride >= row_bytes,
        "stride {stride} is smaller than a row ({row_bytes} bytes)"
    );
    let needed = stride * (height - 1) + row_bytes;
    assert!(src.len() >= needed, "image needs {needed} bytes, got {}", src.len());
    let rows = dst.data_mut().chunks_exact_mut(width);
    for (y, drow) in rows.enumerate() {
        let srow = &src[y * stride..y * stride + row_bytes];
        // Weights in the order the bytes come in, as constants so the
        // compiler can use 16-bit multiply-add instructions.
        match format {
            PixelFormat::Bgr8 => gray_row::<GRAY_WEIGHT_B, GRAY_WEIGHT_R>(srow, drow),
            PixelFormat::Rgb8 => gray_row::<GRAY_WEIGHT_R, GRAY_WEIGHT_B>(srow, drow),
            PixelFormat::Gray8 => drow.copy_from_slice(srow),
        }
    }
}

/// One row of three-byte pixels to gray; `W0`/`W2` weigh the first/last byte
/// of each pixel, the middle one (green) weighs [`GRAY_WEIGHT_G`].
#[inline]
fn gray_row<const W0: u32, const W2: u32>(src: &[u8], dst: &mut [u8]) {
    for (d, px) in dst.iter_mut().zip(src.chunks_exact(3)) {
        let y = u32::from(px[0]) * W0 + u32::from(px[1]) * GRAY_WEIGHT_G + u32::from(px[2]) * W2;
        *d = ((y + (1 << (GRAY_SHIFT - 1))) >> GRAY_SHIFT) as u8;
    }
}

/// [`to_gray`] of a camera frame (its width, height, stride and format).
pub fn to_gray_frame(frame: &Frame, dst: &mut Plane) {
    let m = frame.meta();
    to_gray(
        frame.data(),
        frame.width(),
        frame.height(),
        m.stride as usize,
        m.format,
        dst,
    );
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_sum_to_one() {
        assert_eq!(GRAY_WEIGHT_B + GRAY_WEIGHT_G + GRAY_WEIGHT_R, 1 << GRAY_SHIFT);
    }

    #[test]
    fn rgb_is_bgr_with_channels_swapped_and_stride_is_honoured() {
        // 3×2 image with 2 bytes of padding per row.
        let bgr: Vec<u8> = vec![
            10, 20, 30, 200, 100, 50, 255, 255, 255, 9, 9, //
            0, 0, 0, 1, 2, 3, 128, 64, 32, 9, 9,
        ];
        let mut rgb = bgr.clone();
        for row in rgb.chunks_exact_mut(11) {
            for px in row[..9].chunks_exact_mut(3) {
                px.swap(0, 2);
            }
        }
        let (mut a, mut b) = (Plane::default(), Plane::default());
        to_gray(&bgr, 3, 2, 11, PixelFormat::Bgr8, &mut a);
        to_gray(&rgb, 3, 2, 11, PixelFormat::Rgb8, &mut b);
        assert_eq!(a, b);
        assert_eq!(a.get(2, 0), 255);
        assert_eq!(a.get(0, 1), 0);
        // (3735·10 + 19235·20 + 9798·30 + 16384) >> 15 = 22
        assert_eq!(a.get(0, 0), 22);
    }

    #[test]
    fn gray_is_copied() {
        let g = vec![1u8, 2, 3, 0, 4, 5, 6, 0];
        let mut d = Plane::default();
        to_gray(&g, 3, 2, 4, PixelFormat::Gray8, &mut d);
        assert_eq!(d.data(), &[1, 2, 3, 4, 5, 6]);
    }
}
