//! What the pipetrack stages share: frame and message types, the image
//! geometry convention, and configuration loading.
//!
//! Nothing here runs a stage; every stage crate and the `pipetrack` command
//! depend on it, and it depends on no stage.

pub mod detection;
pub mod frame;
pub mod geometry;

pub use detection::{Detection, SearchHint, Segment, Stage, StageTimings};
pub use frame::{Frame, FrameBuf, FrameError, FrameMeta, PixelFormat};
