//! The scene description: every parameter of a synthetic frame, explicit and
//! public, plus the seeded randomisation per [`Difficulty`] and the fixed
//! evaluation mix [`standard_set`].
//!
//! Units: positions and sizes are image pixels in the convention of
//! `pipetrack_common::geometry` (x right, y down, origin at the centre of the
//! top-left pixel); angles are degrees from the image vertical, positive when
//! the top end leans right; colours are *linear* RGB albedos in [0, 1]
//! (the sensor model converts to sRGB bytes at the end).

use serde::{Deserialize, Serialize};

use super::rng::{mix64, Rng};

/// Linear RGB triple.
pub type Rgb = [f32; 3];

/// How hard a randomised scene is. Each level widens the parameter ranges of
/// the one before it; the exact ranges are in [`SceneSpec::random_with`]'s
/// source (one `match level` per parameter).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Difficulty {
    /// Clean pool tiles or sand (80 %; the other floors appear with mild
    /// texture), clear water (green attenuation ≈ 0.06–0.08/m) at 0.8–1.5 m,
    /// a straight pipe whose luminance differs from the floor's by ≥ 1.8×,
    /// no shadow, burial, occlusion, distractors or lane stripes, faint
    /// noise, no marine snow, JPEG (quality 85–95) on a third of frames;
    /// caustics on half of the pool / shallow frames.
    Easy,
    /// All floors with moderate texture, coastal-clear water, 1–2 px forward
    /// scatter, gently curved pipes on half the frames, a cast shadow on 70 %,
    /// marine growth on 30 %, occlusion on 10 %, lane stripes on 25 % and a
    /// lane rope on 20 % of pools, 20–150 snow specks, JPEG 70–95 on 60 %.
    Medium,
    /// Strong ripples and texture, turbid water, 2–4 px forward scatter;
    /// distractors roughly parallel to the pipe (±10°): a shadow edge (35 %),
    /// a rope (35 %), a thin second pipe (25 %), lane stripes on half the
    /// pools, half of them parallel to the pipe (±8°); burial over 10–40 % of
    /// the pipe in view on 60 %, occlusion by a rock or fish on 35 %, pipe
    /// contrast down to 1.15×, 100–400 snow specks, JPEG 50–90 on 70 %.
    Hard,
    /// Heavy turbidity and backscatter (pipe/floor contrast ≈ 10–20 % of
    /// Easy's; the test suite measures it), 4–8 px forward scatter, no
    /// caustics, 400–1200 snow specks, burial over 20–50 % of the pipe on
    /// 85 %, strong noise, JPEG 40–70 on 80 %, distractors and occlusion as
    /// Hard.
    Extreme,
}

impl Difficulty {
    /// All levels, easiest first.
    pub const ALL: [Difficulty; 4] = [
        Difficulty::Easy,
        Difficulty::Medium,
        Difficulty::Hard,
        Difficulty::Extreme,
    ];

    /// Lower-case name ("easy", …).
    pub const fn name(self) -> &'static str {
        match self {
            Difficulty::Easy => "easy",
            Difficulty::Medium => "medium",
            Difficulty::Hard => "hard",
            Difficulty::Extreme => "extreme",
        }
    }

    fn index(self) -> usize {
        self as usize
    }
}

/// The kind of floor, as [`FloorSpec::kind`] classifies a floor.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FloorKind {
    /// Plain sand: low-frequency mottling and fine grain.
    Sand,
    /// Sand with ripples.
    Ripples,
    /// Sand with rocks/pebbles.
    Rocks,
    /// Sand with seagrass / dark patches.
    Seagrass,
    /// A tiled pool floor (maybe with lane stripes).
    Pool,
}

impl FloorKind {
    /// All kinds.
    pub const ALL: [FloorKind; 5] = [
        FloorKind::Sand,
        FloorKind::Ripples,
        FloorKind::Rocks,
        FloorKind::Seagrass,
        FloorKind::Pool,
    ];

    /// Lower-case name.
    pub const fn name(self) -> &'static str {
        match self {
            FloorKind::Sand => "sand",
            FloorKind::Ripples => "ripples",
            FloorKind::Rocks => "rocks",
            FloorKind::Seagrass => "seagrass",
            FloorKind::Pool => "pool",
        }
    }
}

/// Sand ripples: sinusoidal crests whose lines are bent by low-frequency noise.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Ripples {
    /// Crest spacing in px (12–60 in the random ranges).
    pub period_px: f32,
    /// Direction of the crest lines (image convention, degrees).
    pub angle_deg: f32,
    /// Relative brightness amplitude (0.05 faint … 0.5 strong).
    pub contrast: f32,
    /// Peak sideways displacement of the crest lines, px (0 = straight crests).
    pub waviness_px: f32,
}

/// Scattered rocks/pebbles: shaded elliptical blobs with a small shadow.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Rocks {
    /// Number of rocks placed over the frame (positions from the floor seed).
    pub count: u32,
    /// Smallest and largest semi-axis, px.
    pub radius_px: [f32; 2],
    /// Mean albedo.
    pub colour: Rgb,
    /// Relative per-rock albedo variation (0–0.5).
    pub jitter: f32,
}

/// Seagrass / dark patches: thresholded low-frequency noise filled with a
/// darker streaky texture.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Patches {
    /// Approximate fraction of the floor covered (0–1).
    pub coverage: f32,
    /// Typical patch size, px.
    pub scale_px: f32,
    /// Patch albedo.
    pub colour: Rgb,
    /// Direction of the blade streaks (image convention, degrees).
    pub blade_angle_deg: f32,
}

/// Painted lane stripes on a pool floor: wide flat stripes.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LaneStripes {
    /// Stripe direction (image convention, degrees).
    pub angle_deg: f32,
    /// Signed distance of one stripe's centre line from the image centre,
    /// along the stripe's normal (cos a, sin a), px.
    pub offset_px: f32,
    /// Stripe width, px.
    pub width_px: f32,
    /// Centre-to-centre spacing of repeated stripes, px (0 = a single stripe).
    pub spacing_px: f32,
    /// Stripe albedo.
    pub colour: Rgb,
}

