//! A recorded dive as the camera: the frames of an MCAP file made by
//! `pipetrack record`, so that vision, tracker and motion run again on
//! what the robot saw (`[capture] source = "replay"`, `[capture.replay]`).
//!
//! Rules:
//! - Frames come in file order, streamed (a long dive is never loaded
//!   whole). `realtime = true` keeps the recorded intervals between frames
//!   (a gap longer than 5 s, e.g. a pause in the recording, plays as 5 s);
//!   `realtime = false` delivers them back to back, as fast as they can be
//!   decoded: vision then takes the newest and counts the ones it skipped.
//! - Each frame is stamped with the time it is delivered (the stages judge
//!   freshness against their own clock) and numbered by this source's own
//!   counter; the recorded time is not passed on.
//! - The frame publisher is sized from the file's first frame; a later
//!   frame larger than that is rejected as a bad frame.
//! - An undecodable recorded frame is a bad frame (counted by the capture
//!   stage, the next one follows); an unreadable end of file (a recorder
//!   killed mid-run) ends the file there. At the end: again from the start
//!   with `looped`, else the source is finished.

use std::path::Path;
use std::time::Duration;

use pipetrack_common::ipc::monotonic_ns;
use pipetrack_common::{FrameBuf, FrameMeta};
use pipetrack_recorder::read::FrameError;

use crate::config::ReplayConfig;
use crate::source::{FrameSource, SourceError};

/// The longest recorded interval played as it was.
const MAX_GAP_NS: u64 = 5_000_000_000;

type Frames = Box<dyn Iterator<Item = Result<FrameBuf, FrameError>>>;

/// The replay source.
pub struct ReplaySource {
    cfg: ReplayConfig,
    frames: Frames,
    /// The next frame, read but not yet due.
    next: Option<FrameBuf>,
    /// The frame handed out by the last `grab`.
    held: Option<FrameBuf>,
    max_bytes: usize,
    seq: u64,
    /// Recorded time and delivery time of the previous frame.
    last: Option<(u64, u64)>,
    /// Frames delivered since the file was (re)opened.
    played: u64,
}

fn open_frames(path: &Path) -> Result<Frames, SourceError> {
    pipetrack_recorder::read::frames(path)
        .map(|f| Box::new(f) as Frames)
        .map_err(SourceError::Fatal)
}

impl ReplaySource {
    /// Opens `cfg.path` and reads its first frame.
    ///
    /// Errors ([`SourceError::Fatal`]): the file cannot be opened or holds
    /// no readable frame.
    pub fn open(cfg: &ReplayConfig) -> Result<Self, SourceError> {
        let mut frames = open_frames(&cfg.path)?;
        let first = loop {
            match frames.next() {
                Some(Ok(f)) => break f,
                Some(Err(FrameError::Unreadable(e))) => {
                    return Err(SourceError::Fatal(format!(
                        "{}: no readable frame ({e})",
                        cfg.path.display()
                    )))
                }
                Some(Err(FrameError::Image(_))) => continue,
                None => return Err(SourceError::Fatal(format!("{}: no frames", cfg.path.display()))),
            }
        };
        Ok(ReplaySource {
            cfg: cfg.clone(),
            frames,
            max_bytes: first.data.len(),
            next: Some(first),
            held: None,
            seq: 0,
            last: None,
            played: 0,
        })
    }

    /// The next frame of the file, reopening it at the end when looped.
    fn read_next(&mut self) -> Result<FrameBuf, SourceError> {
        loop {
            match self.frames.next() {
                Some(Ok(f)) => return Ok(f),
                Some(Err(FrameError::Unreadable(e))) => {
                    tracing::warn!("replay: {e}");
                    self.frames = Box::new(std::iter::empty());
                }
                Some(Err(FrameError::Image(e))) => return Err(SourceError::Frame(e)),
                None => {
                    if !self.cfg.looped || self.played == 0 {
                        return Err(SourceError::Finished);
                    }
                    tracing::info!("replay: {} from the start", self.cfg.path.display());
                    self.frames = open_frames(&self.cfg.path)?;
                    self.played = 0;
                    self.last = None;
                }
            }
        }
    }
}

impl FrameSource for ReplaySource {
    fn describe(&self) -> String {
        format!(
            "replay {} ({}{})",
            self.cfg.path.display(),
            if self.cfg.realtime {
                "recorded rate"
            } else {
                "as fast as possible"
            },
            if self.cfg.looped { ", looped" } else { "" }
        )
    }

    fn max_frame_bytes(&self) -> usize {
        self.max_bytes
    }

