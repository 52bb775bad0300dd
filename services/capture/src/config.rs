//! The `[capture]` section: which source, at what rate, and each source's
//! settings (`[capture.synthetic]`, `[capture.folder]`, `[capture.video]`,
//! `[capture.camera]`, `[capture.simulator]`, `[capture.replay]`).

use std::path::PathBuf;

use pipetrack_common::InvalidConfig;
use serde::{Deserialize, Serialize};

use crate::synth::Difficulty;

/// Which source the capture stage runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SourceKind {
    /// The synthetic camera (the default: the fake camera).
    #[default]
    Synthetic,
    /// A folder of images played at `fps`.
    Folder,
    /// A video file (`.y4m` or `.mjpeg`) played at `fps`.
    Video,
    /// A V4L2 device (cargo feature `camera`).
    Camera,
    /// The simulator's camera (`pipetrack sim`): frames rendered by the
    /// simulator on the `sim_camera` topic.
    Simulator,
    /// A recording (`pipetrack record`, MCAP) played back.
    Replay,
}

/// Capture settings. Every field has a default; unknown keys are rejected.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CaptureConfig {
    /// The source. Default synthetic.
    pub source: SourceKind,
    /// Frames per second of the synthetic, folder and video sources (0.1–1000).
    /// Default 30. A camera runs at the device's rate.
    pub fps: f64,
    /// The synthetic camera.
    pub synthetic: SyntheticConfig,
    /// The folder source.
    pub folder: FolderConfig,
    /// The video-file source.
    pub video: VideoConfig,
    /// The V4L2 camera.
    pub camera: CameraConfig,
    /// The simulator's camera.
    pub simulator: SimulatorConfig,
    /// The replay of a recording.
    pub replay: ReplayConfig,
}

impl Default for CaptureConfig {
    fn default() -> Self {
        CaptureConfig {
            source: SourceKind::Synthetic,
            fps: 30.0,
            synthetic: SyntheticConfig::default(),
            folder: FolderConfig::default(),
            video: VideoConfig::default(),
            camera: CameraConfig::default(),
            simulator: SimulatorConfig::default(),
            replay: ReplayConfig::default(),
        }
    }
}

/// A recording played as the camera (see [`crate::replay`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ReplayConfig {
    /// The MCAP file (`pipetrack record`). Default `dive.mcap`.
    pub path: PathBuf,
    /// Keep the recorded intervals between frames (true) or deliver them
    /// back to back (false). Default true.
    pub realtime: bool,
    /// Start again after the last frame. Default false.
    pub looped: bool,
}

impl Default for ReplayConfig {
    fn default() -> Self {
        ReplayConfig {
            path: PathBuf::from("dive.mcap"),
            realtime: true,
            looped: false,
        }
    }
}

/// The simulator's camera: the largest frame it renders (sizes the frame
/// publisher's shared memory; larger frames are rejected, counted as invalid).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimulatorConfig {
    /// Largest frame width, px (16–8192). Default 640.
    pub width: u32,
    /// Largest frame height, px (16–8192). Default 480.
    pub height: u32,
}

impl Default for SimulatorConfig {
    fn default() -> Self {
        SimulatorConfig {
            width: 640,
            height: 480,
        }
    }
}

/// The synthetic camera: one random scene of `level` from `seed`, with its
/// pipe made straight and swaying across the image over time (see
/// [`crate::synthetic::pipe_at`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SyntheticConfig {
    /// Frame width, px (16–8192). Default 640.
    pub width: u32,
    /// Frame height, px (16–8192). Default 480.
    pub height: u32,
    /// Scene seed. Default 7.
    pub seed: u64,
    /// Scene difficulty. Default easy.
    pub level: Difficulty,
    /// Peak pipe offset from the centre column, px (scaled with width/640). Default 120.
    pub offset_amplitude_px: f64,
    /// Peak pipe angle, degrees (|·| < 80). Default 12.
    pub angle_amplitude_deg: f64,
    /// Period of the sway, seconds (> 0). Default 8.
    pub period_s: f64,
}

impl Default for SyntheticConfig {
    fn default() -> Self {
        SyntheticConfig {
            width: 640,
            height: 480,
            seed: 7,
            level: Difficulty::Easy,
            offset_amplitude_px: 120.0,
            angle_amplitude_deg: 12.0,
            period_s: 8.0,
        }
    }
}

/// A folder of PNG/JPEG images, played in name order.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct FolderConfig {
    /// The folder. Default `data/real`.
    pub path: PathBuf,
    /// Start again after the last image. Default true.
    pub looped: bool,
}

