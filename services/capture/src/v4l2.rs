//! A V4L2 camera as a [`FrameSource`] (cargo feature `camera`).
//!
//! mmap streaming with `buffers` driver buffers. Each frame is converted
//! once, from the dequeued driver buffer straight into the loaned sample
//! ([`crate::convert`]: YUYV, MJPEG, RGB24, BGR24 → RGB8). A device that
//! fails (unplugged: `ENODEV`, `EIO`, a failed poll) reports
//! [`SourceError::Lost`]; [`FrameSource::reopen`] opens it again with the
//! same settings and the capture stage retries with backoff, reporting the
//! gap when frames flow again.
//!
//! Not tested against a real device in CI (none there); the conversions it
//! relies on are unit-tested in [`crate::convert`].

use std::io;
use std::time::Duration;

use pipetrack_common::ipc::monotonic_ns;
use pipetrack_common::{FrameMeta, PixelFormat};
use v4l::buffer::Type;
use v4l::io::traits::CaptureStream;
use v4l::prelude::{Device, MmapStream};
use v4l::video::Capture;
use v4l::FourCC;

use crate::config::{CameraConfig, CameraFormat};
use crate::convert;
use crate::source::{FrameSource, SourceError};

/// The wire formats this source converts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Wire {
    Yuyv,
    Mjpeg,
    Rgb24,
    Bgr24,
}

impl Wire {
    fn of(f: FourCC) -> Option<Wire> {
        match &f.repr {
            b"YUYV" => Some(Wire::Yuyv),
            b"MJPG" => Some(Wire::Mjpeg),
            b"RGB3" => Some(Wire::Rgb24),
            b"BGR3" => Some(Wire::Bgr24),
            _ => None,
        }
    }
}

fn fourcc(f: CameraFormat) -> FourCC {
    FourCC::new(match f {
        CameraFormat::Yuyv => b"YUYV",
        CameraFormat::Mjpeg => b"MJPG",
        CameraFormat::Rgb => b"RGB3",
    })
}

struct Open {
    // Field order matters: the stream (which unmaps the buffers) drops first.
    stream: MmapStream<'static>,
    _device: Device,
    wire: Wire,
    width: u32,
    height: u32,
    stride: usize,
}

/// A V4L2 capture device.
pub struct V4l2Source {
    cfg: CameraConfig,
    fps: f64,
    open: Option<Open>,
    /// The dequeued buffer of the last grab: (pointer, bytes used).
    held: Option<(*const u8, usize)>,
    meta: Option<FrameMeta>,
    scratch: Vec<u8>,
    seq_base: u64,
    last_driver_seq: Option<u32>,
}

fn lost(e: &io::Error) -> bool {
    matches!(e.raw_os_error(), Some(libc_enodev) if libc_enodev == 19 || libc_enodev == 5 || libc_enodev == 9)
        || e.kind() == io::ErrorKind::NotFound
}

fn open_device(cfg: &CameraConfig, fps: f64) -> Result<Open, io::Error> {
    let device = Device::with_path(&cfg.device)?;
    let mut fmt = device.format()?;
    fmt.width = cfg.width;
    fmt.height = cfg.height;
    fmt.fourcc = fourcc(cfg.format);
    let fmt = device.set_format(&fmt)?;
    let wire = Wire::of(fmt.fourcc).ok_or_else(|| {
        io::Error::new(
            io::ErrorKind::Unsupported,
            format!(
                "device offers {} which pipetrack cannot convert (YUYV, MJPG, RGB3, BGR3)",
                fmt.fourcc
            ),
        )
    })?;
    if fps > 0.0 {
        // Best effort: not every driver lets the rate be set.
        let _ = device.set_params(&v4l::video::capture::Parameters::with_fps(fps.round() as u32));
    }
    let mut stream = MmapStream::with_buffers(&device, Type::VideoCapture, cfg.buffers)?;
    stream.set_timeout(Duration::from_millis(100));
    let min_stride = match wire {
        Wire::Yuyv => 2 * fmt.width as usize,
        Wire::Rgb24 | Wire::Bgr24 => 3 * fmt.width as usize,
        Wire::Mjpeg => 0,
    };
    Ok(Open {
        stream,
        _device: device,
        wire,
        width: fmt.width,
        height: fmt.height,
        stride: (fmt.stride as usize).max(min_stride),
    })
}

impl V4l2Source {
    /// Opens the device and negotiates the format (the driver may choose
    /// another size or format than requested; the frames say what it chose).
    ///
    /// Errors ([`SourceError::Fatal`]): the device cannot be opened, or
    /// offers no convertible format.
    pub fn open(cfg: &CameraConfig, fps: f64) -> Result<Self, SourceError> {
        let open = open_device(cfg, fps).map_err(|e| SourceError::Fatal(format!("{}: {e}", cfg.device.display())))?;
        Ok(V4l2Source {
            cfg: cfg.clone(),
            fps,
            open: Some(open),
            held: None,
            meta: None,
            scratch: Vec::new(),
            seq_base: 0,
            last_driver_seq: None,
        })
    }

