//! A video file played at a fixed rate: YUV4MPEG2 (`.y4m`, raw planar
//! frames, what `ffmpeg -i dive.mp4 dive.y4m` writes) or Motion JPEG
//! (`.mjpeg`/`.mjpg`, concatenated JPEG frames, `ffmpeg -i dive.mp4 -c:v
//! mjpeg -f mjpeg dive.mjpeg`). Both are read as a stream, one frame at a
//! time, so a long dive never sits in memory; every frame is converted to
//! RGB8 once, into the loaned sample.
//!
//! Rules:
//! - **Y4M**: the stream header `YUV4MPEG2` must give `W` and `H`; `C`
//!   (colour space) may be `420jpeg`, `420paldv`, `420mpeg2`, `420` (all
//!   4:2:0, converted with each 2×2 block sharing its chroma sample,
//!   [`i420_to_rgb8`](crate::convert::i420_to_rgb8)), `444` or `mono`;
//!   absent means 4:2:0. Other tags (`F`, `I`, `A`, `X`) are ignored: the
//!   rate is `capture.fps`. Each frame is a `FRAME` line (its parameters
//!   ignored) and the planes Y, U, V. A truncated last frame ends the file.
//! - **MJPEG**: a frame runs from a start-of-image marker (`FF D8`) to the
//!   next end-of-image marker (`FF D9`); bytes between frames are skipped.
//!   A frame that does not decode is a bad frame (counted by the stage, the
//!   next one is tried); frames of another size than the first are bad.
//! - At the end of the file the video starts again when `looped`, else the
//!   source is finished.

use std::fs::File;
use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::time::Duration;

use pipetrack_common::{FrameMeta, PixelFormat};

use crate::config::VideoConfig;
use crate::convert;
use crate::source::{FrameSource, Pacer, SourceError};

/// The container, from the file's extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum VideoKind {
    /// YUV4MPEG2.
    Y4m,
    /// Concatenated JPEG frames.
    Mjpeg,
}

/// Y4M chroma layout.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Chroma {
    C420,
    C444,
    Mono,
}

/// What the Y4M stream header says.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
struct Y4mHeader {
    width: u32,
    height: u32,
    chroma: Chroma,
}

impl Y4mHeader {
    fn frame_bytes(&self) -> usize {
        let (w, h) = (self.width as usize, self.height as usize);
        let (cw, ch) = (w.div_ceil(2), h.div_ceil(2));
        match self.chroma {
            Chroma::C420 => w * h + 2 * cw * ch,
            Chroma::C444 => 3 * w * h,
            Chroma::Mono => w * h,
        }
    }
}

/// Parses a Y4M stream header line (without its newline).
fn parse_y4m_header(line: &str) -> Result<Y4mHeader, String> {
    let mut tags = line.split(' ');
    if tags.next() != Some("YUV4MPEG2") {
        return Err("not a YUV4MPEG2 stream (no `YUV4MPEG2` signature)".into());
    }
    let (mut w, mut h, mut chroma) = (None, None, Chroma::C420);
    for t in tags.filter(|t| !t.is_empty()) {
        let (k, v) = t.split_at(1);
        match k {
            "W" => w = v.parse().ok(),
            "H" => h = v.parse().ok(),
            "C" => {
                chroma = match v {
                    "420jpeg" | "420paldv" | "420mpeg2" | "420" => Chroma::C420,
                    "444" => Chroma::C444,
                    "mono" => Chroma::Mono,
                    other => return Err(format!("unsupported Y4M colour space C{other}")),
                }
            }
            _ => {}
        }
    }
    match (w, h) {
        (Some(width), Some(height)) if width > 0 && height > 0 && width <= 16384 && height <= 16384 => {
            Ok(Y4mHeader { width, height, chroma })
        }
        _ => Err("the Y4M header has no valid W and H".into()),
    }
}

/// A video file at `fps` (module docs).
pub struct VideoSource {
    path: PathBuf,
    kind: VideoKind,
    looped: bool,
    fps: f64,
    reader: BufReader<File>,
    y4m: Option<Y4mHeader>,
    /// The size of the first MJPEG frame (all must match it).
    size: Option<(u32, u32)>,
    pacer: Pacer,
    seq: u64,
    /// The held frame's raw bytes (planes or a JPEG) and size.
    raw: Vec<u8>,
    held: Option<FrameMeta>,
    scratch: Vec<u8>,
}

