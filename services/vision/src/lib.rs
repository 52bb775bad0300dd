//! pipetrack vision stage: frames in, [`pipetrack_common::Detection`] out.
//!
//! (crate doc to be completed)

pub mod kernels;
pub mod plane;

pub use plane::Plane;