/// A tiled pool floor: a square grid in image space.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Tiles {
    /// Tile pitch, px (30–90 in the random ranges).
    pub size_px: f32,
    /// Grout line width, px (1–4).
    pub grout_px: f32,
    /// Tile albedo.
    pub colour: Rgb,
    /// Grout albedo (darker or lighter than the tiles).
    pub grout_colour: Rgb,
    /// Grid rotation, degrees (any).
    pub angle_deg: f32,
    /// Relative per-tile brightness variation (0–0.15).
    pub jitter: f32,
    /// Grid phase along its two axes, px.
    pub phase_px: [f32; 2],
    /// Optional painted lane stripes.
    pub lanes: Option<LaneStripes>,
}

/// The floor: a sand base (or tiles), with optional overlays.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FloorSpec {
    /// Base sand albedo (ignored when `tiles` is set).
    pub sand_colour: Rgb,
    /// Relative amplitude of the low-frequency mottling (0–0.4).
    pub mottle: f32,
    /// Largest mottling scale, px.
    pub mottle_scale_px: f32,
    /// Relative amplitude of the per-pixel grain (0–0.15).
    pub grain: f32,
    /// Seed of all floor textures and rock placement.
    pub seed: u64,
    /// Ripples on the sand.
    pub ripples: Option<Ripples>,
    /// Rocks on the sand.
    pub rocks: Option<Rocks>,
    /// Seagrass / dark patches on the sand.
    pub patches: Option<Patches>,
    /// A tiled pool floor instead of sand.
    pub tiles: Option<Tiles>,
}

impl FloorSpec {
    /// The kind this floor counts as: `Pool` if tiled, else `Rocks` if it has
    /// rocks, else `Seagrass` if it has patches, else `Ripples` if rippled,
    /// else `Sand`.
    pub fn kind(&self) -> FloorKind {
        if self.tiles.is_some() {
            FloorKind::Pool
        } else if self.rocks.is_some() {
            FloorKind::Rocks
        } else if self.patches.is_some() {
            FloorKind::Seagrass
        } else if self.ripples.is_some() {
            FloorKind::Ripples
        } else {
            FloorKind::Sand
        }
    }

    /// A plain, nearly flat sand floor (mottle 0.05, grain 0.02).
    pub fn plain_sand() -> Self {
        FloorSpec {
            sand_colour: [0.42, 0.36, 0.26],
            mottle: 0.05,
            mottle_scale_px: 150.0,
            grain: 0.02,
            seed: 1,
            ripples: None,
            rocks: None,
            patches: None,
            tiles: None,
        }
    }
}

/// A soft shadow band cast by the pipe onto the floor beside one edge.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CastShadow {
    /// +1: beside the right edge (right of the upward direction); −1: left.
    pub side: f32,
    /// Band width as a fraction of the local pipe width (0.2–0.8).
    pub width_frac: f32,
    /// Darkening at the edge (0–1; 0.5 halves the floor radiance).
    pub strength: f32,
}

/// Marine growth on the pipe: noise patches of another colour.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Growth {
    /// Growth albedo.
    pub colour: Rgb,
    /// Approximate fraction of the pipe surface covered (0–1).
    pub coverage: f32,
    /// Patch size, px.
    pub scale_px: f32,
}

/// A stretch where sand covers the pipe. `from_px`/`to_px` are positions
/// along the pipe's axis parameter `s` (px from the anchor, + toward the
/// top end). The burial weight is 1 inside [from, to], falls to 0 over
/// `ramp_px` outside it, and its boundary wobbles across the pipe.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Burial {
    /// Start of the fully buried stretch (s, px).
    pub from_px: f32,
    /// End of the fully buried stretch (s, px); ≥ `from_px`.
    pub to_px: f32,
    /// Length of the fade in and out, px (> 0).
    pub ramp_px: f32,
}

/// The pipe: a band along a quadratic centreline.
///
/// Geometry (all in px): the axis parameter `s` runs along the unit
/// direction `t = (sin a, −cos a)` (a = `angle_deg`, pointing up the image)
/// from `anchor`; `n = (cos a, sin a)` is to its right. The centreline is
/// `anchor + s·t + (k s²/2)·n` with `k = curvature`; the width across the
/// axis is `w(s) = width_px · max(1 − taper·s, 0.05)` (narrower toward the
/// top for `taper > 0`). The two edges are the curves
/// `l = k s²/2 ± (w(s)/2)·√(1 + (k s)²)` in the (s, l) frame, i.e. half the
/// width measured perpendicular to the local centreline direction. The band
/// extends without end in both directions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct PipeSpec {
    /// A point on the centreline, px.
    pub anchor: [f64; 2],
    /// Centreline direction at the anchor, degrees (image convention).
    pub angle_deg: f64,
    /// Width across the axis at the anchor, px.
    pub width_px: f64,
    /// Relative width loss per px of `s` (0 = parallel edges).
    pub taper: f64,
    /// Lateral bend k, 1/px (+ bends toward `n`, i.e. right of up).
    pub curvature: f64,
    /// Pipe albedo.
    pub colour: Rgb,
    /// Lateral component of the light direction across the pipe (−0.8…0.8;
    /// + means light coming from the right side). Drives the Lambert shading.
    pub light_side: f32,
    /// Ambient fraction of the shading (0–1; the dark rim's brightness).
    pub ambient: f32,
    /// Strength of the specular highlight line (0 = matte).
    pub specular: f32,
    /// Cast shadow beside the pipe.
    pub shadow: Option<CastShadow>,
    /// Marine growth on the pipe.
    pub growth: Option<Growth>,
    /// Buried stretches.
    pub burial: Vec<Burial>,
    /// Seed of the growth texture.
    pub seed: u64,
}

