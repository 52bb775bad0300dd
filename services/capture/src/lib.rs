//! pipetrack capture stage: delivers camera frames to the vision stage.
//!
//! Today it holds the synthetic camera ([`synth`]): seeded, deterministic
//! frames of a pipe on a seabed or a tiled pool floor seen through water,
//! each with its clean version, a visible-pipe mask and exact ground truth
//! in the `pipetrack_common::geometry` convention. It is what the accuracy
//! tests of the vision stage run on, and the water/optics model is meant to
//! become the simulator's camera. Real sources (V4L2 devices, folders of
//! images) will be added here later, delivering the same
//! `pipetrack_common::FrameBuf`s.

pub mod synth;