fn open_reader(path: &Path) -> Result<BufReader<File>, SourceError> {
    File::open(path)
        .map(|f| BufReader::with_capacity(1 << 20, f))
        .map_err(|e| SourceError::Fatal(format!("cannot open video {}: {e}", path.display())))
}

impl VideoSource {
    /// Opens the file of `cfg` and reads its header (Y4M) or its first
    /// frame's size (MJPEG).
    ///
    /// Errors ([`SourceError::Fatal`]): the extension is not `.y4m`, `.mjpeg`
    /// or `.mjpg`, the file cannot be read, the Y4M header is invalid, or the
    /// MJPEG file holds no decodable frame header.
    pub fn open(cfg: &VideoConfig, fps: f64) -> Result<Self, SourceError> {
        let path = cfg.path.clone();
        let ext = path
            .extension()
            .and_then(|e| e.to_str())
            .map(str::to_ascii_lowercase)
            .unwrap_or_default();
        let kind = match ext.as_str() {
            "y4m" => VideoKind::Y4m,
            "mjpeg" | "mjpg" => VideoKind::Mjpeg,
            _ => {
                return Err(SourceError::Fatal(format!(
                    "video {}: unsupported file type (use .y4m or .mjpeg; e.g. `ffmpeg -i in.mp4 out.y4m`)",
                    path.display()
                )))
            }
        };
        let mut src = VideoSource {
            reader: open_reader(&path)?,
            path,
            kind,
            looped: cfg.looped,
            fps,
            y4m: None,
            size: None,
            pacer: Pacer::new(fps),
            seq: 0,
            raw: Vec::new(),
            held: None,
            scratch: Vec::new(),
        };
        src.start()?;
        if kind == VideoKind::Mjpeg {
            // The first frame fixes the size; it is read again by the first grab.
            let jpeg = src
                .next_jpeg()
                .map_err(SourceError::Fatal)?
                .ok_or_else(|| SourceError::Fatal(format!("video {}: no JPEG frame", src.path.display())))?;
            let dims =
                jpeg_size(&jpeg).map_err(|e| SourceError::Fatal(format!("video {}: {e}", src.path.display())))?;
            src.size = Some(dims);
            src.reader = open_reader(&src.path)?;
        }
        Ok(src)
    }

    /// The frame size (width, height).
    pub fn size(&self) -> (u32, u32) {
        match (self.y4m, self.size) {
            (Some(h), _) => (h.width, h.height),
            (None, Some(s)) => s,
            (None, None) => (0, 0),
        }
    }

    /// Reads the stream header (Y4M) from the start of the file.
    fn start(&mut self) -> Result<(), SourceError> {
        if self.kind == VideoKind::Y4m {
            let mut line = String::new();
            self.reader
                .read_line(&mut line)
                .map_err(|e| SourceError::Fatal(format!("video {}: {e}", self.path.display())))?;
            let h = parse_y4m_header(line.trim_end_matches('\n'))
                .map_err(|e| SourceError::Fatal(format!("video {}: {e}", self.path.display())))?;
            if self.y4m.is_some_and(|old| old != h) {
                return Err(SourceError::Fatal(format!(
                    "video {}: header changed",
                    self.path.display()
                )));
            }
            self.y4m = Some(h);
        }
        Ok(())
    }

    /// The next Y4M frame's planes into `self.raw`; `Ok(false)` at the end.
    fn next_y4m(&mut self) -> Result<bool, String> {
        let h = self.y4m.expect("header read at open");
        let mut line = Vec::new();
        let n = self.reader.read_until(b'\n', &mut line).map_err(|e| e.to_string())?;
        if n == 0 {
            return Ok(false);
        }
        if !line.starts_with(b"FRAME") {
            return Err("expected a FRAME line".into());
        }
        self.raw.resize(h.frame_bytes(), 0);
        match self.reader.read_exact(&mut self.raw) {
            Ok(()) => Ok(true),
            // A truncated last frame ends the file.
            Err(e) if e.kind() == std::io::ErrorKind::UnexpectedEof => Ok(false),
            Err(e) => Err(e.to_string()),
        }
    }

