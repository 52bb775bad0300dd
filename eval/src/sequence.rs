//! Synthetic frame *sequences*: one scene whose pipe moves smoothly from
//! frame to frame, with some frames degraded, for testing and showing the
//! tracker (detector + filter over consecutive frames).
//!
//! A [`SequenceSpec`] describes the sequence; [`SequenceSpec::frame`] builds
//! frame i's [`SceneSpec`] and [`SequenceSpec::render`] draws it (with the
//! frame's sequence number and timestamp set), so tests can stream frames
//! without keeping them. [`SequenceSpec::write`] saves the frames as PNG
//! files with a `truth.csv` for the command line. [`ErrorStats`] accumulates
//! RMS angle and offset errors against the truth.
//!
//! # The rules
//! - Base scene: `SceneSpec::random_with(seed, level, width, height,
//!   Some(floor), Some(true))`, with its occluders removed (they are placed
//!   for the base pose and would not follow the pipe).
//! - Frame i is at t = i / fps seconds; its timestamp is
//!   `round(t × 10⁹)` ns and its sequence number is i.
//! - Pose at t: angle = `angle_amp_deg · sin(2π t / angle_period_s)`,
//!   offset = `offset_amp_px · sin(2π t / offset_period_s + offset_phase_rad)`;
//!   the pipe's anchor is put on the middle row at that offset from the centre
//!   column, with that angle (width, taper, curvature, colour and shading stay
//!   the base pipe's). The truth is still the renderer's exact
//!   [`Truth`](pipetrack_capture::synth::Truth) at the middle row.
//! - Per frame the sensor noise and marine-snow seed is
//!   `base seed + i` (wrapping) and any caustics pattern advances by 0.01 turn.
//! - Frame i is *degraded* when `degrade_every > 0` and
//!   `i % degrade_every == degrade_phase % degrade_every`; see
//!   [`degrade`] for what that does.

use std::f64::consts::TAU;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use pipetrack_capture::synth::{self, Difficulty, FloorKind, Occluder, OccluderKind, SceneSpec, SynthFrame};
use pipetrack_common::geometry;

/// A synthetic sequence with a moving pipe. [`Default`] is the tracking
/// test's sequence: 180 frames of 640×480 at 30 fps, a Medium ripple-floor
/// scene, angle ±30° over a 6 s period, offset ±120 px over 4.5 s, every 10th
/// frame degraded (frames 5, 15, 25, …: 18 of 180 = 10 %).
#[derive(Clone, Debug, PartialEq)]
pub struct SequenceSpec {
    /// Number of frames.
    pub frames: usize,
    /// Frame rate, frames per second (> 0).
    pub fps: f64,
    /// Seed of the base scene.
    pub seed: u64,
    /// Difficulty of the base scene.
    pub level: Difficulty,
    /// Floor of the base scene.
    pub floor: FloorKind,
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// Amplitude of the angle swing, degrees.
    pub angle_amp_deg: f64,
    /// Period of the angle swing, seconds.
    pub angle_period_s: f64,
    /// Amplitude of the offset swing, px.
    pub offset_amp_px: f64,
    /// Period of the offset swing, seconds.
    pub offset_period_s: f64,
    /// Phase of the offset swing at t = 0, radians.
    pub offset_phase_rad: f64,
    /// Every this many frames one is degraded (0: none).
    pub degrade_every: usize,
    /// Which frame of each `degrade_every` block is degraded.
    pub degrade_phase: usize,
}

impl Default for SequenceSpec {
    fn default() -> Self {
        SequenceSpec {
            frames: 180,
            fps: 30.0,
            seed: 7,
            level: Difficulty::Medium,
            floor: FloorKind::Ripples,
            width: 640,
            height: 480,
            angle_amp_deg: 30.0,
            angle_period_s: 6.0,
            offset_amp_px: 120.0,
            offset_period_s: 4.5,
            offset_phase_rad: 1.0,
            degrade_every: 10,
            degrade_phase: 5,
        }
    }
}

/// One frame of a sequence, before rendering.
#[derive(Clone, Debug, PartialEq)]
pub struct SequenceFrame {
    /// Frame index, 0-based (also the frame's sequence number).
    pub index: usize,
    /// Capture time, ns: `round(index / fps × 10⁹)`.
    pub timestamp_ns: u64,
    /// Whether [`degrade`] was applied.
    pub degraded: bool,
    /// The commanded pose (angle °, offset px) of the pipe's anchor.
    pub pose: (f64, f64),
    /// The scene to render.
    pub spec: SceneSpec,
}

