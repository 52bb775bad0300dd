//! Camera pixel formats → RGB8, written once into a caller buffer (the
//! loaned shared-memory sample), rows `dst_stride` bytes apart.
//!
//! All functions check their sizes first and return [`ConvertError`]
//! instead of panicking; the inner loops run over whole row slices
//! (`chunks_exact`) so they vectorise and carry no per-pixel bounds checks.

use std::fmt;

/// Why a conversion could not run.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum ConvertError {
    /// A buffer is shorter than the size and stride need.
    TooShort {
        /// Which buffer (`"source"`, `"destination"`).
        which: &'static str,
        /// Bytes needed.
        needed: usize,
        /// Bytes given.
        got: usize,
    },
    /// The width is unusable (zero, or odd for YUYV).
    Width(u32),
    /// A stride smaller than one row.
    Stride {
        /// Which buffer.
        which: &'static str,
        /// The stride.
        stride: usize,
        /// One row's bytes.
        row: usize,
    },
    /// The JPEG could not be decoded.
    Jpeg(String),
    /// The JPEG's size is not the negotiated one.
    JpegSize {
        /// Expected width × height.
        expected: (u32, u32),
        /// The JPEG's width × height.
        got: (u32, u32),
    },
}

impl fmt::Display for ConvertError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConvertError::TooShort { which, needed, got } => {
                write!(f, "{which} buffer too short: needs {needed} bytes, has {got}")
            }
            ConvertError::Width(w) => write!(f, "unusable width {w}"),
            ConvertError::Stride { which, stride, row } => {
                write!(f, "{which} stride {stride} is smaller than a row ({row} bytes)")
            }
            ConvertError::Jpeg(e) => write!(f, "cannot decode JPEG: {e}"),
            ConvertError::JpegSize { expected, got } => {
                write!(f, "JPEG is {}x{}, expected {}x{}", got.0, got.1, expected.0, expected.1)
            }
        }
    }
}

impl std::error::Error for ConvertError {}

/// Checks that `len` bytes hold `height` rows of `row` bytes `stride` apart.
fn check(which: &'static str, len: usize, row: usize, stride: usize, height: usize) -> Result<(), ConvertError> {
    if stride < row {
        return Err(ConvertError::Stride { which, stride, row });
    }
    let needed = if height == 0 { 0 } else { stride * (height - 1) + row };
    if len < needed {
        return Err(ConvertError::TooShort {
            which,
            needed,
            got: len,
        });
    }
    Ok(())
}

/// Fixed-point BT.601 limited-range coefficients, scaled by 256.
const KY: i32 = 298; // 255/219
const KRV: i32 = 409; // 1.402 · 255/224
const KGU: i32 = 100; // 0.344 · 255/224
const KGV: i32 = 208; // 0.714 · 255/224
const KBU: i32 = 516; // 1.772 · 255/224

#[inline(always)]
fn clamp_u8(v: i32) -> u8 {
    v.clamp(0, 255) as u8
}

/// YUYV 4:2:2 (V4L2 `YUYV`: bytes Y0 U Y1 V per pixel pair) → RGB8.
///
/// Per pixel, with C = Y − 16, D = U − 128, E = V − 128 (the pair's shared
/// U and V), BT.601 limited range in 8-bit fixed point:
/// R = (298C + 409E + 128) >> 8, G = (298C − 100D − 208E + 128) >> 8,
/// B = (298C + 516D + 128) >> 8, each clamped to 0..=255 (the shift is an
/// arithmetic shift, i.e. floor division by 256 after adding 128: round
/// half up). `width` must be even and non-zero; `src_stride` ≥ 2·width,
/// `dst_stride` ≥ 3·width.
pub fn yuyv_to_rgb8(
    src: &[u8],
    src_stride: usize,
    width: u32,
    height: u32,
    dst: &mut [u8],
    dst_stride: usize,
) -> Result<(), ConvertError> {
    if width == 0 || !width.is_multiple_of(2) {
        return Err(ConvertError::Width(width));
    }
    let (w, h) = (width as usize, height as usize);
    check("source", src.len(), 2 * w, src_stride, h)?;
    check("destination", dst.len(), 3 * w, dst_stride, h)?;
    for y in 0..h {
        let s = &src[y * src_stride..y * src_stride + 2 * w];
        let d = &mut dst[y * dst_stride..y * dst_stride + 3 * w];
        for (p, o) in s.chunks_exact(4).zip(d.chunks_exact_mut(6)) {
            let c0 = KY * (p[0] as i32 - 16);
            let c1 = KY * (p[2] as i32 - 16);
            let du = p[1] as i32 - 128;
            let dv = p[3] as i32 - 128;
            let r = KRV * dv + 128;
            let g = -KGU * du - KGV * dv + 128;
            let b = KBU * du + 128;
            o[0] = clamp_u8((c0 + r) >> 8);
            o[1] = clamp_u8((c0 + g) >> 8);
            o[2] = clamp_u8((c0 + b) >> 8);
            o[3] = clamp_u8((c1 + r) >> 8);
            o[4] = clamp_u8((c1 + g) >> 8);
            o[5] = clamp_u8((c1 + b) >> 8);
        }
    }
    Ok(())
}

