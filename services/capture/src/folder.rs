//! A folder of images played at a fixed rate, and the image-file loader it
//! uses ([`load_image`], also the one place image files become frames).

use std::path::{Path, PathBuf};
use std::time::Duration;

use pipetrack_common::{FrameBuf, FrameMeta, PixelFormat};

use crate::config::FolderConfig;
use crate::source::{FrameSource, Pacer, SourceError};

/// Decodes an image file into an 8-bit frame: GRAY8 for grayscale files
/// (with or without alpha), RGB8 for everything else (alpha dropped, 16-bit
/// samples scaled to 8). Any size is accepted except an empty one.
///
/// Errors (as text): the file cannot be opened, read or decoded, or it has
/// zero width or height.
pub fn load_image(path: &Path) -> Result<FrameBuf, String> {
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

/// Whether `path` has an image extension this source plays (png, jpg, jpeg;
/// any case).
fn is_image(path: &Path) -> bool {
    path.extension()
        .and_then(|e| e.to_str())
        .map(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
        .unwrap_or(false)
}

/// The images of a folder, in file-name order, at `fps`; frames keep each
/// file's own size and format (RGB8 or GRAY8).
pub struct FolderSource {
    dir: PathBuf,
    files: Vec<PathBuf>,
    looped: bool,
    fps: f64,
    next: usize,
    max_bytes: usize,
    pacer: Pacer,
    seq: u64,
    held: Option<FrameBuf>,
}

impl FolderSource {
    /// Lists the folder's images and reads their sizes (headers only).
    ///
    /// Errors ([`SourceError::Fatal`]): the folder cannot be read, holds no
    /// image, or an image's header is unreadable.
    pub fn open(cfg: &FolderConfig, fps: f64) -> Result<Self, SourceError> {
        let dir = cfg.path.clone();
        let rd = std::fs::read_dir(&dir)
            .map_err(|e| SourceError::Fatal(format!("cannot read folder {}: {e}", dir.display())))?;
        let mut files: Vec<PathBuf> = rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| is_image(p))
            .collect();
        files.sort();
        if files.is_empty() {
            return Err(SourceError::Fatal(format!(
                "no PNG or JPEG images in {}",
                dir.display()
            )));
        }
        let mut max_bytes = 0;
        for f in &files {
            let (w, h) = image::image_dimensions(f).map_err(|e| SourceError::Fatal(format!("{}: {e}", f.display())))?;
            max_bytes = max_bytes.max(w as usize * h as usize * 3);
        }
        Ok(FolderSource {
            dir,
            files,
            looped: cfg.looped,
            fps,
            next: 0,
            max_bytes,
            pacer: Pacer::new(fps),
            seq: 0,
            held: None,
        })
    }

    /// The images, in play order.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }
}

impl FrameSource for FolderSource {
    fn describe(&self) -> String {
        format!(
            "folder {} ({} images{}) @ {} fps",
            self.dir.display(),
            self.files.len(),
            if self.looped { ", looped" } else { "" },
            self.fps
        )
    }

    fn max_frame_bytes(&self) -> usize {
        self.max_bytes
    }

    fn grab(&mut self, timeout: Duration) -> Result<Option<FrameMeta>, SourceError> {
        self.held = None;
        if self.next >= self.files.len() {
            if !self.looped {
                return Err(SourceError::Finished);
            }
            self.next = 0;
        }
        if !self.pacer.wait(timeout) {
            return Ok(None);
        }
        let t = pipetrack_common::ipc::monotonic_ns();
        let path = &self.files[self.next];
        self.next += 1;
        let seq = self.seq + self.pacer.skipped();
        self.seq += 1;
        let mut frame = load_image(path).map_err(|e| SourceError::Frame(format!("{}: {e}", path.display())))?;
        frame.meta.seq = seq;
        frame.meta.timestamp_ns = t;
        let meta = frame.meta;
        self.held = Some(frame);
        Ok(Some(meta))
    }

    fn write_into(&mut self, out: &mut [u8]) -> Result<(), SourceError> {
        crate::source::write_held(self.held.as_ref().map(|f| f.data.as_slice()), out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn plays_a_folder_in_order_and_loops() {
        let dir = std::env::temp_dir().join(format!("pipetrack-folder-test-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        image::RgbImage::from_pixel(8, 6, image::Rgb([10, 20, 30]))
            .save(dir.join("b.png"))
            .unwrap();
        image::GrayImage::from_pixel(4, 4, image::Luma([99]))
            .save(dir.join("a.png"))
            .unwrap();
        std::fs::write(dir.join("notes.txt"), "not an image").unwrap();
        let cfg = FolderConfig {
            path: dir.clone(),
            looped: true,
        };
        let mut src = FolderSource::open(&cfg, 500.0).unwrap();
        assert_eq!(src.files().len(), 2);
        assert_eq!(src.max_frame_bytes(), 8 * 6 * 3);
        let mut got = Vec::new();
        while got.len() < 3 {
            if let Some(m) = src.grab(Duration::from_millis(20)).unwrap() {
                let mut buf = vec![0u8; m.min_len()];
                src.write_into(&mut buf).unwrap();
                got.push((m.width, m.format, buf[0]));
            }
        }
        assert_eq!(got[0], (4, PixelFormat::Gray8, 99));
        assert_eq!(got[1], (8, PixelFormat::Rgb8, 10));
        assert_eq!(got[2], got[0], "looped");

        let once = FolderConfig {
            path: dir.clone(),
            looped: false,
        };
        let mut src = FolderSource::open(&once, 1000.0).unwrap();
        let mut n = 0;
        loop {
            match src.grab(Duration::from_millis(20)) {
                Ok(Some(_)) => n += 1,
                Ok(None) => {}
                Err(SourceError::Finished) => break,
                Err(e) => panic!("{e}"),
            }
        }
        assert_eq!(n, 2);
        std::fs::write(dir.join("c.png"), b"garbage").unwrap();
        assert!(matches!(FolderSource::open(&cfg, 10.0), Err(SourceError::Fatal(_))));
        let empty = FolderConfig {
            path: dir.join("none"),
            looped: true,
        };
        assert!(matches!(FolderSource::open(&empty, 10.0), Err(SourceError::Fatal(_))));
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn load_image_reports_unreadable_files() {
        let e = load_image(Path::new("/nonexistent/x.png")).unwrap_err();
        assert!(e.contains("cannot open"), "{e}");
    }
}
