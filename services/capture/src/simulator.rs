//! The simulator's camera as a source: frames that `pipetrack sim` renders
//! (the ray-cast pool or seabed seen from the simulated robot) arrive on the
//! `sim_camera` topic, and the capture stage publishes each on `frames` as
//! it would a camera's, with the simulator's sequence number and capture
//! time.
//!
//! The frame is held in the simulator's shared memory between
//! [`FrameSource::grab`] and [`FrameSource::write_into`] and copied once
//! into the loaned `frames` sample, as a driver's DMA buffer would be.

use std::time::{Duration, Instant};

use pipetrack_common::iceoryx2::node::Node;
use pipetrack_common::ipc::{FrameInlet, FrameSample, Ipc};
use pipetrack_common::topics::SIM_CAMERA;
use pipetrack_common::PixelFormat;

use crate::config::SimulatorConfig;
use crate::source::{FrameSource, SourceError};

/// Frames from the `sim_camera` topic.
pub struct SimulatorSource {
    inlet: FrameInlet,
    held: Option<FrameSample>,
    max_bytes: usize,
}

impl SimulatorSource {
    /// Subscribes to the simulator's camera on service `name`
    /// (`<prefix>/sim_camera`) through `node`.
    ///
    /// Errors ([`SourceError::Fatal`]): the service cannot be opened (its
    /// bounds differ, iceoryx2 is unusable).
    pub fn open(node: &Node<Ipc>, name: &str, cfg: &SimulatorConfig) -> Result<Self, SourceError> {
        let inlet = FrameInlet::create(node, name, &SIM_CAMERA).map_err(|e| SourceError::Fatal(e.to_string()))?;
        Ok(SimulatorSource {
            inlet,
            held: None,
            max_bytes: cfg.width as usize * cfg.height as usize * PixelFormat::Rgb8.bytes_per_pixel(),
        })
    }
}

impl FrameSource for SimulatorSource {
    fn describe(&self) -> String {
        format!("simulator camera on {}", self.inlet.name())
    }

    fn max_frame_bytes(&self) -> usize {
        self.max_bytes
    }

    fn grab(&mut self, timeout: Duration) -> Result<Option<pipetrack_common::FrameMeta>, SourceError> {
        self.held = None;
        let until = Instant::now() + timeout;
        loop {
            let sample = self.inlet.receive().map_err(|e| SourceError::Lost(e.to_string()))?;
            if let Some(sample) = sample {
                let header = *sample.user_header();
                let meta = header
                    .meta(sample.payload().len())
                    .map_err(|e| SourceError::Frame(format!("simulator frame {}: {e}", header.seq)))?;
                if meta.min_len() > self.max_bytes {
                    return Err(SourceError::Frame(format!(
                        "simulator frame {} of {}x{} exceeds capture.simulator's {} bytes",
                        header.seq, meta.width, meta.height, self.max_bytes
                    )));
                }
                self.held = Some(sample);
                return Ok(Some(meta));
            }
            let left = until.saturating_duration_since(Instant::now());
            if left.is_zero() {
                return Ok(None);
            }
            self.inlet.wait(left);
        }
    }

    fn write_into(&mut self, out: &mut [u8]) -> Result<(), SourceError> {
        let sample = self
            .held
            .take()
            .ok_or_else(|| SourceError::Frame("no simulator frame held".into()))?;
        let src = sample.payload();
        let n = out.len().min(src.len());
        out[..n].copy_from_slice(&src[..n]);
        Ok(())
    }
}