/// One pixel of BT.601 limited-range Y′CbCr → RGB, the formula of
/// [`yuyv_to_rgb8`].
#[inline(always)]
fn yuv_pixel(y: u8, u: u8, v: u8, o: &mut [u8]) {
    let c = KY * (y as i32 - 16);
    let (du, dv) = (u as i32 - 128, v as i32 - 128);
    o[0] = clamp_u8((c + KRV * dv + 128) >> 8);
    o[1] = clamp_u8((c - KGU * du - KGV * dv + 128) >> 8);
    o[2] = clamp_u8((c + KBU * du + 128) >> 8);
}

/// Planar Y′CbCr 4:2:0 (I420: planes Y, U, V; each chroma plane
/// ⌈width/2⌉ × ⌈height/2⌉, packed) → RGB8, each 2×2 block of pixels using
/// its one chroma sample (no interpolation), the formula of
/// [`yuyv_to_rgb8`]. Any width ≥ 1 (an odd last column or row uses the
/// last chroma sample). `dst_stride` ≥ 3·width.
pub fn i420_to_rgb8(
    y: &[u8],
    u: &[u8],
    v: &[u8],
    width: u32,
    height: u32,
    dst: &mut [u8],
    dst_stride: usize,
) -> Result<(), ConvertError> {
    planar_to_rgb8([y, u, v], 1, width, height, dst, dst_stride)
}

/// Planar Y′CbCr 4:4:4 (planes Y, U, V, each width × height, packed) →
/// RGB8, the formula of [`yuyv_to_rgb8`]. `dst_stride` ≥ 3·width.
pub fn yuv444p_to_rgb8(
    y: &[u8],
    u: &[u8],
    v: &[u8],
    width: u32,
    height: u32,
    dst: &mut [u8],
    dst_stride: usize,
) -> Result<(), ConvertError> {
    planar_to_rgb8([y, u, v], 0, width, height, dst, dst_stride)
}

/// Planar Y′CbCr with chroma subsampled by 2^`shift` both ways (0: 4:4:4,
/// 1: 4:2:0) → RGB8.
fn planar_to_rgb8(
    [y, u, v]: [&[u8]; 3],
    shift: u32,
    width: u32,
    height: u32,
    dst: &mut [u8],
    dst_stride: usize,
) -> Result<(), ConvertError> {
    if width == 0 {
        return Err(ConvertError::Width(width));
    }
    let (w, h) = (width as usize, height as usize);
    let (cw, ch) = (w.div_ceil(1 << shift), h.div_ceil(1 << shift));
    check("luma", y.len(), w, w, h)?;
    check("chroma", u.len().min(v.len()), cw, cw, ch)?;
    check("destination", dst.len(), 3 * w, dst_stride, h)?;
    for row in 0..h {
        let c0 = (row >> shift) * cw;
        let (ys, us, vs) = (&y[row * w..row * w + w], &u[c0..c0 + cw], &v[c0..c0 + cw]);
        let d = &mut dst[row * dst_stride..row * dst_stride + 3 * w];
        for (x, (&yy, o)) in ys.iter().zip(d.chunks_exact_mut(3)).enumerate() {
            yuv_pixel(yy, us[x >> shift], vs[x >> shift], o);
        }
    }
    Ok(())
}

/// RGB24 (V4L2 `RGB3`) → RGB8: a row-by-row copy between strides.
pub fn rgb24_to_rgb8(
    src: &[u8],
    src_stride: usize,
    width: u32,
    height: u32,
    dst: &mut [u8],
    dst_stride: usize,
) -> Result<(), ConvertError> {
    if width == 0 {
        return Err(ConvertError::Width(width));
    }
    let (row, h) = (3 * width as usize, height as usize);
    check("source", src.len(), row, src_stride, h)?;
    check("destination", dst.len(), row, dst_stride, h)?;
    for y in 0..h {
        dst[y * dst_stride..y * dst_stride + row].copy_from_slice(&src[y * src_stride..y * src_stride + row]);
    }
    Ok(())
}

