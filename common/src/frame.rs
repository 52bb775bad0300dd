//! Frames: the pixels a camera produced and what is known about them.

use serde::{Deserialize, Serialize};

/// How a frame's bytes encode a pixel.
#[repr(u8)]
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PixelFormat {
    /// Three bytes per pixel: red, green, blue.
    Rgb8 = 0,
    /// Three bytes per pixel: blue, green, red (OpenCV's order).
    Bgr8 = 1,
    /// One byte per pixel: luminance.
    Gray8 = 2,
}

impl PixelFormat {
    /// Bytes per pixel.
    pub const fn bytes_per_pixel(self) -> usize {
        match self {
            PixelFormat::Rgb8 | PixelFormat::Bgr8 => 3,
            PixelFormat::Gray8 => 1,
        }
    }

    /// The format for a raw code (as carried in a message header), if valid.
    pub const fn from_code(code: u8) -> Option<Self> {
        match code {
            0 => Some(PixelFormat::Rgb8),
            1 => Some(PixelFormat::Bgr8),
            2 => Some(PixelFormat::Gray8),
            _ => None,
        }
    }
}

/// Everything about a frame except its pixels.
#[repr(C)]
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameMeta {
    /// Frame counter from the source, starting at 0; gaps mean dropped frames.
    pub seq: u64,
    /// Capture time, nanoseconds (monotonic clock of the capturing machine).
    pub timestamp_ns: u64,
    /// Width in pixels.
    pub width: u32,
    /// Height in pixels.
    pub height: u32,
    /// Bytes from the start of one row to the start of the next (≥ width × bytes per pixel).
    pub stride: u32,
    /// Pixel encoding.
    pub format: PixelFormat,
}

/// Why a frame's description does not fit its pixels.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum FrameError {
    /// Width or height is zero.
    Empty,
    /// The stride is smaller than one row of pixels.
    StrideTooSmall { stride: usize, row_bytes: usize },
    /// Fewer bytes than `stride × (height − 1) + row bytes`.
    TooShort { needed: usize, got: usize },
}

impl std::fmt::Display for FrameError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            FrameError::Empty => write!(f, "frame has zero width or height"),
            FrameError::StrideTooSmall { stride, row_bytes } => {
                write!(f, "stride {stride} is smaller than a row ({row_bytes} bytes)")
            }
            FrameError::TooShort { needed, got } => {
                write!(f, "frame needs {needed} bytes but has {got}")
            }
        }
    }
}

impl std::error::Error for FrameError {}

impl FrameMeta {
    /// Bytes of pixel data in one row (width × bytes per pixel).
    pub fn row_bytes(&self) -> usize {
        self.width as usize * self.format.bytes_per_pixel()
    }

    /// Smallest buffer that holds the frame: `stride × (height − 1) + row bytes`.
    pub fn min_len(&self) -> usize {
        if self.height == 0 {
            return 0;
        }
        self.stride as usize * (self.height as usize - 1) + self.row_bytes()
    }

    /// Checks that `len` bytes hold a frame so described.
    pub fn check(&self, len: usize) -> Result<(), FrameError> {
        if self.width == 0 || self.height == 0 {
            return Err(FrameError::Empty);
        }
        if (self.stride as usize) < self.row_bytes() {
            return Err(FrameError::StrideTooSmall {
                stride: self.stride as usize,
                row_bytes: self.row_bytes(),
            });
        }
        if len < self.min_len() {
            return Err(FrameError::TooShort {
                needed: self.min_len(),
                got: len,
            });
        }
        Ok(())
    }
}

/// A borrowed frame: its description and its pixels (checked to fit).
#[derive(Clone, Copy, Debug)]
pub struct Frame<'a> {
    meta: FrameMeta,
    data: &'a [u8],
}

impl<'a> Frame<'a> {
    /// A view of `data` as described by `meta`; an error when they do not fit.
    pub fn new(meta: FrameMeta, data: &'a [u8]) -> Result<Self, FrameError> {
        meta.check(data.len())?;
        Ok(Self { meta, data })
    }

    /// The description.
    pub fn meta(&self) -> &FrameMeta {
        &self.meta
    }

    /// All bytes, rows `stride` apart.
    pub fn data(&self) -> &'a [u8] {
        self.data
    }

    /// Width in pixels.
    pub fn width(&self) -> usize {
        self.meta.width as usize
    }

    /// Height in pixels.
    pub fn height(&self) -> usize {
        self.meta.height as usize
    }

    /// Row `y`'s pixel bytes (without stride padding).
    pub fn row(&self, y: usize) -> &'a [u8] {
        let start = y * self.meta.stride as usize;
        &self.data[start..start + self.meta.row_bytes()]
    }
}

/// An owned frame, tightly packed (stride = row bytes).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FrameBuf {
    /// The description; `stride` equals the row bytes.
    pub meta: FrameMeta,
    /// The pixels.
    pub data: Vec<u8>,
}

impl FrameBuf {
    /// A zeroed frame of the given size and format.
    pub fn new(width: u32, height: u32, format: PixelFormat) -> Self {
        let stride = width * format.bytes_per_pixel() as u32;
        let meta = FrameMeta {
            seq: 0,
            timestamp_ns: 0,
            width,
            height,
            stride,
            format,
        };
        Self {
            meta,
            data: vec![0; stride as usize * height as usize],
        }
    }

    /// Wraps packed pixels; an error when their length does not fit.
    pub fn from_vec(width: u32, height: u32, format: PixelFormat, data: Vec<u8>) -> Result<Self, FrameError> {
        let stride = width * format.bytes_per_pixel() as u32;
        let meta = FrameMeta {
            seq: 0,
            timestamp_ns: 0,
            width,
            height,
            stride,
            format,
        };
        meta.check(data.len())?;
        Ok(Self { meta, data })
    }

    /// A borrowed view.
    pub fn view(&self) -> Frame<'_> {
        Frame {
            meta: self.meta,
            data: &self.data,
        }
    }
}