    fn close(&mut self) {
        self.held = None;
        if let Some(open) = self.open.take() {
            // v4l's stream panics in Drop when STREAMOFF fails with anything
            // but ENODEV; on a vanished device that must not kill the stage.
            let _ = std::panic::catch_unwind(std::panic::AssertUnwindSafe(move || drop(open)));
        }
    }
}

impl FrameSource for V4l2Source {
    fn describe(&self) -> String {
        match &self.open {
            Some(o) => format!("{} {:?} {}x{}", self.cfg.device.display(), o.wire, o.width, o.height),
            None => format!("{} (closed)", self.cfg.device.display()),
        }
    }

    fn max_frame_bytes(&self) -> usize {
        let (w, h) = match &self.open {
            Some(o) => (o.width.max(self.cfg.width), o.height.max(self.cfg.height)),
            None => (self.cfg.width, self.cfg.height),
        };
        w as usize * h as usize * 3
    }

    fn grab(&mut self, timeout: Duration) -> Result<Option<FrameMeta>, SourceError> {
        self.held = None;
        let Some(open) = self.open.as_mut() else {
            return Err(SourceError::Lost("device closed".into()));
        };
        open.stream.set_timeout(timeout.max(Duration::from_millis(1)));
        let (buf, m) = match open.stream.next() {
            Ok(v) => v,
            Err(e) if e.kind() == io::ErrorKind::TimedOut => return Ok(None),
            Err(e) if lost(&e) => return Err(SourceError::Lost(e.to_string())),
            Err(e) => return Err(SourceError::Lost(format!("capture failed: {e}"))),
        };
        let used = (m.bytesused as usize).min(buf.len());
        // Driver sequence numbers: gaps are frames the driver dropped.
        let gap = match self.last_driver_seq {
            Some(last) if m.sequence > last => (m.sequence - last - 1) as u64,
            _ => 0,
        };
        self.last_driver_seq = Some(m.sequence);
        self.seq_base += gap;
        let now = monotonic_ns();
        let drv = m.timestamp.sec as u64 * 1_000_000_000 + m.timestamp.usec as u64 * 1000;
        // Drivers stamp with CLOCK_MONOTONIC; trust it when plausible.
        let t = if drv > 0 && drv <= now && now - drv < 1_000_000_000 {
            drv
        } else {
            now
        };
        let meta = FrameMeta {
            seq: self.seq_base,
            timestamp_ns: t,
            width: open.width,
            height: open.height,
            stride: open.width * 3,
            format: PixelFormat::Rgb8,
        };
        self.seq_base += 1;
        self.held = Some((buf.as_ptr(), used));
        self.meta = Some(meta);
        Ok(Some(meta))
    }

    fn write_into(&mut self, out: &mut [u8]) -> Result<(), SourceError> {
        let (Some((ptr, len)), Some(meta), Some(open)) = (self.held, self.meta, self.open.as_ref()) else {
            return Err(SourceError::Frame("no frame grabbed".into()));
        };
        // SAFETY: `ptr`/`len` describe the driver buffer dequeued by the last
        // `grab`. It stays mapped (the stream is alive: `close` clears
        // `held`) and the driver does not write it until the next `grab`
        // queues it again, so the slice is valid and unaliased by writes.
        let src = unsafe { std::slice::from_raw_parts(ptr, len) };
        let (w, h, dst_stride) = (meta.width, meta.height, meta.stride as usize);
        let r = match open.wire {
            Wire::Yuyv => convert::yuyv_to_rgb8(src, open.stride, w, h, out, dst_stride),
            Wire::Rgb24 => convert::rgb24_to_rgb8(src, open.stride, w, h, out, dst_stride),
            Wire::Bgr24 => convert::bgr24_to_rgb8(src, open.stride, w, h, out, dst_stride),
            Wire::Mjpeg => convert::mjpeg_to_rgb8(src, w, h, out, dst_stride, &mut self.scratch),
        };
        r.map_err(|e| SourceError::Frame(e.to_string()))
    }

    fn reopen(&mut self) -> Result<(), SourceError> {
        self.close();
        let open = open_device(&self.cfg, self.fps)
            .map_err(|e| SourceError::Lost(format!("{}: {e}", self.cfg.device.display())))?;
        self.open = Some(open);
        self.last_driver_seq = None;
        Ok(())
    }
}

impl Drop for V4l2Source {
    fn drop(&mut self) {
        self.close();
    }
}