/// BGR24 (V4L2 `BGR3`) → RGB8: each pixel's first and third bytes swapped.
pub fn bgr24_to_rgb8(
    src: &[u8],
    src_stride: usize,
    width: u32,
    height: u32,
    dst: &mut [u8],
    dst_stride: usize,
) -> Result<(), ConvertError> {
    if width == 0 {
        return Err(ConvertError::Width(width));
    }
    let (row, h) = (3 * width as usize, height as usize);
    check("source", src.len(), row, src_stride, h)?;
    check("destination", dst.len(), row, dst_stride, h)?;
    for y in 0..h {
        let s = &src[y * src_stride..y * src_stride + row];
        let d = &mut dst[y * dst_stride..y * dst_stride + row];
        for (p, o) in s.chunks_exact(3).zip(d.chunks_exact_mut(3)) {
            o[0] = p[2];
            o[1] = p[1];
            o[2] = p[0];
        }
    }
    Ok(())
}

/// Gray8 → RGB8: each byte repeated three times.
pub fn gray8_to_rgb8(
    src: &[u8],
    src_stride: usize,
    width: u32,
    height: u32,
    dst: &mut [u8],
    dst_stride: usize,
) -> Result<(), ConvertError> {
    if width == 0 {
        return Err(ConvertError::Width(width));
    }
    let (w, h) = (width as usize, height as usize);
    check("source", src.len(), w, src_stride, h)?;
    check("destination", dst.len(), 3 * w, dst_stride, h)?;
    for y in 0..h {
        let s = &src[y * src_stride..y * src_stride + w];
        let d = &mut dst[y * dst_stride..y * dst_stride + 3 * w];
        for (&v, o) in s.iter().zip(d.chunks_exact_mut(3)) {
            o.fill(v);
        }
    }
    Ok(())
}

