//! Scenarios: one TOML file describes a run (the world, the water, the pipe,
//! the robot's start and speed, the camera, the robot's physics).
//!
//! # Schema
//! ```toml
//! name = "pool-straight"          # required, non-empty
//! description = "…"               # optional
//! duration_s = 60.0               # required, (0, 3600]
//! seed = 1                        # optional, default 1: floor texture, noise, snow
//! fps = 30.0                      # optional, camera frame rate, [1, 120], default 30
//! [world]
//! kind = "pool"                   # "pool" (tiled floor, walls) or "seabed" (sand, rocks, ripples)
//! size_m = [2.87, 2.01, 1.00]     # length (x), width (y), depth; each > 0. In a pool the
//!                                 # floor is [0, length]×[0, width]; on a seabed it only sets the plots.
//! tile_m = 0.15                   # optional, pool tile size, [0.02, 1]
//! rocks_per_m2 = 0.6              # optional, seabed rock density, [0, 20]
//! ripple_period_m = 0.12          # optional, seabed sand ripples (0 = none), 0 or [0.02, 2]
//! [water]                         # optional section
//! turbidity = 0.2                 # 0 clear … 1 murky, default 0.1
//! current_m_s = [0.0, 0.0]        # world x, y; |current| ≤ 1 m/s, default still
//! murky = [{ centre_m = [5.0, 1.0], radius_m = 1.5, turbidity = 0.7 }]   # optional patches
//! [pipe]
//! points_m = [[0.3, 1.0], [2.6, 1.0]]   # polyline on the floor, world frame, ≥ 2 points,
//!                                       # consecutive points ≥ 1 cm apart
//! diameter_m = 0.05               # (0, 0.5] and below the camera altitude
//! colour = "white"                # white, grey, black, yellow, orange, green
//! buried_m = []                   # [[from, to], …] metres from the pipe's start, 0 ≤ from < to ≤ length
//! bend_radius_m = 0.0             # optional: corners rounded with arcs of this radius (0 = sharp)
//! [robot]
//! start = [0.3, 0.8, 10.0]        # x, y in metres, heading in degrees from +x toward +y
//! altitude_m = 0.45               # camera height above the floor, (0.1, 5]; in a pool < depth
//! speed_m_s = 0.08                # cruise speed along the pipe, (0, 1]
//! [camera]                        # optional: pipetrack_common::CameraModel fields except height_m
//! hfov_deg = 60.0
//! pitch_deg = 45.0
//! [physics]                       # optional: crate::robot::RobotPhysics fields
//! ```
//!
//! # World frame
//! x and y lie on the floor, z points down (so the frame is right-handed and
//! matches the robot's x-forward, y-right, z-down body frame): a heading is
//! measured from +x toward +y, and a positive yaw rate (turning right, as in
//! `BodyDemand`) increases it. Seen from above, +y is 90° clockwise from +x.
//!
//! # Errors
//! Unknown keys, missing required keys and wrong types are reported by the
//! TOML parser with the key's dotted path ([`ScenarioError::Parse`]);
//! impossible values by [`Scenario::validate`] with the key's dotted path
//! ([`ScenarioError::Invalid`]).

use std::fmt;
use std::path::Path;

use pipetrack_common::CameraModel;
use serde::{Deserialize, Serialize};

use crate::robot::RobotPhysics;

/// The built-in default scenario (`scenarios/pool-straight.toml`): the source
/// study's 2.87 × 2.01 × 1.00 m pool with a straight white water pipe in
/// still water.
pub const DEFAULT_SCENARIO_TOML: &str = include_str!("../scenarios/pool-straight.toml");

