//! Evaluation of pipetrack's detectors: accuracy against hand labels and
//! synthetic ground truth, and comparisons with the OpenCV yardstick
//! (`shared/reference/opencv_reference.py`).
//!
//! This crate is no stage: the `pipetrack eval` and `pipetrack bench`
//! commands and the accuracy tests use it.

pub mod images;
pub mod labels;
pub mod quality;
pub mod reference;
pub mod score;
pub mod sequence;
pub mod synthetic;
pub mod visibility;

pub use images::load_frame;
pub use labels::{read_labels, Label};
pub use score::{judge, Outcome, Tolerance};
