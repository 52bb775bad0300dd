//! The synthetic camera as a [`FrameSource`]: the fake camera of
//! `pipetrack up` and of the integration tests.
//!
//! One scene is drawn at start ([`SceneSpec::random_with`], pipe forced
//! present, then made straight and untapered); every frame moves its pipe
//! by [`pipe_at`] of the frame's capture time and re-seeds the sensor noise,
//! then renders with [`render`]. Because the motion is a function of
//! `CLOCK_MONOTONIC`, a restarted capture stage continues the same motion,
//! and an observer that knows the configuration knows where the pipe is in
//! every frame from its timestamp alone.

use std::time::Duration;

use pipetrack_common::FrameMeta;

use crate::config::SyntheticConfig;
use crate::source::{FrameSource, Pacer, SourceError};
use crate::synth::{render, SceneSpec, SynthFrame};

/// Where the pipe is at time `t_s` (seconds of `CLOCK_MONOTONIC`):
/// `(angle_deg, offset_px)` in the convention of `docs/CONVENTIONS.md`.
///
/// offset = A·(width/640)·sin(2πt/P), angle = B·cos(2πt/P), with A =
/// `offset_amplitude_px`, B = `angle_amplitude_deg`, P = `period_s`.
pub fn pipe_at(cfg: &SyntheticConfig, t_s: f64) -> (f64, f64) {
    let phase = std::f64::consts::TAU * t_s / cfg.period_s;
    let offset = cfg.offset_amplitude_px * cfg.width as f64 / 640.0 * phase.sin();
    let angle = cfg.angle_amplitude_deg * phase.cos();
    (angle, offset)
}

/// The synthetic camera at a fixed rate.
pub struct SyntheticSource {
    cfg: SyntheticConfig,
    fps: f64,
    spec: SceneSpec,
    out: SynthFrame,
    pacer: Pacer,
    seq: u64,
    held: Option<FrameMeta>,
    render_ns: u64,
}

impl SyntheticSource {
    /// A synthetic camera with `cfg` at `fps` frames per second.
    pub fn new(cfg: &SyntheticConfig, fps: f64) -> Self {
        let mut spec = SceneSpec::random_with(cfg.seed, cfg.level, cfg.width, cfg.height, None, Some(true));
        if let Some(p) = spec.pipe.as_mut() {
            p.curvature = 0.0;
            p.taper = 0.0;
        }
        SyntheticSource {
            cfg: cfg.clone(),
            fps,
            out: SynthFrame::new(cfg.width, cfg.height),
            spec,
            pacer: Pacer::new(fps),
            seq: 0,
            held: None,
            render_ns: 0,
        }
    }

    /// Renders the frame of time `t_s` (seconds of `CLOCK_MONOTONIC`, the
    /// pipe placed by [`pipe_at`]) with the sensor noise of frame number
    /// `seq`, without pacing or stamping (the benchmarks use it to get the
    /// camera's frames at chosen times); the result is [`last`](Self::last).
    pub fn render_at(&mut self, t_s: f64, seq: u64) -> &SynthFrame {
        let (angle, offset) = pipe_at(&self.cfg, t_s);
        let (cx, cy) = pipetrack_common::geometry::image_centre(self.cfg.width as usize, self.cfg.height as usize);
        if let Some(p) = self.spec.pipe.as_mut() {
            p.anchor = [cx + offset, cy];
            p.angle_deg = angle;
        }
        self.spec.sensor.seed = self.cfg.seed ^ seq.wrapping_mul(0x9E37_79B9_7F4A_7C15);
        render(&self.spec, &mut self.out);
        &self.out
    }

    /// The last rendered frame with its truth.
    pub fn last(&self) -> &SynthFrame {
        &self.out
    }
}

impl FrameSource for SyntheticSource {
    fn describe(&self) -> String {
        format!(
            "synthetic {}x{} {:?} seed {} @ {} fps",
            self.cfg.width, self.cfg.height, self.cfg.level, self.cfg.seed, self.fps
        )
    }

    fn max_frame_bytes(&self) -> usize {
        self.cfg.width as usize * self.cfg.height as usize * 3
    }

    fn grab(&mut self, timeout: Duration) -> Result<Option<FrameMeta>, SourceError> {
        self.held = None;
        if !self.pacer.wait(timeout) {
            return Ok(None);
        }
        // A camera delivers a frame when it is complete: the frame is
        // stamped when rendering ends, and the pipe is placed where it is at
        // that time, predicted from the previous frame's render time.
        let start = pipetrack_common::ipc::monotonic_ns();
        self.render_at((start + self.render_ns) as f64 * 1e-9, self.seq);
        let t = pipetrack_common::ipc::monotonic_ns();
        self.render_ns = t - start;
        let meta = FrameMeta {
            seq: self.seq + self.pacer.skipped(),
            timestamp_ns: t,
            ..self.out.frame.meta
        };
        self.seq += 1;
        self.held = Some(meta);
        Ok(Some(meta))
    }

    fn write_into(&mut self, out: &mut [u8]) -> Result<(), SourceError> {
        // The renderer keeps its own buffers (they carry state between
        // frames), so this is the one copy of the synthetic camera.
        let held = self.held.map(|meta| &self.out.frame.data[..meta.min_len()]);
        crate::source::write_held(held, out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn pipe_motion_follows_the_formula() {
        let cfg = SyntheticConfig::default();
        let (a0, o0) = pipe_at(&cfg, 0.0);
        assert!((a0 - 12.0).abs() < 1e-12 && o0.abs() < 1e-12);
        let (a1, o1) = pipe_at(&cfg, 2.0);
        assert!(a1.abs() < 1e-9 && (o1 - 120.0).abs() < 1e-9);
        let half = SyntheticConfig {
            width: 320,
            ..cfg.clone()
        };
        assert!((pipe_at(&half, 2.0).1 - 60.0).abs() < 1e-9);
    }

    #[test]
    fn frames_carry_the_pipe_of_their_timestamp() {
        let cfg = SyntheticConfig {
            width: 160,
            height: 120,
            ..SyntheticConfig::default()
        };
        let mut src = SyntheticSource::new(&cfg, 100.0);
        let meta = loop {
            if let Some(m) = src.grab(Duration::from_millis(50)).unwrap() {
                break m;
            }
        };
        assert_eq!((meta.width, meta.height, meta.seq), (160, 120, 0));
        let (angle, offset) = pipe_at(&cfg, meta.timestamp_ns as f64 * 1e-9);
        let t = src.last().truth.clone();
        assert!(t.pipe_present);
        // The first frame has no render time to predict from: the pipe is
        // where it was when rendering began, ≤ 1 px away at this sway speed.
        assert!((t.angle_deg - angle).abs() < 0.5, "{t:?} vs {angle}");
        assert!((t.offset_px - offset).abs() < 1.5, "{t:?} vs {offset}");
        let mut buf = vec![0u8; meta.min_len()];
        src.write_into(&mut buf).unwrap();
        assert_eq!(buf, src.last().frame.data);
        assert!(src.write_into(&mut buf[1..]).is_err());
    }
}