impl PipeSpec {
    /// A straight, untapered, plain grey-white matte pipe crossing the middle
    /// row of a `width`×`height` image at `offset_px` from the centre column
    /// with the given angle and width.
    pub fn straight(angle_deg: f64, offset_px: f64, width_px: f64, width: u32, height: u32) -> Self {
        let (cx, cy) = pipetrack_common::geometry::image_centre(width as usize, height as usize);
        PipeSpec {
            anchor: [cx + offset_px, cy],
            angle_deg,
            width_px,
            taper: 0.0,
            curvature: 0.0,
            colour: [0.8, 0.8, 0.78],
            light_side: 0.2,
            ambient: 0.45,
            specular: 0.0,
            shadow: None,
            growth: None,
            burial: Vec::new(),
            seed: 1,
        }
    }
}

/// A thin line-like feature on the floor (a rope, or a thin pipe): a band
/// with the same geometry rules as [`PipeSpec`] (no taper), flat or
/// cylinder-shaded, with an optional colour pattern along its length.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct LineFeature {
    /// A point on the centreline, px.
    pub anchor: [f64; 2],
    /// Direction at the anchor, degrees (image convention).
    pub angle_deg: f64,
    /// Lateral bend, 1/px.
    pub curvature: f64,
    /// Width, px.
    pub width_px: f64,
    /// Main albedo.
    pub colour: Rgb,
    /// Second albedo of the pattern.
    pub colour2: Rgb,
    /// Pattern period along the line, px (0 = plain). Floats of a lane rope,
    /// or the twist of a rope when `twist` is set.
    pub period_px: f32,
    /// Diagonal (twisted-rope) pattern instead of bands across the line.
    pub twist: bool,
    /// Shade across the width like a cylinder.
    pub cylinder: bool,
}

/// A large darker half-plane with a soft straight edge (the shadow of a
/// structure or the robot): everything on the +normal side is darkened.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShadowEdge {
    /// Edge direction, degrees (image convention).
    pub angle_deg: f32,
    /// Signed distance of the edge from the image centre along the normal
    /// (cos a, sin a), px; the shadow lies where the distance is larger.
    pub offset_px: f32,
    /// Half-width of the soft transition, px.
    pub softness_px: f32,
    /// Darkening inside the shadow (0–1).
    pub strength: f32,
}

/// Things on the floor that look like a pipe edge but are not.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum Distractor {
    /// A straight shadow edge across the whole frame.
    ShadowEdge(ShadowEdge),
    /// A rope or lane rope (thin line).
    Rope(LineFeature),
    /// A second, thin pipe-like line.
    ThinPipe(LineFeature),
}

/// What an occluder is.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum OccluderKind {
    /// A rock: a lumpy shaded blob.
    Rock,
    /// A fish: an elliptical body with a tail, seen from above.
    Fish,
}

/// A blob drawn over everything (pipe included): hides the pipe where it lies.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Occluder {
    /// Rock or fish.
    pub kind: OccluderKind,
    /// Centre, px.
    pub centre: [f64; 2],
    /// Semi-axes along and across `angle_deg`, px (a fish's length is along).
    pub radius_px: [f64; 2],
    /// Orientation of the first semi-axis, degrees (image convention).
    pub angle_deg: f64,
    /// Albedo.
    pub colour: Rgb,
    /// Phase of the rock's lumpy outline (radians).
    pub lumpiness_phase: f64,
}

/// The camera pose over a flat floor, which sets the per-pixel range.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CameraSpec {
    /// Height of the camera above the floor, m.
    pub altitude_m: f32,
    /// Downward tilt of the optical axis below the horizontal, degrees
    /// (90 = straight down; 45–80 is "forward-down").
    pub pitch_deg: f32,
    /// Horizontal field of view, degrees.
    pub hfov_deg: f32,
}

/// Caustics: a bright wavy network of light on the floor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Caustics {
    /// Cell size of the network, px.
    pub scale_px: f32,
    /// Modulation depth (0 none … 1 strong).
    pub strength: f32,
    /// Animation phase in turns (advance it between frames to animate).
    pub phase: f32,
}

/// Illumination of the floor: ambient light plus an artificial lamp whose
/// beam falls off toward the image borders (vignetting).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Lighting {
    /// Uniform ambient illumination.
    pub ambient: f32,
    /// Peak extra illumination of the lamp.
    pub lamp: f32,
    /// Beam centre, in fractions of the image size from its centre.
    pub lamp_centre: [f32; 2],
    /// Gaussian beam radius (σ) as a fraction of the image width.
    pub lamp_sigma: f32,
}

/// The water between the camera and the floor.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct WaterSpec {
    /// Attenuation coefficients per metre for R, G, B (Jerlov-like: red
    /// largest in clear water).
    pub attenuation: Rgb,
    /// Colour of the veiling light at infinite range.
    pub veil: Rgb,
    /// Backscatter gain (0 = none).
    pub backscatter: f32,
    /// Forward-scatter blur: box radius, px (applied twice: a tent-like kernel).
    pub blur_px: u32,
    /// Fraction of the direct light replaced by its blurred copy (0–1).
    pub blur_mix: f32,
    /// Caustics on the floor.
    pub caustics: Option<Caustics>,
    /// Illumination and vignetting.
    pub lighting: Lighting,
}

/// Marine snow: bright specks suspended in the water.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Snow {
    /// Number of specks.
    pub count: u32,
    /// Speck diameter range, px (1–4).
    pub size_px: [f32; 2],
    /// Peak added brightness (linear, relative to the exposed image).
    pub brightness: f32,
    /// Fraction of specks drawn out of focus (wider, fainter).
    pub blurred_fraction: f32,
}

