//! The synthetic camera: seeded, deterministic frames of a pipe on a seabed
//! or pool floor seen by a forward-down camera through water, with exact
//! ground truth from the geometry.
//!
//! - [`SceneSpec`] holds every parameter (public, so tests and the simulator
//!   can set them); [`SceneSpec::random`] draws one for a [`Difficulty`];
//!   [`standard_set`] is the fixed evaluation mix.
//! - [`render`] draws a spec into a reusable [`SynthFrame`]: the degraded
//!   RGB8 `frame`, the `clean` frame (same scene and water, without noise,
//!   marine snow and JPEG), the visible-pipe `mask` and the [`Truth`].
//! - [`apply_water`] is the water/optics model on its own (linear image +
//!   per-pixel range map), for renderers that ray-cast their own scene.
//!
//! Rendering order: floor albedo → ropes / thin pipes → the pipe's cast
//! shadow and the shaded pipe (with burial and growth) → occluders → shadow
//! edges → water (illumination, caustics, attenuation, forward scatter,
//! backscatter) → auto-exposure → `clean`; then marine snow and sensor noise
//! → sRGB → optional JPEG round trip → `frame`.
//!
//! Modules: [`scene`] (description and randomisation), `floor` (textures),
//! `pipe` (pipe, distractor and occluder rendering), [`water`] (optics),
//! [`sensor`] (exposure, noise, snow, encoding), [`truth`].

mod floor;
mod math;
mod pipe;
mod rng;
pub mod scene;
pub mod sensor;
pub mod truth;
pub mod water;

use pipetrack_common::{FrameBuf, PixelFormat};

pub use scene::{
    standard_set, Burial, CameraSpec, CastShadow, Caustics, Difficulty, Distractor, FloorKind, FloorSpec, Growth,
    LaneStripes, Lighting, LineFeature, Occluder, OccluderKind, Patches, PipeSpec, Ripples, Rocks, SceneSpec,
    SensorSpec, ShadowEdge, Snow, Tiles, WaterSpec,
};
pub use truth::Truth;
pub use water::{apply_water, range_map, LinearRgb, WaterScratch};

/// One rendered frame and everything known about it. Create it once with
/// [`SynthFrame::new`] and pass it to [`render`] for every frame: all buffers
/// are reused (reallocated only when the spec's size changes).
#[derive(Clone, Debug)]
pub struct SynthFrame {
    /// The degraded RGB8 image (what the camera delivers).
    pub frame: FrameBuf,
    /// The same scene through the same water, without sensor noise, marine
    /// snow and JPEG (for PSNR/SSIM of filters).
    pub clean: FrameBuf,
    /// 1 where the visible pipe is (pixel centre inside the band, burial
    /// weight below 0.5, no occluder covering it by 0.5 or more), else 0;
    /// row-major W×H.
    pub mask: Vec<u8>,
    /// Ground truth.
    pub truth: Truth,
    scratch: Scratch,
}

#[derive(Clone, Debug)]
struct Scratch {
    lin: LinearRgb,
    deg: LinearRgb,
    range: Vec<f32>,
    range_key: Option<(CameraSpec, usize, usize)>,
    growth: Vec<f32>,
    spans: Vec<(usize, usize)>,
    floor: floor::FloorScratch,
    water: WaterScratch,
    lut: sensor::SrgbLut,
    idx: Vec<u16>,
    jpeg: Vec<u8>,
}

impl SynthFrame {
    /// Buffers for `width`×`height` frames (black, truth "no pipe").
    pub fn new(width: u32, height: u32) -> Self {
        SynthFrame {
            frame: FrameBuf::new(width, height, PixelFormat::Rgb8),
            clean: FrameBuf::new(width, height, PixelFormat::Rgb8),
            mask: vec![0; width as usize * height as usize],
            truth: Truth::none(),
            scratch: Scratch {
                lin: LinearRgb::new(width as usize, height as usize),
                deg: LinearRgb::new(width as usize, height as usize),
                range: Vec::new(),
                range_key: None,
                growth: Vec::new(),
                spans: Vec::new(),
                floor: floor::FloorScratch::default(),
                water: WaterScratch::default(),
                lut: sensor::SrgbLut::new(),
                idx: Vec::new(),
                jpeg: Vec::new(),
            },
        }
    }

    /// The per-pixel range map (m, row-major W×H) of the last rendered frame.
    pub fn range(&self) -> &[f32] {
        &self.scratch.range
    }

