//! pipetrack's vision stage: camera frames in, pipe [`Detection`]s out.
//!
//! - Consumes: frames (`pipetrack_common::Frame`: RGB8, BGR8 or GRAY8, any
//!   size) and, optionally, the tracker's [`SearchHint`] for where to look.
//! - Produces: one [`Detection`] per frame: whether a pipe was found, its two
//!   edges, the axis angle and offset and the width in the convention of
//!   `docs/CONVENTIONS.md`, a confidence, and per-stage timings.
//!
//! Two detectors sit behind [`PipeDetector`]: [`paper`], the source study's
//! chain stage for stage, and [`robust`] (the default), which pairs
//! opposite-polarity edges and verifies the pipe's interior against the bed
//! on both sides. Both are built from the [`kernels`], each a documented,
//! OpenCV-checked image operation writing into reusable [`Plane`]s, so a
//! detector allocates nothing per frame once warmed up.
//!
//! [`Detection`]: pipetrack_common::Detection
//! [`SearchHint`]: pipetrack_common::SearchHint

pub mod detector;
pub mod kernels;
pub mod paper;
pub mod plane;
pub mod robust;

pub use detector::{Method, PipeDetector, VisionParams};
pub use plane::Plane;
