//! Image kernels, one module per family of operations.
pub mod edges;
pub mod hough;