/// A whole run's description (module docs for the schema).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Short name, used in tables and file names.
    pub name: String,
    /// Free text.
    #[serde(default)]
    pub description: String,
    /// Longest simulated time, seconds.
    pub duration_s: f64,
    /// Seed of the floor texture, the sensor noise and the marine snow.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Camera frame rate, frames per second.
    #[serde(default = "default_fps")]
    pub fps: f64,
    /// The pool or seabed.
    pub world: WorldSection,
    /// The water.
    #[serde(default)]
    pub water: WaterSection,
    /// The pipe.
    pub pipe: PipeSection,
    /// The robot's start and speed.
    pub robot: RobotSection,
    /// The camera (its height comes from `robot.altitude_m`).
    #[serde(default)]
    pub camera: CameraSection,
    /// The robot's physical constants.
    #[serde(default)]
    pub physics: RobotPhysics,
}

fn default_seed() -> u64 {
    1
}

fn default_fps() -> f64 {
    30.0
}

/// Kind of floor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WorldKind {
    /// A tiled pool floor bounded by tiled walls.
    Pool,
    /// An unbounded sandy seabed with rocks and ripples.
    Seabed,
}

/// `[world]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldSection {
    /// Pool or seabed.
    pub kind: WorldKind,
    /// Length (x), width (y) and depth, metres.
    pub size_m: [f64; 3],
    /// Pool tile edge, metres. Default 0.15.
    #[serde(default = "default_tile")]
    pub tile_m: f64,
    /// Seabed rocks per square metre. Default 0.6.
    #[serde(default = "default_rocks")]
    pub rocks_per_m2: f64,
    /// Seabed ripple wavelength, metres (0 = flat sand). Default 0.12.
    #[serde(default = "default_ripple")]
    pub ripple_period_m: f64,
}

fn default_tile() -> f64 {
    0.15
}
fn default_rocks() -> f64 {
    0.6
}
fn default_ripple() -> f64 {
    0.12
}

/// A local patch of murkier water.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MurkyPatch {
    /// Centre on the floor, world frame, metres.
    pub centre_m: [f64; 2],
    /// Radius, metres (> 0); the turbidity blends in smoothly over the outer third.
    pub radius_m: f64,
    /// Turbidity at the centre, [0, 1].
    pub turbidity: f64,
}

/// `[water]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WaterSection {
    /// Background turbidity, 0 clear … 1 murky.
    pub turbidity: f64,
    /// Uniform current, world (x, y), m/s.
    pub current_m_s: [f64; 2],
    /// Murkier patches; the turbidity at a point is the largest of the
    /// background and every patch's blended value there.
    pub murky: Vec<MurkyPatch>,
}

impl Default for WaterSection {
    fn default() -> Self {
        WaterSection {
            turbidity: 0.1,
            current_m_s: [0.0, 0.0],
            murky: Vec::new(),
        }
    }
}

/// Pipe colours (linear albedo of each in [`PipeColour::albedo`]).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum PipeColour {
    White,
    Grey,
    Black,
    Yellow,
    Orange,
    Green,
}

impl PipeColour {
    /// Linear RGB albedo (the synthetic generator's pipe colours).
    pub fn albedo(self) -> [f32; 3] {
        match self {
            PipeColour::White => [0.75, 0.75, 0.72],
            PipeColour::Grey => [0.30, 0.31, 0.32],
            PipeColour::Black => [0.035, 0.035, 0.04],
            PipeColour::Yellow => [0.75, 0.55, 0.04],
            PipeColour::Orange => [0.80, 0.25, 0.03],
            PipeColour::Green => [0.08, 0.30, 0.10],
        }
    }
}

/// `[pipe]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PipeSection {
    /// Polyline on the floor, world frame, metres.
    pub points_m: Vec<[f64; 2]>,
    /// Outer diameter, metres. Default 0.05.
    #[serde(default = "default_diameter")]
    pub diameter_m: f64,
    /// Colour. Default white.
    #[serde(default = "default_colour")]
    pub colour: PipeColour,
    /// Buried stretches [from, to], metres along the (rounded) pipe from its start.
    #[serde(default)]
    pub buried_m: Vec<[f64; 2]>,
    /// Radius of the arcs that round the polyline's corners, metres (0 = sharp).
    #[serde(default)]
    pub bend_radius_m: f64,
}