    fn grab(&mut self, timeout: Duration) -> Result<Option<FrameMeta>, SourceError> {
        self.held = None;
        let frame = match self.next.take() {
            Some(f) => f,
            None => self.read_next()?,
        };
        if self.cfg.realtime {
            if let Some((rec, shown)) = self.last {
                let gap = frame.meta.timestamp_ns.saturating_sub(rec).min(MAX_GAP_NS);
                let wait = (shown + gap).saturating_sub(monotonic_ns());
                if wait > timeout.as_nanos() as u64 {
                    std::thread::sleep(timeout);
                    self.next = Some(frame);
                    return Ok(None);
                }
                std::thread::sleep(Duration::from_nanos(wait));
            }
        }
        if frame.data.len() > self.max_bytes {
            return Err(SourceError::Frame(format!(
                "a {}×{} frame is larger than the first ({} bytes)",
                frame.meta.width, frame.meta.height, self.max_bytes
            )));
        }
        let now = monotonic_ns();
        self.last = Some((frame.meta.timestamp_ns, now));
        self.played += 1;
        let meta = FrameMeta {
            seq: self.seq,
            timestamp_ns: now,
            ..frame.meta
        };
        self.seq += 1;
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
    use pipetrack_common::PixelFormat;
    use std::path::PathBuf;

    fn recording(name: &str, n: u64, interval_ms: u64) -> (PathBuf, Vec<FrameBuf>) {
        let path = std::env::temp_dir().join(format!("pipetrack-replay-{}-{name}.mcap", std::process::id()));
        let frames: Vec<FrameBuf> = (0..n)
            .map(|k| {
                let data: Vec<u8> = (0..32 * 24 * 3).map(|i| (i as u64 + 31 * k) as u8).collect();
                let mut f = FrameBuf::from_vec(32, 24, PixelFormat::Rgb8, data).unwrap();
                f.meta.timestamp_ns = 5_000_000_000 + k * interval_ms * 1_000_000;
                f
            })
            .collect();
        pipetrack_recorder::write_frames(&path, &frames, true).unwrap();
        (path, frames)
    }

    fn config(path: &Path, realtime: bool, looped: bool) -> ReplayConfig {
        ReplayConfig {
            path: path.to_path_buf(),
            realtime,
            looped,
        }
    }

    fn take(src: &mut ReplaySource) -> Result<Vec<u8>, SourceError> {
        loop {
            if let Some(meta) = src.grab(Duration::from_secs(1))? {
                let mut out = vec![0; meta.min_len()];
                src.write_into(&mut out)?;
                return Ok(out);
            }
        }
    }

    #[test]
    fn plays_every_frame_exactly_then_finishes() {
        let (path, frames) = recording("once", 4, 1);
        let mut src = ReplaySource::open(&config(&path, false, false)).unwrap();
        assert_eq!(src.max_frame_bytes(), 32 * 24 * 3);
        for f in &frames {
            assert_eq!(take(&mut src).unwrap(), f.data);
        }
        assert_eq!(take(&mut src), Err(SourceError::Finished));
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn looped_starts_again_with_fresh_numbers() {
        let (path, frames) = recording("loop", 3, 1);
        let mut src = ReplaySource::open(&config(&path, false, true)).unwrap();
        let mut seqs = Vec::new();
        for k in 0..7 {
            let meta = loop {
                if let Some(m) = src.grab(Duration::from_secs(1)).unwrap() {
                    break m;
                }
            };
            seqs.push(meta.seq);
            let mut out = vec![0; meta.min_len()];
            src.write_into(&mut out).unwrap();
            assert_eq!(out, frames[k % 3].data, "frame {k}");
        }
        assert_eq!(seqs, (0..7).collect::<Vec<_>>());
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn realtime_keeps_the_recorded_intervals() {
        let (path, _) = recording("paced", 4, 40);
        let mut src = ReplaySource::open(&config(&path, true, false)).unwrap();
        let mut stamps = Vec::new();
        for _ in 0..4 {
            let meta = loop {
                if let Some(m) = src.grab(Duration::from_millis(10)).unwrap() {
                    break m;
                }
            };
            stamps.push(meta.timestamp_ns);
        }
        let total_ms = (stamps[3] - stamps[0]) as f64 / 1e6;
        // Three 40 ms intervals: never early; late only by scheduling.
        assert!((120.0..200.0).contains(&total_ms), "{total_ms} ms");
        let _ = std::fs::remove_file(&path);
    }

    #[test]
    fn a_missing_or_empty_file_is_a_clear_error() {
        let missing = ReplaySource::open(&config(Path::new("/nonexistent/dive.mcap"), true, false));
        assert!(matches!(missing, Err(SourceError::Fatal(ref e)) if e.contains("cannot open")));
        let (path, _) = recording("empty", 0, 1);
        let empty = ReplaySource::open(&config(&path, true, false));
        assert!(
            matches!(empty, Err(SourceError::Fatal(ref e)) if e.contains("no frames")),
            "{:?}",
            empty.err()
        );
        let _ = std::fs::remove_file(&path);
    }
}
