//! pipetrack motion stage: turns the tracker's estimate into leg commands.
//!
//! **Consumes** one [`TrackState`](pipetrack_common::TrackState) per frame
//! (from the tracker). **Produces** one
//! [`MotionCommand`](pipetrack_common::MotionCommand) per frame: the mode,
//! the body demand (surge, sway, yaw rate), the control errors, and four leg
//! setpoints (hip yaw, nozzle pitch, jet thrust).
//!
//! - [`control`]: heading and cross-track error on the floor, from the image
//!   estimate through the [`CameraModel`](pipetrack_common::CameraModel), and
//!   the look-ahead bearing that combines them.
//! - [`pid`]: PID with anti-windup, filtered derivative on the measurement,
//!   output and rate limits.
//! - [`Controller`]: the follow → hold → search → stop mode machine around
//!   two PID loops (yaw rate on the look-ahead bearing, sway on the
//!   cross-track error).
//! - [`mixer`]: body demand → four legs × (two joints, thrust), with
//!   saturation, and the inverse (legs → body force and torque) for the simulator.
//! - [`MotionConfig`]: the `[motion]` configuration section.
//!
//! ```
//! use pipetrack_common::{CameraModel, MotionMode, TrackState, TrackStatus};
//! use pipetrack_motion::{Controller, MotionConfig};
//!
//! let mut ctl = Controller::new(MotionConfig::default(), CameraModel::default()).unwrap();
//! let track = TrackState {
//!     status: TrackStatus::Tracking,
//!     measured: true,
//!     offset_px: 40.0,
//!     width_px: 85.0,
//!     ..TrackState::default()
//! };
//! let cmd = ctl.step(&track);
//! assert_eq!(cmd.mode, MotionMode::Follow);
//! assert!(cmd.cross_track_m > 0.0); // the pipe is to the right
//! ```

pub mod config;
pub mod control;
mod controller;
pub mod link;
pub mod mixer;
pub mod pid;

pub use config::MotionConfig;
pub use control::{control_errors, ControlErrors};
pub use controller::Controller;
pub use mixer::{MixOutput, Mixer, MixerConfig, PlanarWrench, Wrench};
pub use pid::{Pid, PidConfig};