/// The camera sensor and encoder: exposure, noise, snow, JPEG.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SensorSpec {
    /// Auto-exposure target: the exposed mean linear luminance (≈0.18).
    pub exposure: f32,
    /// Signal-independent noise σ (linear units).
    pub read_noise: f32,
    /// Signal-dependent noise: variance added per unit of linear signal.
    pub shot_noise: f32,
    /// Marine snow (not in the `clean` image).
    pub snow: Option<Snow>,
    /// JPEG round trip at this quality (1–100); not in the `clean` image.
    pub jpeg_quality: Option<u8>,
    /// Seed of the noise and snow.
    pub seed: u64,
}

/// Everything that decides a synthetic frame. [`super::render`] is a pure
/// function of it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SceneSpec {
    /// Image width, px.
    pub width: u32,
    /// Image height, px.
    pub height: u32,
    /// The level that produced this spec (a label; rendering ignores it).
    pub level: Difficulty,
    /// The floor.
    pub floor: FloorSpec,
    /// The pipe, if any.
    pub pipe: Option<PipeSpec>,
    /// Distractors on the floor (drawn before the pipe, except shadow edges
    /// which darken everything after it).
    pub distractors: Vec<Distractor>,
    /// Blobs over the pipe.
    pub occluders: Vec<Occluder>,
    /// Camera pose (per-pixel range).
    pub camera: CameraSpec,
    /// Water optics.
    pub water: WaterSpec,
    /// Sensor and encoding.
    pub sensor: SensorSpec,
}

impl SceneSpec {
    /// A `width`×`height` scene with everything that degrades the image
    /// turned off: the plain sand of [`FloorSpec::plain_sand`], a straight-down
    /// camera at 1 m, water with attenuation 0.05/m in every channel, no
    /// backscatter, blur, caustics or vignetting, no noise, snow or JPEG.
    /// `pipe` as given.
    pub fn plain(width: u32, height: u32, pipe: Option<PipeSpec>) -> Self {
        SceneSpec {
            width,
            height,
            level: Difficulty::Easy,
            floor: FloorSpec::plain_sand(),
            pipe,
            distractors: Vec::new(),
            occluders: Vec::new(),
            camera: CameraSpec {
                altitude_m: 1.0,
                pitch_deg: 90.0,
                hfov_deg: 70.0,
            },
            water: WaterSpec {
                attenuation: [0.05, 0.05, 0.05],
                veil: [0.0, 0.0, 0.0],
                backscatter: 0.0,
                blur_px: 0,
                blur_mix: 0.0,
                caustics: None,
                lighting: Lighting {
                    ambient: 1.0,
                    lamp: 0.0,
                    lamp_centre: [0.0, 0.0],
                    lamp_sigma: 0.5,
                },
            },
            sensor: SensorSpec {
                exposure: 0.18,
                read_noise: 0.0,
                shot_noise: 0.0,
                snow: None,
                jpeg_quality: None,
                seed: 1,
            },
        }
    }

    /// A random 640×480 scene of the given level: floor kind and pipe
    /// presence (85 % of frames) drawn from the seed. See
    /// [`SceneSpec::random_with`] for the rules.
    pub fn random(seed: u64, level: Difficulty) -> Self {
        Self::random_with(seed, level, 640, 480, None, None)
    }

    /// A random scene with optional forced floor kind and pipe presence.
    ///
    /// Rules (sizes scale with `width / 640`):
    /// - floor kind: forced, or on Easy Sand/Pool 40 % each and each other
    ///   kind 1/15; on other levels uniform over the five kinds.
    /// - pipe: forced, or present with probability 0.85. A pipe is anchored on
    ///   the middle row (so it always crosses it) at an offset uniform in
    ///   ±200 px (±150 on Easy), angle uniform in ±60°, width log-uniform in
    ///   25–140 px, taper 0–0.0012/px, curvature 0 on Easy and on half the
    ///   frames of other levels, else |k| up to 0.0005 (Medium) or
    ///   0.0008/px (Hard+); its colour is drawn from white, grey, black,
    ///   yellow, orange, green, re-drawn (up to 20 times) until its
    ///   luminance differs from the floor's by a factor ≥ 1.8 on Easy, 1.3 on
    ///   Medium, 1.15 on Hard, 1.25 on Extreme.
    /// - everything else as documented on [`Difficulty`]; the exact ranges are
    ///   in this function's source, one `match level` per parameter.
    pub fn random_with(
        seed: u64,
        level: Difficulty,
        width: u32,
        height: u32,
        floor: Option<FloorKind>,
        pipe: Option<bool>,
    ) -> Self {
        random_scene(seed, level, width, height, floor, pipe)
    }
}

/// The fixed evaluation mix of `n` 640×480 scenes.
///
/// Frame i (0-based) is built by `SceneSpec::random_with(mix64(seed ^ i·φ), …)`:
/// - level: `Difficulty::ALL[i % 4]` — 25 % each of Easy, Medium, Hard, Extreme;
/// - floor: `FloorKind::ALL[(i / 4) % 5]` — so every block of 20 consecutive
///   frames holds each (level, floor) pair exactly once;
/// - no pipe when `(i + 7·(i / 20)) % 20` is 3, 10 or 17 — exactly 3 of every
///   20 frames (15 %), and the slots rotate between blocks so no-pipe frames
///   fall on every level and floor kind.
pub fn standard_set(n: usize, seed: u64) -> Vec<SceneSpec> {
    (0..n)
        .map(|i| {
            let level = Difficulty::ALL[i % 4];
            let floor = FloorKind::ALL[(i / 4) % 5];
            let slot = (i + 7 * (i / 20)) % 20;
            let pipe = !matches!(slot, 3 | 10 | 17);
            let s = mix64(seed ^ (i as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15));
            SceneSpec::random_with(s, level, 640, 480, Some(floor), Some(pipe))
        })
        .collect()
}

