//! pipetrack tracker stage: holds a steady estimate of the pipe through bad
//! frames.
//!
//! **Consumes** one [`Detection`](pipetrack_common::Detection) per frame (from
//! the vision stage), in capture order. **Produces** one
//! [`TrackState`](pipetrack_common::TrackState) per frame: status
//! (lost / acquiring / tracking / coasting), filtered angle, offset and width
//! with their rates, the covariance diagonal, the innovation and its
//! Mahalanobis distance, frames since the last accepted detection, the
//! rejection count, and the [`SearchHint`](pipetrack_common::SearchHint) the
//! detector should use on the next frame.
//!
//! - [`kalman`]: the constant-velocity Kalman filter (fixed-size nalgebra,
//!   Joseph-form update, angle innovations modulo 180°).
//! - [`Tracker`]: Mahalanobis gating, coasting, loss by timeout or
//!   covariance growth, confirmation of new tracks and clean reacquisition.
//! - [`TrackerConfig`]: the `[tracker]` configuration section.
//!
//! Driving it frame by frame:
//! ```
//! use pipetrack_common::{Detection, TrackStatus};
//! use pipetrack_tracker::{Tracker, TrackerConfig};
//!
//! let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
//! for i in 0..5u64 {
//!     let det = Detection {
//!         seq: i,
//!         timestamp_ns: i * 33_333_333,
//!         width: 640,
//!         height: 480,
//!         found: true,
//!         angle_deg: 2.0,
//!         offset_px: 40.0,
//!         width_px: 85.0,
//!         confidence: 0.9,
//!         ..Detection::default()
//!     };
//!     let state = tracker.update(&det);
//!     // Give `state.hint` to the detector for the next frame.
//!     if i >= 2 {
//!         assert_eq!(state.status, TrackStatus::Tracking);
//!     }
//! }
//! ```

pub mod config;
pub mod kalman;
mod tracker;

pub use config::TrackerConfig;
pub use tracker::{LossReason, Tracker};