    fn ensure_size(&mut self, w: u32, h: u32) {
        for f in [&mut self.frame, &mut self.clean] {
            if f.meta.width != w || f.meta.height != h || f.meta.format != PixelFormat::Rgb8 {
                *f = FrameBuf::new(w, h, PixelFormat::Rgb8);
            }
        }
        self.mask.resize(w as usize * h as usize, 0);
        self.scratch.lin.resize(w as usize, h as usize);
    }
}

/// Renders `spec` into `out` (frame, clean, mask and truth all replaced).
///
/// Deterministic: the same spec always gives the same bytes. Exposure: the
/// gain is `sensor.exposure / mean luminance` of the clean linear image
/// (clamped to 0.05–50; 1 for a black image), applied to both outputs.
/// Sizes of 0 are not supported (the spec's width and height must be ≥ 1).
pub fn render(spec: &SceneSpec, out: &mut SynthFrame) {
    let (w, h) = (spec.width as usize, spec.height as usize);
    assert!(w > 0 && h > 0, "empty frame size");
    out.ensure_size(spec.width, spec.height);
    let sc = &mut out.scratch;

    let key = (spec.camera.clone(), w, h);
    if sc.range_key.as_ref() != Some(&key) {
        range_map(&spec.camera, w, h, &mut sc.range);
        sc.range_key = Some(key);
    }

    floor::render_floor(&spec.floor, &mut sc.lin, &mut sc.floor);
    for d in &spec.distractors {
        match d {
            Distractor::Rope(l) | Distractor::ThinPipe(l) => pipe::render_line(l, &mut sc.lin, &mut sc.spans),
            Distractor::ShadowEdge(_) => {}
        }
    }
    out.mask.fill(0);
    let mut band_px = 0;
    if let Some(p) = &spec.pipe {
        if let Some(g) = &p.growth {
            sc.growth.clear();
            sc.growth.resize(w * h, 0.0);
            let fbm = floor::Fbm {
                scale: g.scale_px.max(2.0) * 2.0,
                octaves: 4,
                seed: p.seed as u32 ^ 0x6A09_E667,
                amp: 1.0,
            };
            floor::add_fbm(&mut sc.growth, w, h, fbm, &mut sc.floor.noise);
        }
        band_px = pipe::render_pipe(p, &mut sc.lin, &mut out.mask, &sc.growth, &mut sc.spans);
    }
    for o in &spec.occluders {
        pipe::render_occluder(o, &mut sc.lin, &mut out.mask);
    }
    for d in &spec.distractors {
        if let Distractor::ShadowEdge(s) = d {
            pipe::render_shadow_edge(s, &mut sc.lin);
        }
    }
    let mask_px = out.mask.iter().map(|&m| m as usize).sum::<usize>();
    out.truth = match &spec.pipe {
        Some(p) => truth::pipe_truth(p, &spec.occluders, w, h, band_px, mask_px),
        None => Truth::none(),
    };

    apply_water(&spec.water, &mut sc.lin, &sc.range, &mut sc.water);
    let mean = sensor::mean_luma(&sc.lin);
    let gain = if mean > 0.0 {
        (spec.sensor.exposure as f64 / mean).clamp(0.05, 50.0) as f32
    } else {
        1.0
    };
    sensor::encode_srgb(&sc.lin, gain, &sc.lut, &mut sc.idx, &mut out.clean);

    sc.deg.resize(w, h);
    for (d, s) in sc.deg.planes.iter_mut().zip(&sc.lin.planes) {
        for (d, &s) in d.iter_mut().zip(s) {
            *d = s * gain;
        }
    }
    if let Some(snow) = &spec.sensor.snow {
        sensor::add_snow(snow, spec.sensor.seed, spec.water.veil, &mut sc.deg);
    }
    if spec.sensor.read_noise > 0.0 || spec.sensor.shot_noise > 0.0 {
        sensor::add_noise(
            spec.sensor.read_noise,
            spec.sensor.shot_noise,
            spec.sensor.seed,
            &mut sc.deg,
        );
    }
    sensor::encode_srgb(&sc.deg, 1.0, &sc.lut, &mut sc.idx, &mut out.frame);
    if let Some(q) = spec.sensor.jpeg_quality {
        sensor::jpeg_roundtrip(&mut out.frame, q, &mut sc.jpeg);
    }
}