impl SequenceSpec {
    /// Time of frame `i`, seconds: i / fps.
    pub fn time_s(&self, i: usize) -> f64 {
        i as f64 / self.fps
    }

    /// Timestamp of frame `i`, ns: `round(i / fps × 10⁹)`.
    pub fn timestamp_ns(&self, i: usize) -> u64 {
        (self.time_s(i) * 1e9).round() as u64
    }

    /// The commanded pipe pose at frame `i`: (angle °, offset px), by the
    /// sinusoids in the module rules.
    pub fn pose(&self, i: usize) -> (f64, f64) {
        let t = self.time_s(i);
        let angle = self.angle_amp_deg * (TAU * t / self.angle_period_s).sin();
        let offset = self.offset_amp_px * (TAU * t / self.offset_period_s + self.offset_phase_rad).sin();
        (angle, offset)
    }

    /// Whether frame `i` is degraded: `degrade_every > 0` and
    /// `i % degrade_every == degrade_phase % degrade_every`.
    pub fn is_degraded(&self, i: usize) -> bool {
        self.degrade_every > 0 && i % self.degrade_every == self.degrade_phase % self.degrade_every
    }

    /// The base scene (module rules): always has a pipe, never occluders.
    pub fn base_scene(&self) -> SceneSpec {
        let mut s = SceneSpec::random_with(
            self.seed,
            self.level,
            self.width,
            self.height,
            Some(self.floor),
            Some(true),
        );
        s.occluders.clear();
        s
    }

    /// Frame `i` built from `base` (normally [`SequenceSpec::base_scene`]):
    /// the pipe moved to [`SequenceSpec::pose`], the per-frame seeds and
    /// caustics phase advanced, and [`degrade`] applied on degraded frames.
    /// A base without a pipe keeps none.
    pub fn frame(&self, base: &SceneSpec, i: usize) -> SequenceFrame {
        let mut spec = base.clone();
        let pose = self.pose(i);
        let (cx, cy) = geometry::image_centre(spec.width as usize, spec.height as usize);
        if let Some(p) = spec.pipe.as_mut() {
            p.anchor = [cx + pose.1, cy];
            p.angle_deg = pose.0;
        }
        spec.sensor.seed = base.sensor.seed.wrapping_add(i as u64);
        if let Some(c) = spec.water.caustics.as_mut() {
            c.phase = (c.phase + 0.01 * i as f32).rem_euclid(1.0);
        }
        let degraded = self.is_degraded(i);
        if degraded {
            degrade(&mut spec, self.seed.wrapping_add(i as u64));
        }
        SequenceFrame {
            index: i,
            timestamp_ns: self.timestamp_ns(i),
            degraded,
            pose,
            spec,
        }
    }

    /// All frames' scenes, in order.
    pub fn frames(&self) -> Vec<SequenceFrame> {
        let base = self.base_scene();
        (0..self.frames).map(|i| self.frame(&base, i)).collect()
    }

    /// Renders `frame` into `out` and stamps `out.frame` with the frame's
    /// sequence number and timestamp (the truth is in `out.truth`).
    pub fn render(&self, frame: &SequenceFrame, out: &mut SynthFrame) {
        synth::render(&frame.spec, out);
        out.frame.meta.seq = frame.index as u64;
        out.frame.meta.timestamp_ns = frame.timestamp_ns;
    }

    /// File name of frame `i`: `s0000.png`, `s0001.png`, … (4 digits, more
    /// when needed).
    pub fn file_name(i: usize) -> String {
        format!("s{i:04}.png")
    }

