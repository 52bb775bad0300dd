//! pipetrack-sim: the simulated world the robot follows pipes in — a pool or
//! a seabed with a pipe lying on the floor, the water above it, the robot
//! (a 350 mm sphere with four water-jet legs) and its camera — for the
//! closed-loop simulator `pipetrack sim`.
//!
//! This crate is not a stage: it is the *world* the stages run against. The
//! fake camera renders its frames with [`SimCamera`]; the fake legs feed the
//! setpoints they receive to a [`Robot`]; [`run_inprocess`] closes the loop
//! in one process, calling the stages' libraries (detector, tracker,
//! controller) directly, as the development tool and the reference the
//! multi-process run is checked against.
//!
//! - [`scenario`]: the TOML scenario files (schema, validation, the built-in
//!   default [`DEFAULT_SCENARIO_TOML`]).
//! - [`world`]: the pipe's centreline ([`PipePath`]), burial, turbidity and
//!   current ([`World`]), and the water and sensor settings for the
//!   synthetic generator's image model.
//! - [`robot`]: planar rigid-body dynamics with added mass, drag, jet limits
//!   and actuator delay and lag, driven through the mixer's inverse
//!   ([`RobotPhysics`] documents the reasoning behind every constant).
//! - [`camera`]: the ray-cast renderer and the image-space truth
//!   ([`ImageTruth`]).
//! - [`texture`]: baked floor textures.
//! - [`run`]: the in-process closed loop, the [`Scorer`] behind every
//!   [`RunReport`].
//! - [`live`]: the closed loop with the four stage processes
//!   ([`run_live`], what `pipetrack sim` runs): the simulator as camera
//!   (`sim_camera`, `sim_truth`) and as the fake leg controller's robot.
//! - [`plot`]: PNG plots (top view, heading over time) with a built-in
//!   bitmap font ([`font`]).
//!
//! ```no_run
//! use pipetrack_sim::{run_inprocess, RunOptions, Scenario};
//!
//! let sc = Scenario::builtin_default();
//! let report = run_inprocess(&sc, &RunOptions::default()).unwrap();
//! println!("{}", pipetrack_sim::format_table(&[report]));
//! ```

pub mod camera;
pub mod font;
pub mod live;
pub mod plot;
pub mod robot;
pub mod run;
pub mod scenario;
pub mod texture;
pub mod world;

pub use camera::{ImageTruth, SimCamera};
pub use live::{run_live, LiveOptions, LiveReport, LiveStats, Pacing};
pub use robot::{Robot, RobotPhysics, RobotState};
pub use run::{format_table, run_inprocess, RunOptions, RunReport, Scorer, TraceSample};
pub use scenario::{Scenario, ScenarioError, WorldKind, DEFAULT_SCENARIO_TOML};
pub use world::{PipePath, World};
