//! Image files to frames.

use std::path::Path;

use pipetrack_common::{FrameBuf, PixelFormat};

/// Decodes an image file into an 8-bit frame: the capture stage's loader
/// ([`pipetrack_capture::folder::load_image`]), so that evaluation sees
/// exactly the frames a folder source would deliver.
pub fn load_frame(path: &Path) -> Result<FrameBuf, String> {
    pipetrack_capture::folder::load_image(path)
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