    /// Renders every frame into `dir` (created if needed) as
    /// [`SequenceSpec::file_name`] PNGs, plus `truth.csv` with the header
    /// `file,angle_deg,offset_px,width_px,degraded` (truth at the middle row,
    /// 4 decimals; `degraded` 0/1). Returns the image paths in order.
    ///
    /// Errors: the folder or a file cannot be written (the message names it).
    pub fn write(&self, dir: &Path) -> Result<Vec<PathBuf>, String> {
        std::fs::create_dir_all(dir).map_err(|e| format!("cannot create {}: {e}", dir.display()))?;
        let mut out = SynthFrame::new(self.width, self.height);
        let mut csv = String::from("file,angle_deg,offset_px,width_px,degraded\n");
        let mut paths = Vec::with_capacity(self.frames);
        let base = self.base_scene();
        for i in 0..self.frames {
            let f = self.frame(&base, i);
            self.render(&f, &mut out);
            let name = Self::file_name(i);
            let path = dir.join(&name);
            crate::images::save_png(&out.frame, &path).map_err(|e| format!("{}: {e}", path.display()))?;
            let t = &out.truth;
            let _ = writeln!(
                csv,
                "{name},{:.4},{:.4},{:.4},{}",
                t.angle_deg, t.offset_px, t.width_px, f.degraded as u8
            );
            paths.push(path);
        }
        let truth = dir.join("truth.csv");
        std::fs::write(&truth, csv).map_err(|e| format!("cannot write {}: {e}", truth.display()))?;
        Ok(paths)
    }
}

/// Degrades a scene in place, deterministically from `seed`:
/// - **heavy turbidity**: attenuation ×2.5 in every channel, the veil pulled
///   half-way toward a murky green-grey (0.16, 0.34, 0.26), backscatter
///   raised to at least 0.75, forward-scatter blur to at least 6 px at mix
///   ≥ 0.85, and at least 600 marine-snow specks;
/// - **a blocked band**: an opaque, lumpy, dark-silt-coloured band (a rock
///   occluder 1.5 × the image diagonal long) across the whole image, its
///   half-thickness 12–18 % of the image height, its centre row anywhere in
///   the middle 60 % of the height and its direction 60–120° from the image
///   vertical (so it crosses the pipe), all drawn from `seed`.
pub fn degrade(spec: &mut SceneSpec, seed: u64) {
    let mut r = SplitMix(seed ^ 0x5EED_DE6A_ADED_0001);
    let w = &mut spec.water;
    for a in &mut w.attenuation {
        *a *= 2.5;
    }
    let murk = [0.16f32, 0.34, 0.26];
    for (v, m) in w.veil.iter_mut().zip(murk) {
        *v = 0.5 * (*v + m);
    }
    w.backscatter = w.backscatter.max(0.75);
    w.blur_px = w.blur_px.max(6);
    w.blur_mix = w.blur_mix.max(0.85);
    let snow = spec.sensor.snow.get_or_insert(synth::Snow {
        count: 0,
        size_px: [1.0, 4.0],
        brightness: 0.3,
        blurred_fraction: 0.4,
    });
    snow.count = snow.count.max(600);

    let (wf, hf) = (spec.width as f64, spec.height as f64);
    let diag = wf.hypot(hf);
    let silt = spec.floor.sand_colour.map(|c| c * 0.45);
    spec.occluders.push(Occluder {
        kind: OccluderKind::Rock,
        centre: [wf / 2.0, hf * (0.2 + 0.6 * r.unit())],
        radius_px: [0.75 * diag, hf * (0.12 + 0.06 * r.unit())],
        angle_deg: 60.0 + 60.0 * r.unit(),
        colour: silt,
        lumpiness_phase: TAU * r.unit(),
    });
}

/// SplitMix64, for the few draws of [`degrade`].
struct SplitMix(u64);

impl SplitMix {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in [0, 1) (53 bits).
    fn unit(&mut self) -> f64 {
        (self.next() >> 11) as f64 / (1u64 << 53) as f64
    }
}

/// Running RMS of angle and offset errors against the truth.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ErrorStats {
    /// Samples added.
    pub n: usize,
    sum_angle2: f64,
    sum_offset2: f64,
    max_angle: f64,
    max_offset: f64,
}

impl ErrorStats {
    /// Adds one estimate against its truth. The angle error is
    /// `geometry::angle_diff_deg(angle, true_angle)` (modulo 180°); the offset
    /// error is `offset − true_offset`. Non-finite errors are added as
    /// infinite, so they show in the RMS instead of vanishing.
    pub fn add(&mut self, angle_deg: f64, offset_px: f64, true_angle_deg: f64, true_offset_px: f64) {
        let da = geometry::angle_diff_deg(angle_deg, true_angle_deg);
        let doff = offset_px - true_offset_px;
        let da = if da.is_finite() { da.abs() } else { f64::INFINITY };
        let doff = if doff.is_finite() { doff.abs() } else { f64::INFINITY };
        self.n += 1;
        self.sum_angle2 += da * da;
        self.sum_offset2 += doff * doff;
        self.max_angle = self.max_angle.max(da);
        self.max_offset = self.max_offset.max(doff);
    }

