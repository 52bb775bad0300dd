//! What the pipetrack stages share: frame and message types, the image
//! geometry convention, configuration loading, the topics the stage
//! processes exchange over iceoryx2 ([`topics`], [`ipc`]) and the runtime
//! every stage binary shares ([`stage`]).
//!
//! Nothing here runs a stage's logic; every stage crate and the `pipetrack` command
//! depend on it, and it depends on no stage.

pub mod detection;
pub mod frame;
pub mod geometry;

pub use detection::{Detection, SearchHint, Segment, Stage, StageTimings};
pub use frame::{Frame, FrameBuf, FrameError, FrameMeta, PixelFormat};

pub mod camera;
pub mod config;
pub mod ipc;
pub mod stage;
pub mod topics;
pub mod track;
pub mod wire;

pub use camera::{CameraModel, FloorLine, FloorPoint};
pub use config::{ConfigError, InvalidConfig};
pub use track::{
    BodyDemand, LegSetpoint, MotionCommand, MotionMode, TrackState, TrackStatus, LEG_COUNT, TRACK_STATE_DIM,
};

/// The iceoryx2 crate every stage uses (one version for the workspace).
pub use iceoryx2;