    /// The next JPEG (SOI … EOI) of the stream; `Ok(None)` at the end.
    fn next_jpeg(&mut self) -> Result<Option<Vec<u8>>, String> {
        let mut out = Vec::new();
        let mut prev: Option<u8> = None;
        let mut in_frame = false;
        loop {
            let buf = self.reader.fill_buf().map_err(|e| e.to_string())?;
            if buf.is_empty() {
                return Ok(None);
            }
            let mut used = 0;
            for &b in buf {
                used += 1;
                if !in_frame {
                    if prev == Some(0xFF) && b == 0xD8 {
                        in_frame = true;
                        out.extend_from_slice(&[0xFF, 0xD8]);
                    }
                } else {
                    out.push(b);
                    if prev == Some(0xFF) && b == 0xD9 {
                        self.reader.consume(used);
                        return Ok(Some(out));
                    }
                }
                prev = Some(b);
            }
            self.reader.consume(used);
        }
    }
}

/// Width and height from a JPEG's header.
fn jpeg_size(jpeg: &[u8]) -> Result<(u32, u32), String> {
    use image::ImageDecoder;
    let d = image::codecs::jpeg::JpegDecoder::new(std::io::Cursor::new(jpeg)).map_err(|e| e.to_string())?;
    Ok(d.dimensions())
}

impl FrameSource for VideoSource {
    fn describe(&self) -> String {
        let (w, h) = self.size();
        format!(
            "video {} ({}, {w}x{h}{}) @ {} fps",
            self.path.display(),
            match self.kind {
                VideoKind::Y4m => "Y4M",
                VideoKind::Mjpeg => "MJPEG",
            },
            if self.looped { ", looped" } else { "" },
            self.fps
        )
    }

    fn max_frame_bytes(&self) -> usize {
        let (w, h) = self.size();
        w as usize * h as usize * 3
    }

    fn grab(&mut self, timeout: Duration) -> Result<Option<FrameMeta>, SourceError> {
        self.held = None;
        if !self.pacer.wait(timeout) {
            return Ok(None);
        }
        let t = pipetrack_common::ipc::monotonic_ns();
        let mut rewound = false;
        loop {
            let got = match self.kind {
                VideoKind::Y4m => self.next_y4m(),
                VideoKind::Mjpeg => self.next_jpeg().map(|j| {
                    j.map(|j| {
                        self.raw = j;
                    })
                    .is_some()
                }),
            }
            .map_err(|e| SourceError::Frame(format!("video {}: {e}", self.path.display())))?;
            if got {
                break;
            }
            if !self.looped || rewound {
                return Err(SourceError::Finished);
            }
            self.reader = open_reader(&self.path)?;
            self.start()?;
            rewound = true;
        }
        let (w, h) = self.size();
        let meta = FrameMeta {
            seq: self.seq + self.pacer.skipped(),
            timestamp_ns: t,
            width: w,
            height: h,
            stride: w * 3,
            format: PixelFormat::Rgb8,
        };
        self.seq += 1;
        self.held = Some(meta);
        Ok(Some(meta))
    }