// ---------------------------------------------------------------------------
// Randomisation.

/// Relative luminance of a linear colour (Rec. 709 weights).
pub(crate) fn luma(c: Rgb) -> f32 {
    0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]
}

fn scale(c: Rgb, k: f32) -> Rgb {
    [c[0] * k, c[1] * k, c[2] * k]
}

fn jitter(r: &mut Rng, c: Rgb, rel: f32) -> Rgb {
    [
        (c[0] * (1.0 + r.rangef(-rel, rel))).clamp(0.0, 1.0),
        (c[1] * (1.0 + r.rangef(-rel, rel))).clamp(0.0, 1.0),
        (c[2] * (1.0 + r.rangef(-rel, rel))).clamp(0.0, 1.0),
    ]
}

const SANDS: [Rgb; 5] = [
    [0.48, 0.40, 0.27], // pale beige
    [0.36, 0.32, 0.24], // grey-beige
    [0.30, 0.27, 0.20], // darker silt
    [0.55, 0.50, 0.40], // white sand
    [0.22, 0.20, 0.16], // dark mud
];

const PIPE_COLOURS: [Rgb; 6] = [
    [0.75, 0.75, 0.72],   // white
    [0.30, 0.31, 0.32],   // grey
    [0.035, 0.035, 0.04], // black
    [0.75, 0.55, 0.04],   // yellow
    [0.80, 0.25, 0.03],   // orange
    [0.08, 0.30, 0.10],   // green
];

const TILE_COLOURS: [Rgb; 4] = [
    [0.55, 0.72, 0.78], // light blue
    [0.70, 0.74, 0.74], // white
    [0.35, 0.62, 0.66], // turquoise
    [0.62, 0.64, 0.58], // beige-grey
];

fn pick_level<T: Copy>(level: Difficulty, v: [T; 4]) -> T {
    v[level.index()]
}

fn random_floor(r: &mut Rng, level: Difficulty, kind: FloorKind, sx: f32) -> FloorSpec {
    let hard = matches!(level, Difficulty::Hard | Difficulty::Extreme);
    let sand_base = r.pick(&SANDS);
    let sand = jitter(r, sand_base, 0.1);
    let mut f = FloorSpec {
        sand_colour: sand,
        mottle: match level {
            Difficulty::Easy => r.rangef(0.04, 0.12),
            Difficulty::Medium => r.rangef(0.08, 0.22),
            _ => r.rangef(0.12, 0.35),
        },
        mottle_scale_px: r.rangef(80.0, 240.0) * sx,
        grain: match level {
            Difficulty::Easy => r.rangef(0.02, 0.05),
            Difficulty::Medium => r.rangef(0.03, 0.08),
            _ => r.rangef(0.05, 0.14),
        },
        seed: r.seed(),
        ripples: None,
        rocks: None,
        patches: None,
        tiles: None,
    };
    match kind {
        FloorKind::Sand => {}
        FloorKind::Ripples => {
            f.ripples = Some(Ripples {
                period_px: r.rangef(12.0, 60.0) * sx,
                angle_deg: r.rangef(-90.0, 90.0),
                contrast: match level {
                    Difficulty::Easy => r.rangef(0.04, 0.1),
                    Difficulty::Medium => r.rangef(0.1, 0.25),
                    Difficulty::Hard => r.rangef(0.2, 0.5),
                    Difficulty::Extreme => r.rangef(0.15, 0.45),
                },
                waviness_px: r.rangef(3.0, 25.0) * sx,
            });
        }
        FloorKind::Rocks => {
            let rmax = r.rangef(8.0, if hard { 45.0 } else { 30.0 }) * sx;
            f.rocks = Some(Rocks {
                count: match level {
                    Difficulty::Easy => r.int(10, 40),
                    Difficulty::Medium => r.int(30, 120),
                    _ => r.int(60, 220),
                } as u32,
                radius_px: [(rmax * 0.2).max(2.0), rmax],
                colour: {
                    let k = r.rangef(0.5, 1.3);
                    jitter(r, scale(sand, k), 0.15)
                },
                jitter: r.rangef(0.1, 0.4),
            });
        }
        FloorKind::Seagrass => {
            f.patches = Some(Patches {
                coverage: match level {
                    Difficulty::Easy => r.rangef(0.08, 0.2),
                    Difficulty::Medium => r.rangef(0.15, 0.4),
                    _ => r.rangef(0.25, 0.55),
                },
                scale_px: r.rangef(50.0, 160.0) * sx,
                colour: if r.chance(0.6) {
                    jitter(r, [0.05, 0.09, 0.04], 0.3) // seagrass
                } else {
                    jitter(r, [0.08, 0.07, 0.05], 0.3) // dark silt / weed
                },
                blade_angle_deg: r.rangef(-90.0, 90.0),
            });
        }
        FloorKind::Pool => {
            let tile_base = r.pick(&TILE_COLOURS);
            let tile = jitter(r, tile_base, 0.06);
            let dark_grout = r.chance(0.6);
            f.tiles = Some(Tiles {
                size_px: r.rangef(30.0, 90.0) * sx,
                grout_px: r.rangef(1.0, 4.0) * sx.max(0.5),
                colour: tile,
                grout_colour: if dark_grout {
                    scale(tile, r.rangef(0.35, 0.65))
                } else {
                    [0.85, 0.86, 0.84]
                },
                angle_deg: r.rangef(0.0, 90.0),
                jitter: match level {
                    Difficulty::Easy => r.rangef(0.01, 0.04),
                    _ => r.rangef(0.02, 0.1),
                },
                phase_px: [r.rangef(0.0, 90.0), r.rangef(0.0, 90.0)],
                lanes: None,
            });
            f.mottle *= 0.4;
            f.grain *= 0.6;
        }
    }
    f
}