fn default_diameter() -> f64 {
    0.05
}
fn default_colour() -> PipeColour {
    PipeColour::White
}

/// `[robot]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RobotSection {
    /// x, y (metres) and heading (degrees from +x toward +y).
    pub start: [f64; 3],
    /// Camera height above the floor, metres. Default 0.45.
    #[serde(default = "default_altitude")]
    pub altitude_m: f64,
    /// Cruise speed along the pipe, m/s (the controller's follow speed). Default 0.08.
    #[serde(default = "default_speed")]
    pub speed_m_s: f64,
}

fn default_altitude() -> f64 {
    0.45
}
fn default_speed() -> f64 {
    0.08
}

/// `[camera]`: the [`CameraModel`] fields except `height_m` (which is
/// `robot.altitude_m`). Defaults are [`CameraModel::default`]'s.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraSection {
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Horizontal field of view, degrees.
    pub hfov_deg: f64,
    /// Downward pitch, degrees.
    pub pitch_deg: f64,
    /// Optical centre ahead of the sphere's centre, metres.
    pub x_forward_m: f64,
}

impl Default for CameraSection {
    fn default() -> Self {
        let c = CameraModel::default();
        CameraSection {
            width: c.width,
            height: c.height,
            hfov_deg: c.hfov_deg,
            pitch_deg: c.pitch_deg,
            x_forward_m: c.x_forward_m,
        }
    }
}

/// Why a scenario could not be loaded.
#[derive(Debug)]
pub enum ScenarioError {
    /// The file could not be read.
    Io { origin: String, error: std::io::Error },
    /// Not TOML, or not this schema (unknown or missing key, wrong type);
    /// `key` is the dotted path of the offending key where it could be found.
    Parse {
        origin: String,
        key: Option<String>,
        message: String,
    },
    /// A value that parsed but is impossible; `key` is its dotted path.
    Invalid {
        origin: String,
        key: String,
        reason: String,
    },
}

impl ScenarioError {
    /// The dotted path of the key the error is about, if known.
    pub fn key(&self) -> Option<&str> {
        match self {
            ScenarioError::Io { .. } => None,
            ScenarioError::Parse { key, .. } => key.as_deref(),
            ScenarioError::Invalid { key, .. } => Some(key),
        }
    }
}

impl fmt::Display for ScenarioError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ScenarioError::Io { origin, error } => write!(f, "scenario `{origin}`: cannot read: {error}"),
            ScenarioError::Parse { origin, key, message } => match key {
                Some(k) => write!(f, "scenario `{origin}`: key `{k}`: {message}"),
                None => write!(f, "scenario `{origin}`: {message}"),
            },
            ScenarioError::Invalid { origin, key, reason } => write!(f, "scenario `{origin}`: `{key}` {reason}"),
        }
    }
}

impl std::error::Error for ScenarioError {}

/// An impossible value: its key and why.
fn bad(key: impl Into<String>, reason: impl Into<String>) -> (String, String) {
    (key.into(), reason.into())
}

fn finite_in(key: &str, v: f64, lo: f64, hi: f64, lo_open: bool) -> Result<(), (String, String)> {
    let ok = v.is_finite() && (if lo_open { v > lo } else { v >= lo }) && v <= hi;
    if ok {
        Ok(())
    } else {
        let l = if lo_open { "(" } else { "[" };
        Err(bad(key, format!("must be in {l}{lo}, {hi}], got {v}")))
    }
}

impl Scenario {
    /// The built-in default ([`DEFAULT_SCENARIO_TOML`]), parsed and validated.
    pub fn builtin_default() -> Scenario {
        Scenario::from_toml_str(DEFAULT_SCENARIO_TOML, "built-in default").expect("the built-in scenario is valid")
    }