    /// RMS angle error, degrees: √(Σ err² / n); NaN when nothing was added.
    pub fn angle_rms_deg(&self) -> f64 {
        if self.n == 0 {
            f64::NAN
        } else {
            (self.sum_angle2 / self.n as f64).sqrt()
        }
    }

    /// RMS offset error, px: √(Σ err² / n); NaN when nothing was added.
    pub fn offset_rms_px(&self) -> f64 {
        if self.n == 0 {
            f64::NAN
        } else {
            (self.sum_offset2 / self.n as f64).sqrt()
        }
    }

    /// Largest |angle error|, degrees (0 when nothing was added).
    pub fn angle_max_deg(&self) -> f64 {
        self.max_angle
    }

    /// Largest |offset error|, px (0 when nothing was added).
    pub fn offset_max_px(&self) -> f64 {
        self.max_offset
    }
}

impl std::fmt::Display for ErrorStats {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "n={} angle rms {:.2}° (max {:.2}°), offset rms {:.2} px (max {:.2} px)",
            self.n,
            self.angle_rms_deg(),
            self.max_angle,
            self.offset_rms_px(),
            self.max_offset
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn poses_follow_the_sinusoids_and_degraded_frames_are_every_tenth() {
        let s = SequenceSpec::default();
        assert_eq!(s.pose(0).0, 0.0);
        assert!((s.pose(0).1 - 120.0 * 1f64.sin()).abs() < 1e-9);
        // A quarter of the angle period in: the full swing.
        assert!((s.pose(45).0 - 30.0).abs() < 1e-9);
        let degraded: Vec<usize> = (0..s.frames).filter(|&i| s.is_degraded(i)).collect();
        assert_eq!(degraded.len(), 18);
        assert_eq!(&degraded[..3], &[5, 15, 25]);
        assert_eq!(s.timestamp_ns(30), 1_000_000_000);
        assert_eq!(s.timestamp_ns(1), 33_333_333);
    }

    #[test]
    fn frames_move_the_pipe_and_degrade_with_a_band() {
        let s = SequenceSpec::default();
        let base = s.base_scene();
        let f = s.frame(&base, 45);
        let p = f.spec.pipe.as_ref().unwrap();
        assert!((p.angle_deg - 30.0).abs() < 1e-9);
        assert!((p.anchor[0] - 319.5 - s.pose(45).1).abs() < 1e-9 && p.anchor[1] == 239.5);
        assert!(f.degraded, "45 % 10 == 5");
        let g = s.frame(&base, 44);
        assert!(!g.degraded && g.spec.occluders.is_empty() && g.spec.water.attenuation == base.water.attenuation);
        let d = s.frame(&base, 15);
        assert!(d.degraded && d.spec.occluders.len() == 1);
        assert!(d.spec.water.backscatter >= 0.75 && d.spec.water.attenuation[1] > base.water.attenuation[1] * 2.0);
        let mut out = SynthFrame::new(640, 480);
        s.render(&d, &mut out);
        assert_eq!((out.frame.meta.seq, out.frame.meta.timestamp_ns), (15, 500_000_000));
        assert!(out.truth.pipe_present);
        assert!(out.truth.visible_fraction < 0.95, "the band hides part of the pipe");
        assert!(geometry::angle_diff_deg(out.truth.angle_deg, d.pose.0).abs() < 0.5);
    }

    #[test]
    fn error_stats_are_rms_modulo_180() {
        let mut e = ErrorStats::default();
        assert!(e.angle_rms_deg().is_nan());
        e.add(89.0, 3.0, -89.0, 0.0);
        e.add(0.0, -4.0, 0.0, 0.0);
        assert!((e.angle_rms_deg() - 2f64.sqrt()).abs() < 1e-9);
        assert!((e.offset_rms_px() - 12.5f64.sqrt()).abs() < 1e-9);
        assert_eq!((e.angle_max_deg(), e.offset_max_px()), (2.0, 4.0));
        e.add(f64::NAN, 0.0, 0.0, 0.0);
        assert!(e.angle_rms_deg().is_infinite());
    }
}