fn random_pipe(r: &mut Rng, level: Difficulty, w: u32, h: u32, floor_luma: f32) -> PipeSpec {
    let sx = w as f64 / 640.0;
    let (cx, cy) = pipetrack_common::geometry::image_centre(w as usize, h as usize);
    let max_off = if level == Difficulty::Easy { 150.0 } else { 200.0 } * sx;
    let angle = r.range(-60.0, 60.0);
    let offset = r.range(-max_off, max_off);
    let width = r.log_range(25.0, 140.0) * sx;
    let curved = level != Difficulty::Easy && r.chance(0.5);
    let kmax = match level {
        Difficulty::Medium => 0.0005,
        _ => 0.0008,
    } / sx;
    let curvature = if curved { r.range(-kmax, kmax) } else { 0.0 };
    let min_ratio = pick_level(level, [1.8f32, 1.3, 1.15, 1.25]);
    let mut colour = r.pick(&PIPE_COLOURS);
    for _ in 0..20 {
        let l = luma(colour);
        if (l / floor_luma).max(floor_luma / l) >= min_ratio {
            break;
        }
        colour = r.pick(&PIPE_COLOURS);
    }
    let colour = jitter(r, colour, 0.08);
    let light_side = r.rangef(-0.6, 0.6);
    let shadow = (level != Difficulty::Easy && r.chance(0.7)).then(|| CastShadow {
        side: if light_side > 0.0 { -1.0 } else { 1.0 },
        width_frac: r.rangef(0.2, 0.8),
        strength: r.rangef(0.25, 0.6),
    });
    let growth = match level {
        Difficulty::Easy => None,
        Difficulty::Medium => r.chance(0.3).then_some(()),
        _ => r.chance(0.5).then_some(()),
    }
    .map(|_| {
        let base = r.pick(&[[0.12, 0.16, 0.06], [0.2, 0.15, 0.08], [0.1, 0.1, 0.08]]);
        Growth {
            colour: jitter(r, base, 0.2),
            coverage: r.rangef(0.15, 0.5),
            scale_px: r.rangef(5.0, 16.0) * sx as f32,
        }
    });
    // Length of the axis in view, for placing buried stretches.
    let half_len = (h as f64 / 2.0) / angle.to_radians().cos().max(0.3);
    let burial_total = match level {
        Difficulty::Hard if r.chance(0.6) => r.range(0.1, 0.4),
        Difficulty::Extreme if r.chance(0.85) => r.range(0.2, 0.5),
        _ => 0.0,
    };
    let mut burial = Vec::new();
    if burial_total > 0.0 {
        let pieces = if r.chance(0.5) { 1 } else { 2 };
        let piece_len = burial_total * 2.0 * half_len / pieces as f64;
        for _ in 0..pieces {
            let ramp = r.range(20.0, 60.0) * sx;
            let len = (piece_len - ramp).max(4.0);
            let start = r.range(-half_len, half_len - len);
            burial.push(Burial {
                from_px: start as f32,
                to_px: (start + len) as f32,
                ramp_px: ramp as f32,
            });
        }
    }
    PipeSpec {
        anchor: [cx + offset, cy],
        angle_deg: angle,
        width_px: width,
        taper: r.range(0.0, 0.0012) / sx,
        curvature,
        colour,
        light_side,
        ambient: r.rangef(0.3, 0.55),
        specular: if r.chance(0.4) { r.rangef(0.1, 0.5) } else { 0.0 },
        shadow,
        growth,
        burial,
        seed: r.seed(),
    }
}

/// A point on the axis (angle `a`, through `p`) at distance `s` along it and
/// `l` to its right.
fn along(p: [f64; 2], a: f64, s: f64, l: f64) -> [f64; 2] {
    let (tx, ty) = pipetrack_common::geometry::axis_direction(a);
    [p[0] + s * tx - l * ty, p[1] + s * ty + l * tx]
}

fn random_line(r: &mut Rng, anchor: [f64; 2], angle: f64, rope: bool, sx: f64) -> LineFeature {
    if rope {
        let lane = r.chance(0.5);
        LineFeature {
            anchor,
            angle_deg: angle,
            curvature: r.range(-0.0004, 0.0004) / sx,
            width_px: r.range(3.0, 9.0) * sx,
            colour: if lane {
                r.pick(&[[0.7, 0.1, 0.08], [0.1, 0.2, 0.6], [0.75, 0.7, 0.1]])
            } else {
                r.pick(&[[0.5, 0.45, 0.3], [0.1, 0.1, 0.1], [0.7, 0.6, 0.1]])
            },
            colour2: if lane {
                [0.75, 0.75, 0.75]
            } else {
                r.pick(&[[0.3, 0.28, 0.2], [0.05, 0.05, 0.05]])
            },
            period_px: if lane { r.rangef(12.0, 30.0) } else { r.rangef(4.0, 9.0) } * sx as f32,
            twist: !lane,
            cylinder: true,
        }
    } else {
        LineFeature {
            anchor,
            angle_deg: angle,
            curvature: r.range(-0.0004, 0.0004) / sx,
            width_px: r.range(6.0, 18.0) * sx,
            colour: r.pick(&PIPE_COLOURS),
            colour2: [0.0; 3],
            period_px: 0.0,
            twist: false,
            cylinder: true,
        }
    }
}