    /// Reads and validates the scenario file at `path` (errors as
    /// [`Scenario::from_toml_str`], plus [`ScenarioError::Io`]).
    pub fn load(path: &Path) -> Result<Scenario, ScenarioError> {
        let origin = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|error| ScenarioError::Io {
            origin: origin.clone(),
            error,
        })?;
        Scenario::from_toml_str(&text, &origin)
    }

    /// Parses and validates a scenario; `origin` names the text in errors.
    ///
    /// Errors: [`ScenarioError::Parse`] for TOML syntax, unknown keys,
    /// missing required keys and wrong types (the key's dotted path is
    /// recovered from the parser's message and the position of the error:
    /// the innermost `[table]` header above it plus the key named or found
    /// there); [`ScenarioError::Invalid`] for the first impossible value
    /// ([`Scenario::validate`]).
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Scenario, ScenarioError> {
        let sc: Scenario = toml::from_str(text).map_err(|e: toml::de::Error| ScenarioError::Parse {
            origin: origin.to_string(),
            key: error_key(text, &e),
            message: e.message().trim().replace('\n', " "),
        })?;
        sc.validate().map_err(|(key, reason)| ScenarioError::Invalid {
            origin: origin.to_string(),
            key,
            reason,
        })?;
        Ok(sc)
    }

    /// The camera model the renderer and the controller share: the
    /// `[camera]` fields with `height_m` = `robot.altitude_m`.
    pub fn camera_model(&self) -> CameraModel {
        CameraModel {
            width: self.camera.width,
            height: self.camera.height,
            hfov_deg: self.camera.hfov_deg,
            pitch_deg: self.camera.pitch_deg,
            height_m: self.robot.altitude_m,
            x_forward_m: self.camera.x_forward_m,
        }
    }

    /// Checks every value is possible; returns the first failure as (dotted
    /// key, reason). Rules, in order:
    /// - `name` non-empty; `duration_s` in (0, 3600]; `fps` in [1, 120];
    /// - `world.size_m` each finite and > 0 and ≤ 10 000; `world.tile_m` in
    ///   [0.02, 1]; `world.rocks_per_m2` in [0, 20]; `world.ripple_period_m`
    ///   0 or in [0.02, 2];
    /// - `water.turbidity` in [0, 1]; `water.current_m_s` finite with
    ///   magnitude ≤ 1; each `water.murky[i]`: centre finite, radius in
    ///   (0, 1000], turbidity in [0, 1];
    /// - `pipe.points_m` at least 2, finite, consecutive points ≥ 0.01 m
    ///   apart, and in a pool inside the floor [0, length]×[0, width];
    ///   `pipe.diameter_m` in (0, 0.5] and below `robot.altitude_m`;
    ///   `pipe.bend_radius_m` in [0, 100]; each `pipe.buried_m[i]` = [from, to]
    ///   with 0 ≤ from < to ≤ the pipe's length (after rounding the corners);
    /// - `robot.start` finite, in a pool with the sphere (radius
    ///   `physics.diameter_m`/2) inside the walls; `robot.altitude_m` in
    ///   (0.1, 5] and in a pool below the depth; `robot.speed_m_s` in (0, 1];
    /// - the camera ([`CameraModel::validate`], keys `camera.*`), and its
    ///   top row must meet the floor at least 2° below the horizon
    ///   (`camera.pitch_deg` − half the vertical field of view ≥ 2°);
    /// - the physics ([`RobotPhysics::validate`], keys `physics.*`).
    pub fn validate(&self) -> Result<(), (String, String)> {
        if self.name.trim().is_empty() {
            return Err(bad("name", "must not be empty"));
        }
        finite_in("duration_s", self.duration_s, 0.0, 3600.0, true)?;
        finite_in("fps", self.fps, 1.0, 120.0, false)?;
        for (i, &v) in self.world.size_m.iter().enumerate() {
            finite_in(&format!("world.size_m[{i}]"), v, 0.0, 10_000.0, true)?;
        }
        finite_in("world.tile_m", self.world.tile_m, 0.02, 1.0, false)?;
        finite_in("world.rocks_per_m2", self.world.rocks_per_m2, 0.0, 20.0, false)?;
        if self.world.ripple_period_m != 0.0 {
            finite_in("world.ripple_period_m", self.world.ripple_period_m, 0.02, 2.0, false)?;
        }
        finite_in("water.turbidity", self.water.turbidity, 0.0, 1.0, false)?;
        let c = self.water.current_m_s;
        if !(c[0].is_finite() && c[1].is_finite() && c[0].hypot(c[1]) <= 1.0) {
            return Err(bad(
                "water.current_m_s",
                format!("must be finite with magnitude ≤ 1 m/s, got {c:?}"),
            ));
        }
        for (i, m) in self.water.murky.iter().enumerate() {
            if !(m.centre_m[0].is_finite() && m.centre_m[1].is_finite()) {
                return Err(bad(format!("water.murky[{i}].centre_m"), "must be finite"));
            }
            finite_in(&format!("water.murky[{i}].radius_m"), m.radius_m, 0.0, 1000.0, true)?;
            finite_in(&format!("water.murky[{i}].turbidity"), m.turbidity, 0.0, 1.0, false)?;
        }
        let pool = self.world.kind == WorldKind::Pool;
        let [len, wid, depth] = self.world.size_m;
        let pts = &self.pipe.points_m;
        if pts.len() < 2 {
            return Err(bad(
                "pipe.points_m",
                format!("needs at least 2 points, got {}", pts.len()),
            ));
        }
        for (i, p) in pts.iter().enumerate() {
            if !(p[0].is_finite() && p[1].is_finite()) {
                return Err(bad(format!("pipe.points_m[{i}]"), "must be finite"));
            }
            if pool && !(p[0] >= 0.0 && p[0] <= len && p[1] >= 0.0 && p[1] <= wid) {
                return Err(bad(
                    format!("pipe.points_m[{i}]"),
                    format!("{p:?} lies outside the pool floor [0, {len}]×[0, {wid}]"),
                ));
            }
            if i > 0 {
                let q = pts[i - 1];
                if (p[0] - q[0]).hypot(p[1] - q[1]) < 0.01 {
                    return Err(bad(
                        format!("pipe.points_m[{i}]"),
                        "is less than 0.01 m from the previous point",
                    ));
                }
            }
        }
        finite_in("pipe.diameter_m", self.pipe.diameter_m, 0.0, 0.5, true)?;
        if self.pipe.diameter_m >= self.robot.altitude_m {
            return Err(bad(
                "pipe.diameter_m",
                format!(
                    "must be below robot.altitude_m ({}), got {}",
                    self.robot.altitude_m, self.pipe.diameter_m
                ),
            ));
        }
        finite_in("pipe.bend_radius_m", self.pipe.bend_radius_m, 0.0, 100.0, false)?;
        let length = crate::world::PipePath::new(pts, self.pipe.bend_radius_m).length();
        for (i, b) in self.pipe.buried_m.iter().enumerate() {
            if !(b[0].is_finite() && b[1].is_finite() && b[0] >= 0.0 && b[0] < b[1] && b[1] <= length + 1e-9) {
                return Err(bad(
                    format!("pipe.buried_m[{i}]"),
                    format!("must be [from, to] with 0 ≤ from < to ≤ {length:.3} (the pipe's length), got {b:?}"),
                ));
            }
        }
        let s = self.robot.start;
        if !(s[0].is_finite() && s[1].is_finite() && s[2].is_finite()) {
            return Err(bad("robot.start", "must be finite"));
        }
        let r = 0.5 * self.physics.diameter_m;
        if pool && !(s[0] >= r && s[0] <= len - r && s[1] >= r && s[1] <= wid - r) {
            return Err(bad(
                "robot.start",
                format!(
                    "the sphere (radius {r} m) at ({}, {}) does not fit inside the pool",
                    s[0], s[1]
                ),
            ));
        }
        finite_in("robot.altitude_m", self.robot.altitude_m, 0.1, 5.0, true)?;
        if pool && self.robot.altitude_m >= depth {
            return Err(bad(
                "robot.altitude_m",
                format!("must be below the pool depth ({depth}), got {}", self.robot.altitude_m),
            ));
        }
        finite_in("robot.speed_m_s", self.robot.speed_m_s, 0.0, 1.0, true)?;
        let cam = self.camera_model();
        cam.validate().map_err(|e| {
            let key = match e.field {
                "camera.height_m" => "robot.altitude_m".to_string(),
                "camera.width/height" => "camera.width".to_string(),
                f => f.to_string(),
            };
            bad(key, e.reason)
        })?;
        let half_vfov = ((cam.height as f64 / 2.0) / cam.focal_px()).atan().to_degrees();
        if cam.pitch_deg - half_vfov < 2.0 {
            return Err(bad(
                "camera.pitch_deg",
                format!(
                    "the top row must look at least 2° below the horizon: pitch {} − half vertical FOV {half_vfov:.1} < 2",
                    cam.pitch_deg
                ),
            ));
        }
        self.physics.validate().map_err(|e| bad(e.field, e.reason))?;
        Ok(())
    }
}

