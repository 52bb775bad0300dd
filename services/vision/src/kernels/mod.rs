//! Image kernels, one module per family of operations.
pub mod color;
pub mod contrast;
pub mod edges;
pub mod entropy;
pub mod filter;
pub mod hough;
pub mod morphology;
pub mod smooth;
pub mod threshold;
