//! Image files to frames.

use std::path::Path;

use pipetrack_common::{FrameBuf, PixelFormat};

/// Decodes an image file into an 8-bit frame: GRAY8 for grayscale files
/// (with or without alpha), RGB8 for everything else (alpha dropped, 16-bit
/// samples scaled to 8). Any size is accepted except an empty one.
///
/// Errors name the file and say what went wrong (unreadable, undecodable,
/// zero size).
pub fn load_frame(path: &Path) -> Result<FrameBuf, String> {
    let img = image::ImageReader::open(path)
        .map_err(|e| format!("cannot open: {e}"))?
        .with_guessed_format()
        .map_err(|e| format!("cannot read: {e}"))?
        .decode()
        .map_err(|e| format!("cannot decode: {e}"))?;
    let (w, h) = (img.width(), img.height());
    if w == 0 || h == 0 {
        return Err(format!("image has zero size ({w}×{h})"));
    }
    let frame = if img.color().has_color() {
        FrameBuf::from_vec(w, h, PixelFormat::Rgb8, img.into_rgb8().into_raw())
    } else {
        FrameBuf::from_vec(w, h, PixelFormat::Gray8, img.into_luma8().into_raw())
    };
    frame.map_err(|e| format!("bad frame: {e}"))
}

/// Writes an RGB8 or GRAY8 frame as PNG.
pub fn save_png(frame: &FrameBuf, path: &Path) -> Result<(), String> {
    let (w, h) = (frame.meta.width, frame.meta.height);
    let result = match frame.meta.format {
        PixelFormat::Gray8 => image::GrayImage::from_raw(w, h, frame.data.clone()).map(|i| i.save(path)),
        PixelFormat::Rgb8 => image::RgbImage::from_raw(w, h, frame.data.clone()).map(|i| i.save(path)),
        PixelFormat::Bgr8 => {
            let rgb: Vec<u8> = frame.data.chunks_exact(3).flat_map(|p| [p[2], p[1], p[0]]).collect();
            image::RgbImage::from_raw(w, h, rgb).map(|i| i.save(path))
        }
    };
    match result {
        Some(Ok(())) => Ok(()),
        Some(Err(e)) => Err(format!("cannot write {}: {e}", path.display())),
        None => Err(format!("cannot write {}: frame size mismatch", path.display())),
    }
}
