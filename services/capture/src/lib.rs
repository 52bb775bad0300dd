//! pipetrack capture stage: delivers camera frames to the vision stage.
//!
//! - [`source`]: the [`FrameSource`] trait every source implements, and
//!   the fixed-rate [`source::Pacer`].
//! - [`synthetic`]: the synthetic camera as a source (the fake camera):
//!   the [`synth`] renderer with a pipe that sways over time.
//! - [`folder`]: a folder of images at a rate, and [`folder::load_image`].
//! - [`video`]: a video file (YUV4MPEG2 or Motion JPEG) at a rate.
//! - [`replay`]: a recording (`pipetrack record`, MCAP) at its recorded
//!   rate or as fast as possible.
//! - `v4l2` (cargo feature `camera`): a V4L2 device, mmap streaming,
//!   reopened with backoff when it disappears.
//! - [`simulator`]: the simulator's camera (`pipetrack sim`): frames from
//!   the `sim_camera` topic.
//! - [`convert`]: YUYV, MJPEG, RGB24, BGR24, GRAY8 → RGB8 into a caller
//!   buffer (the loaned shared-memory sample).
//! - [`config`]: the `[capture]` section.
//! - [`synth`]: the synthetic frame generator itself: seeded,
//!   deterministic frames of a pipe on a seabed or a tiled pool floor seen
//!   through water, each with its clean version, a visible-pipe mask and
//!   exact ground truth; the vision stage's accuracy tests run on it.
//!
//! The `pipetrack-capture` binary (`src/main.rs`) publishes the frames of
//! the configured source on the `frames` topic, written straight into
//! loaned iceoryx2 samples.

pub mod config;
pub mod convert;
pub mod folder;
pub mod replay;
pub mod simulator;
pub mod source;
pub mod synth;
pub mod synthetic;
#[cfg(feature = "camera")]
pub mod v4l2;
pub mod video;

use pipetrack_common::iceoryx2::node::Node;
use pipetrack_common::ipc::Ipc;

pub use config::{CaptureConfig, SourceKind};
pub use source::{FrameSource, SourceError};

/// Opens the source `cfg` selects. The simulator's camera subscribes through
/// `node` to `sim_service` (`<prefix>/sim_camera`); the other sources ignore both.
///
/// Errors ([`SourceError::Fatal`]): the folder or device cannot be opened,
/// or `camera` was chosen in a build without the `camera` feature.
pub fn open_source(
    cfg: &CaptureConfig,
    node: &Node<Ipc>,
    sim_service: &str,
) -> Result<Box<dyn FrameSource>, SourceError> {
    match cfg.source {
        SourceKind::Simulator => Ok(Box::new(simulator::SimulatorSource::open(
            node,
            sim_service,
            &cfg.simulator,
        )?)),
        SourceKind::Synthetic => Ok(Box::new(synthetic::SyntheticSource::new(&cfg.synthetic, cfg.fps))),
        SourceKind::Folder => Ok(Box::new(folder::FolderSource::open(&cfg.folder, cfg.fps)?)),
        SourceKind::Video => Ok(Box::new(video::VideoSource::open(&cfg.video, cfg.fps)?)),
        SourceKind::Replay => Ok(Box::new(replay::ReplaySource::open(&cfg.replay)?)),
        #[cfg(feature = "camera")]
        SourceKind::Camera => Ok(Box::new(v4l2::V4l2Source::open(&cfg.camera, cfg.fps)?)),
        #[cfg(not(feature = "camera"))]
        SourceKind::Camera => Err(SourceError::Fatal(
            "source \"camera\" needs pipetrack-capture built with the `camera` feature".into(),
        )),
    }
}