impl Default for FolderConfig {
    fn default() -> Self {
        FolderConfig {
            path: PathBuf::from("data/real"),
            looped: true,
        }
    }
}

/// A video file played at `capture.fps` (see [`crate::video`] for the formats).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VideoConfig {
    /// The file (`.y4m` or `.mjpeg`/`.mjpg`). Default `dive.y4m`.
    pub path: PathBuf,
    /// Start again after the last frame. Default true.
    pub looped: bool,
}

impl Default for VideoConfig {
    fn default() -> Self {
        VideoConfig {
            path: PathBuf::from("dive.y4m"),
            looped: true,
        }
    }
}

/// Preferred camera pixel format.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum CameraFormat {
    /// YUYV 4:2:2.
    #[default]
    Yuyv,
    /// Motion JPEG.
    Mjpeg,
    /// RGB24.
    Rgb,
}

/// A V4L2 camera.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraConfig {
    /// Device node. Default `/dev/video0`.
    pub device: PathBuf,
    /// Requested width, px. Default 640.
    pub width: u32,
    /// Requested height, px. Default 480.
    pub height: u32,
    /// Preferred format; the device's own choice is used when it refuses.
    pub format: CameraFormat,
    /// mmap buffers (2–32). Default 4.
    pub buffers: u32,
    /// First reopen delay after the device disappears, ms. Default 100.
    pub reopen_min_ms: u64,
    /// Longest reopen delay, ms. Default 5000.
    pub reopen_max_ms: u64,
}

impl Default for CameraConfig {
    fn default() -> Self {
        CameraConfig {
            device: PathBuf::from("/dev/video0"),
            width: 640,
            height: 480,
            format: CameraFormat::Yuyv,
            buffers: 4,
            reopen_min_ms: 100,
            reopen_max_ms: 5000,
        }
    }
}

impl CaptureConfig {
    /// Checks the ranges documented on each field; the first failing field
    /// is named (`capture.fps`, ...).
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        if !(self.fps >= 0.1 && self.fps <= 1000.0) {
            return Err(InvalidConfig::new(
                "capture.fps",
                format!("must be 0.1..=1000, got {}", self.fps),
            ));
        }
        let s = &self.synthetic;
        if !(16..=8192).contains(&s.width) || !(16..=8192).contains(&s.height) {
            return Err(InvalidConfig::new(
                "capture.synthetic.width/height",
                "must be 16..=8192",
            ));
        }
        if !(s.period_s > 0.0 && s.period_s.is_finite()) {
            return Err(InvalidConfig::new("capture.synthetic.period_s", "must be positive"));
        }
        if s.angle_amplitude_deg.abs() >= 80.0 || s.angle_amplitude_deg.is_nan() || !s.offset_amplitude_px.is_finite() {
            return Err(InvalidConfig::new(
                "capture.synthetic.angle_amplitude_deg",
                "must be below 80 degrees (and the offset finite)",
            ));
        }
        let m = &self.simulator;
        if !(16..=8192).contains(&m.width) || !(16..=8192).contains(&m.height) {
            return Err(InvalidConfig::new(
                "capture.simulator.width/height",
                "must be 16..=8192",
            ));
        }
        let c = &self.camera;
        if !(2..=32).contains(&c.buffers) {
            return Err(InvalidConfig::new("capture.camera.buffers", "must be 2..=32"));
        }
        if c.width == 0 || c.height == 0 {
            return Err(InvalidConfig::new("capture.camera.width/height", "must be positive"));
        }
        if c.reopen_min_ms == 0 || c.reopen_max_ms < c.reopen_min_ms {
            return Err(InvalidConfig::new(
                "capture.camera.reopen_min_ms",
                "must be positive and at most reopen_max_ms",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pipetrack_common::config::section_from_str;

    #[test]
    fn parses_and_validates() {
        let c: CaptureConfig = section_from_str(
            "[capture]\nsource = \"folder\"\nfps = 5\n[capture.folder]\npath = \"x\"\n",
            "capture",
            "t",
        )
        .unwrap();
        assert_eq!(c.source, SourceKind::Folder);
        assert_eq!(c.folder.path, PathBuf::from("x"));
        assert!(c.validate().is_ok());
        let e = section_from_str::<CaptureConfig>("[capture]\nsorce = 1\n", "capture", "t").unwrap_err();
        assert!(e.to_string().contains("sorce"));
        let bad = CaptureConfig {
            fps: 0.0,
            ..CaptureConfig::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "capture.fps");
    }
}