/// The dotted path of the key a TOML error is about: the innermost
/// `[table]` / `[[array]]` header above the error position, joined with the
/// key named in backticks in the message (`unknown field `x``, `missing
/// field `x``) or else the key at the start of the error's line. Missing
/// fields are reported by the parser at the table's header, so a named
/// missing field is joined with that header.
fn error_key(text: &str, e: &toml::de::Error) -> Option<String> {
    let msg = e.message();
    let named = msg.split('`').nth(1).filter(|k| {
        (msg.contains("unknown field") || msg.contains("missing field"))
            && k.chars().all(|c| c.is_alphanumeric() || c == '_')
    });
    let pos = e.span().map(|s| s.start.min(text.len()));
    let before = pos.map(|p| &text[..p]).unwrap_or("");
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let line_text = text[line_start..].lines().next().unwrap_or("").trim();
    // The header above (or at) the error.
    let mut header: Option<String> = None;
    for l in text[..line_start].lines().chain(std::iter::once(line_text)) {
        let t = l.trim();
        if t.starts_with('[') {
            let name = t.trim_start_matches('[').split(']').next().unwrap_or("").trim();
            header = Some(name.to_string());
        }
    }
    let key = match named {
        Some(k) => Some(k.to_string()),
        None if !line_text.starts_with('[') => line_text
            .split('=')
            .next()
            .map(|k| k.trim().to_string())
            .filter(|k| !k.is_empty()),
        None => None,
    }?;
    Some(match header {
        Some(h) if !h.is_empty() => format!("{h}.{key}"),
        _ => key,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn builtin_default_is_valid_and_matches_the_issue() {
        let s = Scenario::builtin_default();
        assert_eq!(s.world.kind, WorldKind::Pool);
        assert_eq!(s.world.size_m, [2.87, 2.01, 1.00]);
        assert_eq!(s.water.current_m_s, [0.0, 0.0]);
        assert_eq!(s.camera_model().height_m, s.robot.altitude_m);
    }

    #[test]
    fn error_keys_are_dotted_paths() {
        let base = DEFAULT_SCENARIO_TOML;
        let t = base.replace("turbidity = ", "turbidty = ");
        let e = Scenario::from_toml_str(&t, "t").unwrap_err();
        assert_eq!(e.key(), Some("water.turbidty"), "{e}");
        assert!(e.to_string().contains("turbidty"), "{e}");
    }
}