    fn write_into(&mut self, out: &mut [u8]) -> Result<(), SourceError> {
        let meta = self
            .held
            .take()
            .ok_or_else(|| SourceError::Frame("no frame grabbed".into()))?;
        let (w, h) = (meta.width as usize, meta.height as usize);
        let bad = |e: convert::ConvertError| SourceError::Frame(format!("video frame {}: {e}", meta.seq));
        match (self.kind, self.y4m.map(|h| h.chroma)) {
            (VideoKind::Mjpeg, _) => {
                convert::mjpeg_to_rgb8(&self.raw, meta.width, meta.height, out, 3 * w, &mut self.scratch).map_err(bad)
            }
            (VideoKind::Y4m, Some(Chroma::C420)) => {
                let (cw, ch) = (w.div_ceil(2), h.div_ceil(2));
                let (y, rest) = self.raw.split_at(w * h);
                let (u, v) = rest.split_at(cw * ch);
                convert::i420_to_rgb8(y, u, v, meta.width, meta.height, out, 3 * w).map_err(bad)
            }
            (VideoKind::Y4m, Some(Chroma::C444)) => {
                let (y, rest) = self.raw.split_at(w * h);
                let (u, v) = rest.split_at(w * h);
                convert::yuv444p_to_rgb8(y, u, v, meta.width, meta.height, out, 3 * w).map_err(bad)
            }
            (VideoKind::Y4m, _) => {
                convert::gray8_to_rgb8(&self.raw, w, meta.width, meta.height, out, 3 * w).map_err(bad)
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tmp(name: &str) -> PathBuf {
        std::env::temp_dir().join(format!("pipetrack-video-{}-{name}", std::process::id()))
    }

    fn grab_all(src: &mut VideoSource, n: usize) -> Vec<Vec<u8>> {
        let mut frames = Vec::new();
        while frames.len() < n {
            match src.grab(Duration::from_millis(50)) {
                Ok(Some(m)) => {
                    let mut buf = vec![0u8; m.min_len()];
                    src.write_into(&mut buf).unwrap();
                    frames.push(buf);
                }
                Ok(None) => {}
                Err(SourceError::Finished) => break,
                Err(e) => panic!("{e}"),
            }
        }
        frames
    }

    #[test]
    fn y4m_420_frames_play_in_order_and_loop() {
        let path = tmp("a.y4m");
        // 4×2 frames, 4:2:0: Y 8 bytes, U and V 2 bytes each.
        let mut data = b"YUV4MPEG2 W4 H2 F30:1 Ip A1:1 C420jpeg XYSCSS=420JPEG\n".to_vec();
        for (y, u, v) in [(16u8, 128u8, 128u8), (235, 128, 128)] {
            data.extend_from_slice(b"FRAME\n");
            data.extend(std::iter::repeat_n(y, 8));
            data.extend(std::iter::repeat_n(u, 2));
            data.extend(std::iter::repeat_n(v, 2));
        }
        // A truncated third frame: ignored.
        data.extend_from_slice(b"FRAME\n\x10\x10");
        std::fs::write(&path, &data).unwrap();
        let cfg = VideoConfig {
            path: path.clone(),
            looped: true,
        };
        let mut src = VideoSource::open(&cfg, 1000.0).unwrap();
        assert_eq!(src.size(), (4, 2));
        assert_eq!(src.max_frame_bytes(), 24);
        let frames = grab_all(&mut src, 3);
        // Black (Y 16) and white (Y 235) in limited range, then the loop.
        assert!(frames[0].iter().all(|&b| b == 0), "{:?}", frames[0]);
        assert!(frames[1].iter().all(|&b| b == 255), "{:?}", frames[1]);
        assert_eq!(frames[2], frames[0]);
        let once = VideoConfig {
            path: path.clone(),
            looped: false,
        };
        let mut src = VideoSource::open(&once, 1000.0).unwrap();
        assert_eq!(grab_all(&mut src, 10).len(), 2);
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn mjpeg_frames_are_split_at_their_markers() {
        let path = tmp("b.mjpeg");
        let mut data = Vec::new();
        for grey in [40u8, 200] {
            let img = image::RgbImage::from_pixel(16, 8, image::Rgb([grey, grey, grey]));
            let mut jpeg = Vec::new();
            image::codecs::jpeg::JpegEncoder::new_with_quality(&mut jpeg, 95)
                .encode_image(&img)
                .unwrap();
            data.extend_from_slice(&jpeg);
            data.extend_from_slice(b"\x00\x00junk");
        }
        std::fs::write(&path, &data).unwrap();
        let cfg = VideoConfig {
            path: path.clone(),
            looped: false,
        };
        let mut src = VideoSource::open(&cfg, 1000.0).unwrap();
        assert_eq!(src.size(), (16, 8));
        let frames = grab_all(&mut src, 5);
        assert_eq!(frames.len(), 2);
        assert!(frames[0].iter().all(|&b| b.abs_diff(40) <= 3));
        assert!(frames[1].iter().all(|&b| b.abs_diff(200) <= 3));
        std::fs::remove_file(&path).unwrap();
    }

    #[test]
    fn bad_videos_are_clear_errors() {
        let err = |p: &Path| match VideoSource::open(
            &VideoConfig {
                path: p.to_path_buf(),
                looped: true,
            },
            10.0,
        ) {
            Err(SourceError::Fatal(e)) => e,
            Err(e) => panic!("{e}"),
            Ok(_) => panic!("opened"),
        };
        assert!(err(Path::new("/x/dive.mp4")).contains("unsupported file type"));
        assert!(err(Path::new("/nonexistent/dive.y4m")).contains("cannot open"));
        let p = tmp("c.y4m");
        std::fs::write(&p, b"YUV4MPEG2 W4 C420\n").unwrap();
        assert!(err(&p).contains("W and H"));
        std::fs::write(&p, b"YUV4MPEG2 W4 H4 C422\n").unwrap();
        assert!(err(&p).contains("C422"));
        std::fs::remove_file(&p).unwrap();
        let p = tmp("d.mjpeg");
        std::fs::write(&p, b"no jpeg here").unwrap();
        assert!(err(&p).contains("no JPEG frame"));
        std::fs::remove_file(&p).unwrap();
    }
}
