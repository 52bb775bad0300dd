//! The one interface every frame source implements, and the pacing helper
//! of the sources that run at a configured rate.

use std::fmt;
use std::time::Duration;

use pipetrack_common::ipc::monotonic_ns;
use pipetrack_common::FrameMeta;

/// Why a source delivered no frame.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SourceError {
    /// The device disappeared (unplugged, driver reset): call
    /// [`FrameSource::reopen`] with backoff until it succeeds.
    Lost(String),
    /// This frame is unusable (corrupt JPEG, unreadable file); the next
    /// one may be fine. Counted as an invalid input.
    Frame(String),
    /// A folder without looping has delivered its last image.
    Finished,
    /// The source cannot work (bad configuration, no such device at start).
    Fatal(String),
}

impl fmt::Display for SourceError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            SourceError::Lost(e) => write!(f, "source lost: {e}"),
            SourceError::Frame(e) => write!(f, "bad frame: {e}"),
            SourceError::Finished => write!(f, "source finished"),
            SourceError::Fatal(e) => write!(f, "{e}"),
        }
    }
}

impl std::error::Error for SourceError {}

/// A source of frames: a camera, a folder of images, the synthetic camera.
///
/// Two steps per frame so the sample is loaned only once a frame exists:
/// [`FrameSource::grab`] waits for the next frame and keeps it inside the
/// source; [`FrameSource::write_into`] then converts it, once, into the
/// buffer it is given (the loaned shared-memory sample).
pub trait FrameSource {
    /// One line for logs (`synthetic 640x480 @ 30 fps`, `/dev/video0 YUYV 640x480`).
    fn describe(&self) -> String;

    /// The largest frame this source can deliver, bytes (sizes the frame
    /// publisher's data segment).
    fn max_frame_bytes(&self) -> usize;

    /// Waits at most `timeout` for the next frame. `Ok(Some(meta))`: a frame
    /// is held, described by `meta` (its `seq` is the source's own counter,
    /// gaps meaning frames the source lost; `timestamp_ns` its capture time
    /// on `CLOCK_MONOTONIC`; `stride` the packed row length of the output).
    /// `Ok(None)`: nothing within `timeout`.
    fn grab(&mut self, timeout: Duration) -> Result<Option<FrameMeta>, SourceError>;

    /// Writes the frame of the last successful [`FrameSource::grab`] into
    /// `out`, which is exactly `meta.min_len()` bytes with rows `meta.stride`
    /// apart. Calling it without a held frame is a [`SourceError::Frame`].
    fn write_into(&mut self, out: &mut [u8]) -> Result<(), SourceError>;

    /// Reopens the source after [`SourceError::Lost`]. Sources that cannot
    /// be lost return `Ok(())`.
    fn reopen(&mut self) -> Result<(), SourceError> {
        Ok(())
    }
}

/// [`FrameSource::write_into`] for a source that holds its frame as a
/// packed buffer: copies `held` into `out`, which must be exactly as long;
/// no held frame or a different length is a [`SourceError::Frame`].
pub fn write_held(held: Option<&[u8]>, out: &mut [u8]) -> Result<(), SourceError> {
    let src = held.ok_or_else(|| SourceError::Frame("no frame grabbed".into()))?;
    if out.len() != src.len() {
        return Err(SourceError::Frame(format!(
            "buffer of {} bytes for a {}-byte frame",
            out.len(),
            src.len()
        )));
    }
    out.copy_from_slice(src);
    Ok(())
}

/// A fixed-rate schedule: frame i is due at `start + i / fps`.
///
/// When a frame is taken late by more than one period, the schedule skips
/// ahead (the missed slots are counted, not made up in a burst).
#[derive(Clone, Debug)]
pub struct Pacer {
    period_ns: u64,
    next_ns: u64,
    skipped: u64,
}

impl Pacer {
    /// A schedule at `fps` frames per second (must be > 0), first frame due now.
    pub fn new(fps: f64) -> Self {
        Pacer {
            period_ns: (1e9 / fps).round().max(1.0) as u64,
            next_ns: monotonic_ns(),
            skipped: 0,
        }
    }

    /// Slots skipped because frames were taken too late.
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// Sleeps until the next slot if it is due within `timeout`, then returns
    /// `true` and advances the schedule; returns `false` after sleeping
    /// `timeout` when the slot is further away.
    pub fn wait(&mut self, timeout: Duration) -> bool {
        let now = monotonic_ns();
        let wait = self.next_ns.saturating_sub(now);
        if wait > timeout.as_nanos() as u64 {
            std::thread::sleep(timeout);
            return false;
        }
        if wait > 0 {
            std::thread::sleep(Duration::from_nanos(wait));
        }
        let now = monotonic_ns().max(self.next_ns);
        let late = (now - self.next_ns) / self.period_ns;
        self.skipped += late;
        self.next_ns += (late + 1) * self.period_ns;
        true
    }
}