fn random_scene(
    seed: u64,
    level: Difficulty,
    w: u32,
    h: u32,
    floor_kind: Option<FloorKind>,
    pipe: Option<bool>,
) -> SceneSpec {
    let mut r = Rng::new(mix64(seed) ^ (level.index() as u64 + 1).wrapping_mul(0xD1B5_4A32_D192_ED03));
    let sx = w as f64 / 640.0;
    let (cx, cy) = pipetrack_common::geometry::image_centre(w as usize, h as usize);
    let hard = matches!(level, Difficulty::Hard | Difficulty::Extreme);
    let kind = floor_kind.unwrap_or_else(|| {
        if level == Difficulty::Easy {
            let u = r.f64();
            if u < 0.4 {
                FloorKind::Sand
            } else if u < 0.8 {
                FloorKind::Pool
            } else {
                r.pick(&[FloorKind::Ripples, FloorKind::Rocks, FloorKind::Seagrass])
            }
        } else {
            r.pick(&FloorKind::ALL)
        }
    });
    let has_pipe = pipe.unwrap_or_else(|| r.chance(0.85));
    let mut floor = random_floor(&mut r, level, kind, sx as f32);
    let floor_luma = match &floor.tiles {
        Some(t) => luma(t.colour),
        None => luma(floor.sand_colour),
    };
    let mut pipe = has_pipe.then(|| random_pipe(&mut r, level, w, h, floor_luma));
    if kind == FloorKind::Pool {
        if let Some(p) = pipe.as_mut() {
            p.burial.clear(); // sand does not bury pipes in pools
        }
    }
    // The direction that distractors run parallel to.
    let (ref_angle, ref_point, ref_width) = match &pipe {
        Some(p) => (p.angle_deg, p.anchor, p.width_px),
        None => (
            r.range(-60.0, 60.0),
            [cx + r.range(-150.0, 150.0) * sx, cy],
            r.range(30.0, 100.0) * sx,
        ),
    };

    // Lane stripes: pools on Medium+.
    if let Some(t) = floor.tiles.as_mut() {
        let p_lane = pick_level(level, [0.0, 0.25, 0.5, 0.4]);
        if r.chance(p_lane) {
            // On Hard+ half of the lanes run parallel to the pipe (±8°): the
            // tile grid is turned to match.
            let lane_angle = if hard && r.chance(0.5) {
                ref_angle + r.range(-8.0, 8.0)
            } else {
                t.angle_deg as f64 + if r.chance(0.5) { 90.0 } else { 0.0 }
            };
            t.angle_deg = lane_angle as f32;
            let side = r.sign();
            let dist = side * ref_width * r.range(1.2, 4.0);
            let a = lane_angle.to_radians();
            let base = along(ref_point, ref_angle, 0.0, dist);
            t.lanes = Some(LaneStripes {
                angle_deg: lane_angle as f32,
                offset_px: ((base[0] - cx) * a.cos() + (base[1] - cy) * a.sin()) as f32,
                width_px: (r.range(30.0, 110.0) * sx) as f32,
                spacing_px: if r.chance(0.3) {
                    (r.range(250.0, 400.0) * sx) as f32
                } else {
                    0.0
                },
                colour: r.pick(&[[0.02, 0.03, 0.06], [0.03, 0.05, 0.15], [0.04, 0.04, 0.04]]),
            });
        }
    }

    let mut distractors = Vec::new();
    // Lane rope over pools (Medium+).
    if kind == FloorKind::Pool && level != Difficulty::Easy && r.chance(pick_level(level, [0.0, 0.2, 0.35, 0.3])) {
        let a = ref_angle + r.range(-10.0, 10.0);
        let p = along(ref_point, ref_angle, 0.0, r.sign() * ref_width * r.range(1.5, 5.0));
        let mut line = random_line(&mut r, p, a, true, sx);
        line.twist = false;
        line.colour2 = [0.75, 0.75, 0.75];
        distractors.push(Distractor::Rope(line));
    }
    if hard {
        if r.chance(0.35) {
            let a = ref_angle + r.range(-10.0, 10.0);
            let p = along(ref_point, ref_angle, 0.0, r.sign() * ref_width * r.range(1.0, 4.0));
            let ar = a.to_radians();
            let off = (p[0] - cx) * ar.cos() + (p[1] - cy) * ar.sin();
            // Darken the far side (away from the pipe) or the near side.
            let (off, sign) = if r.chance(0.5) { (off, 1.0) } else { (-off, -1.0) };
            distractors.push(Distractor::ShadowEdge(ShadowEdge {
                angle_deg: if sign > 0.0 { a as f32 } else { (a + 180.0) as f32 },
                offset_px: off as f32,
                softness_px: (r.range(4.0, 40.0) * sx) as f32,
                strength: r.rangef(0.25, 0.6),
            }));
        }
        if r.chance(0.35) {
            let a = ref_angle + r.range(-10.0, 10.0);
            let p = along(ref_point, ref_angle, 0.0, r.sign() * ref_width * r.range(1.0, 4.0));
            distractors.push(Distractor::Rope(random_line(&mut r, p, a, true, sx)));
        }
        if r.chance(0.25) {
            let a = ref_angle + r.range(-10.0, 10.0);
            let p = along(ref_point, ref_angle, 0.0, r.sign() * ref_width * r.range(1.2, 4.0));
            distractors.push(Distractor::ThinPipe(random_line(&mut r, p, a, false, sx)));
        }
    }

    // Occluders over the pipe.
    let mut occluders = Vec::new();
    if let Some(p) = &pipe {
        let p_occ = pick_level(level, [0.0, 0.1, 0.35, 0.4]);
        if r.chance(p_occ) {
            let half_len = (h as f64 / 2.0) / p.angle_deg.to_radians().cos().max(0.3);
            let s = r.range(-0.8, 0.8) * half_len;
            let fish = kind == FloorKind::Pool || r.chance(0.35);
            let size = p.width_px * r.range(0.6, 1.8);
            let c = along(
                p.anchor,
                p.angle_deg,
                s,
                0.5 * p.curvature * s * s + r.range(-0.4, 0.4) * p.width_px,
            );
            occluders.push(Occluder {
                kind: if fish { OccluderKind::Fish } else { OccluderKind::Rock },
                centre: c,
                radius_px: if fish {
                    [size * 0.8, size * 0.3]
                } else {
                    [size * 0.6, size * r.range(0.35, 0.6)]
                },
                angle_deg: r.range(-90.0, 90.0),
                colour: if fish {
                    r.pick(&[[0.45, 0.47, 0.5], [0.15, 0.16, 0.18], [0.6, 0.5, 0.2]])
                } else {
                    let k = r.rangef(0.5, 1.0);
                    jitter(&mut r, scale(floor.sand_colour, k), 0.2)
                },
                lumpiness_phase: r.range(0.0, std::f64::consts::TAU),
            });
        }
    }

    let camera = CameraSpec {
        altitude_m: match level {
            Difficulty::Easy => r.rangef(0.8, 1.5),
            Difficulty::Medium => r.rangef(1.0, 2.0),
            Difficulty::Hard => r.rangef(1.2, 2.2),
            Difficulty::Extreme => r.rangef(1.2, 2.2),
        },
        pitch_deg: r.rangef(50.0, 85.0),
        hfov_deg: r.rangef(60.0, 75.0),
    };

    // Water: Jerlov-like attenuation per level (m⁻¹) times a turbidity
    // factor. Clear ocean loses red first; coastal water greens and the
    // blue rises again with dissolved matter and particles.
    let pool = kind == FloorKind::Pool;
    let (att, veil): (Rgb, Rgb) = match level {
        Difficulty::Easy => ([0.35, 0.07, 0.05], [0.05, 0.35, 0.50]),
        Difficulty::Medium => ([0.45, 0.15, 0.16], [0.06, 0.40, 0.42]),
        Difficulty::Hard => ([0.60, 0.30, 0.36], [0.10, 0.38, 0.32]),
        Difficulty::Extreme => ([0.80, 0.50, 0.60], [0.16, 0.36, 0.26]),
    };
    let veil = if pool { [0.08, 0.42, 0.52] } else { veil };
    let turb = match level {
        Difficulty::Easy => r.rangef(0.8, 1.2),
        Difficulty::Medium => r.rangef(0.9, 1.3),
        Difficulty::Hard => r.rangef(1.0, 1.4),
        Difficulty::Extreme => r.rangef(1.0, 1.3),
    };
    let shallow = pool || r.chance(0.3);
    let caustics = (shallow && level != Difficulty::Extreme && r.chance(0.5)).then(|| Caustics {
        scale_px: (r.range(45.0, 120.0) * sx) as f32,
        strength: r.rangef(0.15, 0.5) / if hard { 1.5 } else { 1.0 },
        phase: r.rangef(0.0, 1.0),
    });
    let water = WaterSpec {
        attenuation: scale(att, turb),
        veil: jitter(&mut r, veil, 0.15),
        backscatter: match level {
            Difficulty::Easy => r.rangef(0.05, 0.15),
            Difficulty::Medium => r.rangef(0.15, 0.3),
            Difficulty::Hard => r.rangef(0.3, 0.45),
            Difficulty::Extreme => r.rangef(0.45, 0.65),
        },
        blur_px: match level {
            Difficulty::Easy => r.int(0, 1),
            Difficulty::Medium => r.int(1, 2),
            Difficulty::Hard => r.int(2, 4),
            Difficulty::Extreme => r.int(4, 8),
        } as u32,
        blur_mix: match level {
            Difficulty::Easy => r.rangef(0.1, 0.3),
            Difficulty::Medium => r.rangef(0.3, 0.6),
            Difficulty::Hard => r.rangef(0.5, 0.8),
            Difficulty::Extreme => r.rangef(0.7, 0.9),
        },
        caustics,
        lighting: Lighting {
            ambient: match level {
                Difficulty::Easy => r.rangef(0.7, 1.0),
                _ => r.rangef(0.3, 0.9),
            },
            lamp: match level {
                Difficulty::Easy => r.rangef(0.0, 0.4),
                _ => r.rangef(0.2, 1.2),
            },
            lamp_centre: [r.rangef(-0.15, 0.15), r.rangef(-0.1, 0.25)],
            lamp_sigma: r.rangef(0.25, 0.5),
        },
    };

    let sensor = SensorSpec {
        exposure: r.rangef(0.14, 0.22),
        read_noise: match level {
            Difficulty::Easy => r.rangef(0.001, 0.003),
            Difficulty::Medium => r.rangef(0.003, 0.007),
            Difficulty::Hard => r.rangef(0.006, 0.012),
            Difficulty::Extreme => r.rangef(0.012, 0.025),
        },
        shot_noise: match level {
            Difficulty::Easy => r.rangef(0.0, 0.0002),
            Difficulty::Medium => r.rangef(0.0002, 0.0006),
            Difficulty::Hard => r.rangef(0.0005, 0.0012),
            Difficulty::Extreme => r.rangef(0.001, 0.002),
        },
        snow: match level {
            Difficulty::Easy => None,
            Difficulty::Medium => Some(r.int(20, 150)),
            Difficulty::Hard => Some(r.int(100, 400)),
            Difficulty::Extreme => Some(r.int(400, 1200)),
        }
        .map(|n| Snow {
            count: (n as f64 * sx * sx) as u32,
            size_px: [1.0, 4.0],
            brightness: r.rangef(0.15, 0.5),
            blurred_fraction: r.rangef(0.2, 0.6),
        }),
        jpeg_quality: match level {
            Difficulty::Easy => r.chance(0.33).then(|| r.int(85, 95)),
            Difficulty::Medium => r.chance(0.6).then(|| r.int(70, 95)),
            Difficulty::Hard => r.chance(0.7).then(|| r.int(50, 90)),
            Difficulty::Extreme => r.chance(0.8).then(|| r.int(40, 70)),
        }
        .map(|q| q as u8),
        seed: r.seed(),
    };

    // Keep the floor's texture seed distinct from everything else.
    floor.seed = mix64(floor.seed ^ seed);

    SceneSpec {
        width: w,
        height: h,
        level,
        floor,
        pipe,
        distractors,
        occluders,
        camera,
        water,
        sensor,
    }
}