/// One MJPEG frame (V4L2 `MJPG`, a baseline JPEG) → RGB8.
///
/// The JPEG must be exactly `width`×`height`. A colour JPEG is decoded
/// straight into `dst` when `dst_stride` is 3·width; otherwise (padded rows,
/// or a grayscale JPEG, expanded as [`gray8_to_rgb8`]) it is decoded into
/// `scratch` (grown once, reused) and copied row by row.
///
/// Errors: undecodable data (never a panic), a size mismatch, short buffers.
pub fn mjpeg_to_rgb8(
    jpeg: &[u8],
    width: u32,
    height: u32,
    dst: &mut [u8],
    dst_stride: usize,
    scratch: &mut Vec<u8>,
) -> Result<(), ConvertError> {
    use image::ImageDecoder;
    if width == 0 {
        return Err(ConvertError::Width(width));
    }
    let (w, h) = (width as usize, height as usize);
    check("destination", dst.len(), 3 * w, dst_stride, h)?;
    let decoder = image::codecs::jpeg::JpegDecoder::new(std::io::Cursor::new(jpeg))
        .map_err(|e| ConvertError::Jpeg(e.to_string()))?;
    let got = decoder.dimensions();
    if got != (width, height) {
        return Err(ConvertError::JpegSize {
            expected: (width, height),
            got,
        });
    }
    match decoder.color_type() {
        image::ColorType::Rgb8 if dst_stride == 3 * w => decoder
            .read_image(&mut dst[..3 * w * h])
            .map_err(|e| ConvertError::Jpeg(e.to_string())),
        image::ColorType::Rgb8 => {
            scratch.resize(3 * w * h, 0);
            decoder
                .read_image(scratch)
                .map_err(|e| ConvertError::Jpeg(e.to_string()))?;
            rgb24_to_rgb8(scratch, 3 * w, width, height, dst, dst_stride)
        }
        image::ColorType::L8 => {
            scratch.resize(w * h, 0);
            decoder
                .read_image(scratch)
                .map_err(|e| ConvertError::Jpeg(e.to_string()))?;
            gray8_to_rgb8(scratch, w, width, height, dst, dst_stride)
        }
        other => Err(ConvertError::Jpeg(format!("unsupported JPEG colour type {other:?}"))),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The BT.601 limited-range formula in floating point.
    fn yuv_ref(y: u8, u: u8, v: u8) -> [f64; 3] {
        let c = (y as f64 - 16.0) * 255.0 / 219.0;
        let d = (u as f64 - 128.0) * 255.0 / 224.0;
        let e = (v as f64 - 128.0) * 255.0 / 224.0;
        [
            (c + 1.402 * e).clamp(0.0, 255.0),
            (c - 0.344136 * d - 0.714136 * e).clamp(0.0, 255.0),
            (c + 1.772 * d).clamp(0.0, 255.0),
        ]
    }

    #[test]
    fn yuyv_known_colours() {
        // Black, white, and the BT.601 red (Y 81, U 90, V 240).
        let src = [16, 128, 235, 128, 81, 90, 81, 240];
        let mut dst = [0u8; 12];
        // Two rows of one pixel pair each.
        yuyv_to_rgb8(&src, 4, 2, 2, &mut dst, 6).unwrap();
        assert_eq!(&dst[0..3], &[0, 0, 0]);
        assert_eq!(&dst[3..6], &[255, 255, 255]);
        assert!(dst[6] >= 253 && dst[7] <= 2 && dst[8] <= 2, "{:?}", &dst[6..9]);
    }

    #[test]
    fn yuyv_matches_the_float_formula_everywhere() {
        // Every Y with a grid of U, V: fixed point within 1 of the formula.
        let mut src = Vec::new();
        for y in 0..=255u8 {
            for u in (0..=255u8).step_by(15) {
                for v in (0..=255u8).step_by(15) {
                    src.extend_from_slice(&[y, u, y, v]);
                }
            }
        }
        let w = (src.len() / 2) as u32;
        let mut dst = vec![0u8; 3 * w as usize];
        let dst_len = dst.len();
        yuyv_to_rgb8(&src, src.len(), w, 1, &mut dst, dst_len).unwrap();
        for (p, o) in src.chunks_exact(4).zip(dst.chunks_exact(6)) {
            let r = yuv_ref(p[0], p[1], p[3]);
            for k in 0..3 {
                assert!((o[k] as f64 - r[k]).abs() <= 1.0, "{p:?} -> {:?} vs {r:?}", &o[..3]);
                assert_eq!(o[k], o[k + 3], "both pixels of the pair share Y here");
            }
        }
    }

    #[test]
    fn planar_420_and_444_agree_with_yuyv() {
        // 3×3 (odd both ways): chroma planes 2×2.
        let y: Vec<u8> = (0..9).map(|i| 16 + 25 * i as u8).collect();
        let (u, v) = ([60u8, 200, 128, 90], [240u8, 30, 128, 170]);
        let mut out = vec![0u8; 27];
        i420_to_rgb8(&y, &u, &v, 3, 3, &mut out, 9).unwrap();
        for row in 0..3 {
            for x in 0..3 {
                let c = (row / 2) * 2 + x / 2;
                // The same pixel through the packed 4:2:2 path.
                let mut px = [0u8; 6];
                yuyv_to_rgb8(&[y[row * 3 + x], u[c], y[row * 3 + x], v[c]], 4, 2, 1, &mut px, 6).unwrap();
                assert_eq!(
                    &out[row * 9 + 3 * x..row * 9 + 3 * x + 3],
                    &px[..3],
                    "pixel ({x}, {row})"
                );
            }
        }
        let (u4, v4) = ([90u8; 9], [170u8; 9]);
        let mut out4 = vec![0u8; 27];
        yuv444p_to_rgb8(&y, &u4, &v4, 3, 3, &mut out4, 9).unwrap();
        let mut px = [0u8; 6];
        yuyv_to_rgb8(&[y[4], 90, y[4], 170], 4, 2, 1, &mut px, 6).unwrap();
        assert_eq!(&out4[12..15], &px[..3]);
        assert!(
            i420_to_rgb8(&y, &u[..3], &v, 3, 3, &mut out, 9).is_err(),
            "short chroma"
        );
        assert!(i420_to_rgb8(&y, &u, &v, 0, 3, &mut out, 9).is_err());
    }

    #[test]
    fn yuyv_respects_strides_and_checks_sizes() {
        // 2x2 with padded source rows (stride 6) and padded destination rows (stride 8).
        let src = [16, 128, 235, 128, 9, 9, 235, 128, 16, 128, 7, 7];
        let mut dst = [0xAAu8; 14];
        yuyv_to_rgb8(&src, 6, 2, 2, &mut dst, 8).unwrap();
        assert_eq!(&dst[0..6], &[0, 0, 0, 255, 255, 255]);
        assert_eq!(&dst[6..8], &[0xAA, 0xAA], "padding untouched");
        assert_eq!(&dst[8..14], &[255, 255, 255, 0, 0, 0]);
        assert_eq!(yuyv_to_rgb8(&src, 6, 3, 2, &mut dst, 9), Err(ConvertError::Width(3)));
        assert!(matches!(
            yuyv_to_rgb8(&src[..9], 6, 2, 2, &mut dst, 8),
            Err(ConvertError::TooShort { which: "source", .. })
        ));
        assert!(matches!(
            yuyv_to_rgb8(&src, 6, 2, 2, &mut dst[..13], 8),
            Err(ConvertError::TooShort {
                which: "destination",
                ..
            })
        ));
        assert!(matches!(
            yuyv_to_rgb8(&src, 3, 2, 2, &mut dst, 8),
            Err(ConvertError::Stride { .. })
        ));
    }

    #[test]
    fn rgb_bgr_gray_copies() {
        let src = [1, 2, 3, 4, 5, 6, 0, 7, 8, 9, 10, 11, 12, 0];
        let mut dst = [0u8; 12];
        rgb24_to_rgb8(&src, 7, 2, 2, &mut dst, 6).unwrap();
        assert_eq!(dst, [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]);
        bgr24_to_rgb8(&src, 7, 2, 2, &mut dst, 6).unwrap();
        assert_eq!(dst, [3, 2, 1, 6, 5, 4, 9, 8, 7, 12, 11, 10]);
        gray8_to_rgb8(&[5, 9, 0, 7, 1, 0], 3, 2, 2, &mut dst, 6).unwrap();
        assert_eq!(dst, [5, 5, 5, 9, 9, 9, 7, 7, 7, 1, 1, 1]);
        assert!(rgb24_to_rgb8(&src, 7, 3, 2, &mut dst, 9).is_err());
    }

    fn test_image(w: u32, h: u32) -> Vec<u8> {
        let mut v = Vec::with_capacity((w * h * 3) as usize);
        for y in 0..h {
            for x in 0..w {
                v.extend_from_slice(&[(x * 255 / w) as u8, (y * 255 / h) as u8, 128]);
            }
        }
        v
    }

    fn jpeg_of(rgb: &[u8], w: u32, h: u32) -> Vec<u8> {
        let mut out = Vec::new();
        image::codecs::jpeg::JpegEncoder::new_with_quality(&mut out, 95)
            .encode(rgb, w, h, image::ExtendedColorType::Rgb8)
            .unwrap();
        out
    }

    #[test]
    fn mjpeg_decodes_into_packed_and_padded_rows() {
        let (w, h) = (64, 48);
        let rgb = test_image(w, h);
        let jpeg = jpeg_of(&rgb, w, h);
        let mut scratch = Vec::new();
        let mut packed = vec![0u8; rgb.len()];
        mjpeg_to_rgb8(&jpeg, w, h, &mut packed, 3 * w as usize, &mut scratch).unwrap();
        assert!(scratch.is_empty(), "packed rows decode straight into the destination");
        let mean_err = packed
            .iter()
            .zip(&rgb)
            .map(|(&a, &b)| (a as i32 - b as i32).abs())
            .sum::<i32>() as f64
            / rgb.len() as f64;
        assert!(mean_err < 3.0, "JPEG round trip error {mean_err}");
        let stride = 3 * w as usize + 5;
        let mut padded = vec![0u8; stride * h as usize];
        mjpeg_to_rgb8(&jpeg, w, h, &mut padded, stride, &mut scratch).unwrap();
        for y in 0..h as usize {
            assert_eq!(
                &padded[y * stride..y * stride + 3 * w as usize],
                &packed[y * 3 * w as usize..][..3 * w as usize]
            );
        }
    }

    #[test]
    fn mjpeg_rejects_garbage_and_wrong_sizes() {
        let (w, h) = (16, 16);
        let jpeg = jpeg_of(&test_image(w, h), w, h);
        let mut dst = vec![0u8; 3 * 32 * 32];
        let mut scratch = Vec::new();
        assert!(matches!(
            mjpeg_to_rgb8(&jpeg, 32, 32, &mut dst, 96, &mut scratch),
            Err(ConvertError::JpegSize { got: (16, 16), .. })
        ));
        for bad in [&b""[..], &b"\xFF\xD8\xFF garbage"[..], &jpeg[..jpeg.len() / 3]] {
            assert!(mjpeg_to_rgb8(bad, w, h, &mut dst, 48, &mut scratch).is_err());
        }
    }
}