/// How a lost source came back ([`reopen_with_backoff`]).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Reopened {
    /// Seconds from the loss to the successful reopen: the gap in the frames.
    pub gap_s: f64,
    /// Reopen attempts, the successful one included.
    pub attempts: u32,
}

/// Reopens a lost `source`: waits `backoff.next_delay()` (through `wait`,
/// which returns `false` to abandon, e.g. on a termination request), calls
/// [`FrameSource::reopen`], and repeats until it succeeds. The backoff is
/// reset afterwards. Returns `None` when `wait` abandoned.
///
/// `wait(d)` must sleep about `d`; the capture stage sleeps in
/// heartbeat-sized steps inside it so its heartbeat shows `Degraded`.
pub fn reopen_with_backoff(
    source: &mut dyn FrameSource,
    backoff: &mut pipetrack_common::stage::Backoff,
    mut wait: impl FnMut(Duration) -> bool,
) -> Option<Reopened> {
    let since = std::time::Instant::now();
    backoff.reset();
    let result = loop {
        if !wait(backoff.next_delay()) {
            break None;
        }
        match source.reopen() {
            Ok(()) => {
                break Some(Reopened {
                    gap_s: since.elapsed().as_secs_f64(),
                    attempts: backoff.attempts(),
                })
            }
            Err(e) => tracing::warn!("reopen failed (attempt {}): {e}", backoff.attempts()),
        }
    };
    backoff.reset();
    result
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A source that is lost after `ok_frames` frames and reopens on the
    /// `fail_reopens + 1`-th attempt.
    struct Flaky {
        ok_frames: u32,
        fail_reopens: u32,
        reopens: u32,
    }

    impl FrameSource for Flaky {
        fn describe(&self) -> String {
            "flaky".into()
        }
        fn max_frame_bytes(&self) -> usize {
            3
        }
        fn grab(&mut self, _timeout: Duration) -> Result<Option<FrameMeta>, SourceError> {
            if self.ok_frames == 0 {
                return Err(SourceError::Lost("unplugged".into()));
            }
            self.ok_frames -= 1;
            Ok(Some(
                pipetrack_common::FrameBuf::new(1, 1, pipetrack_common::PixelFormat::Rgb8).meta,
            ))
        }
        fn write_into(&mut self, _out: &mut [u8]) -> Result<(), SourceError> {
            Ok(())
        }
        fn reopen(&mut self) -> Result<(), SourceError> {
            self.reopens += 1;
            if self.reopens <= self.fail_reopens {
                Err(SourceError::Lost("still gone".into()))
            } else {
                self.ok_frames = 1;
                Ok(())
            }
        }
    }

    #[test]
    fn a_lost_source_is_reopened_with_doubling_delays() {
        use pipetrack_common::stage::Backoff;
        let ms = Duration::from_millis;
        let mut src = Flaky {
            ok_frames: 1,
            fail_reopens: 3,
            reopens: 0,
        };
        assert!(src.grab(ms(1)).unwrap().is_some());
        assert!(matches!(src.grab(ms(1)), Err(SourceError::Lost(_))));
        let mut backoff = Backoff::new(ms(10), ms(25));
        let mut waits = Vec::new();
        let r = reopen_with_backoff(&mut src, &mut backoff, |d| {
            waits.push(d);
            true
        })
        .unwrap();
        assert_eq!(waits, [ms(10), ms(20), ms(25), ms(25)]);
        assert_eq!(r.attempts, 4);
        assert!(src.grab(ms(1)).unwrap().is_some(), "frames flow again");
        // Abandoned (termination) while waiting: no reopen attempt.
        let mut gone = Flaky {
            ok_frames: 0,
            fail_reopens: u32::MAX,
            reopens: 0,
        };
        assert_eq!(reopen_with_backoff(&mut gone, &mut backoff, |_| false), None);
        assert_eq!(gone.reopens, 0);
    }

    #[test]
    fn pacer_keeps_the_rate() {
        let mut p = Pacer::new(200.0);
        let t0 = monotonic_ns();
        let mut n = 0;
        while n < 10 {
            if p.wait(Duration::from_millis(50)) {
                n += 1;
            }
        }
        let dt = (monotonic_ns() - t0) as f64 * 1e-9;
        // Frames 0..9 are due at 0..45 ms.
        assert!((0.044..0.2).contains(&dt), "{dt}");
    }

    #[test]
    fn pacer_skips_missed_slots_and_times_out() {
        let mut p = Pacer::new(100.0);
        assert!(p.wait(Duration::from_millis(20)));
        std::thread::sleep(Duration::from_millis(55));
        assert!(p.wait(Duration::from_millis(20)));
        assert!(p.skipped() >= 3, "{}", p.skipped());
        let mut slow = Pacer::new(1.0);
        assert!(slow.wait(Duration::ZERO));
        let t0 = monotonic_ns();
        assert!(!slow.wait(Duration::from_millis(10)));
        assert!(monotonic_ns() - t0 >= 10_000_000);
    }
}
