//! The robot's camera: a pinhole at the front of the sphere, pitched down,
//! rendering the floor, the walls and the pipe by casting every pixel's ray,
//! then through the synthetic generator's underwater image model and sensor.
//!
//! # Geometry
//! The camera is [`pipetrack_common::CameraModel`] (the motion stage uses
//! the same model to turn image measurements into metres). The robot stays
//! at constant altitude, so every pixel's ray meets the floor at a fixed
//! point of the *robot* frame: [`SimCamera::new`] computes those points, the
//! ranges and the texture level once; a frame only rotates and translates
//! them into the world (two multiply-adds per coordinate, row slices).
//!
//! # What a pixel shows
//! 1. **Floor**: the world point where the ray meets the floor, sampled
//!    bilinearly from the baked [`FloorTexture`] at a per-pixel mip level
//!    chosen from the pixel's footprint on the floor, `range/f·√(range/h)`
//!    (the grazing angle's foreshortening), rounded to the nearest of
//!    2⁰, 2¹, 2² texels.
//! 2. **Pool walls**: if that point lies outside the pool, the ray met a
//!    wall first: at the smallest ray parameter t at which it leaves the
//!    floor rectangle, at height h·(1 − t); the wall shows the same tiles at
//!    (distance along the wall, 3 m + height), 10 % darker, and the range is
//!    t × the floor range.
//! 3. **Pipe**: a cylinder of radius a lying on the floor along the rounded
//!    polyline. For a pixel, Q is where its ray crosses the plane of the
//!    axis (height a) and N the axis point nearest to Q (horizontally;
//!    clamped to a segment, so the pipe ends are rounded). In the vertical
//!    plane across the axis through Q, the ray passes the axis at
//!    ρ = |QN|·h / √(D_n² + h²) (D_n the ray's horizontal run along QN per
//!    its drop h): the ray hits the pipe iff ρ < a, and the entry point
//!    gives the surface normal. Shading: ambient (pool 0.5: skylight and
//!    the walls' reflections; seabed 0.35) plus Lambert for the rest
//!    (pool: sunlight from above, slightly from +x, +y; seabed: the robot's
//!    lamp, i.e. the view direction) plus a weak specular highlight
//!    ((N·H)¹⁶ × 0.12). Coverage is anti-aliased over one pixel:
//!    clamp((a − ρ)·f/range + ½, 0, 1), times (1 − burial) at the nearest
//!    point's arc length ([`World::burial_at`]). The floor next to the pipe
//!    is darkened by contact shadow, 1 − 0.4·(1 − burial)·e^(−max(d − a, 0)/(0.6 a))
//!    with d the floor point's distance from the axis. Only 32 × 16 pixel
//!    tiles whose floor region comes within 3a + 1 cm of a segment are
//!    evaluated, each against the segments that come that close.
//! 4. **Water and sensor**: [`apply_water`] with the pixel ranges (pipe
//!    pixels at the axis-plane range), auto-exposure toward a mean luminance
//!    of 0.18 (gain smoothed over frames: 30 % of the way per frame, clamped
//!    to 0.05–50), marine snow, noise and sRGB encoding from
//!    `pipetrack_capture::synth::sensor`.
//!
//! # Truth
//! [`ImageTruth`]: the pipe's axis in the image in the convention of
//! `docs/CONVENTIONS.md`, from the geometry: the middle row of the image
//! seen on the plane of the axis (a [`CameraModel`] with `height_m` − a)
//! is intersected with the centreline in the robot frame; of the crossings
//! inside the image the one nearest the centre column is taken, and the
//! segment through it is projected ([`CameraModel::floor_line_to_image`]).

use pipetrack_capture::synth::sensor::{add_noise, add_snow, encode_srgb, mean_luma, SrgbLut};
use pipetrack_capture::synth::{apply_water, LinearRgb, WaterScratch};
use pipetrack_common::config::InvalidConfig;
use pipetrack_common::geometry::image_centre;
use pipetrack_common::{CameraModel, FloorPoint, FrameBuf, PixelFormat};

use crate::robot::RobotState;
use crate::scenario::WorldKind;
use crate::texture::{FloorTexture, MIP_LEVELS, TEXTURE_SIZE};
use crate::world::{World, BURIAL_RAMP_M};

/// Tile width, pixels.
const TILE_W: usize = 32;
/// Tile height, pixels.
const TILE_H: usize = 16;

/// The pipe's axis in the image, from the geometry (module docs).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ImageTruth {
    /// The centreline crosses the middle row inside the image.
    pub crosses_middle_row: bool,
    /// It crosses, and the pipe is less than half buried there.
    pub visible: bool,
    /// Axis angle, degrees, (−90, 90] (0 when not crossing).
    pub angle_deg: f64,
    /// Axis offset on the middle row, pixels (0 when not crossing).
    pub offset_px: f64,
    /// Pipe width across the axis at the middle row, pixels: the image
    /// distance, across the axis, of the two points ±a beside the crossing
    /// on the axis plane (a flat band of the pipe's diameter; 0 when not crossing).
    pub width_px: f64,
    /// Arc length of the crossing from the pipe's start, metres.
    pub s_m: f64,
    /// Pixels whose pipe coverage (after burial) exceeds one half.
    pub pipe_pixels: u32,
    /// Turbidity used for the frame (at the robot's position).
    pub turbidity: f64,
}

#[derive(Clone, Copy, Debug)]
struct Tile {
    x0: usize,
    x1: usize,
    y0: usize,
    y1: usize,
    /// Robot-frame floor points of the four corner pixels.
    corners: [[f32; 2]; 4],
}

#[derive(Clone, Copy, Debug, Default)]
struct SegF {
    ax: f32,
    ay: f32,
    tx: f32,
    ty: f32,
    len: f32,
    s0: f32,
    bbox: [f32; 4],
}

/// The simulated camera (module docs). Create once per world; every buffer
/// is reused between frames.
#[derive(Clone, Debug)]
pub struct SimCamera {
    model: CameraModel,
    w: usize,
    focal: f32,
    /// Robot-frame floor point of each pixel (x forward, y right), metres.
    fx: Vec<f32>,
    fy: Vec<f32>,
    /// Camera-to-floor distance of each pixel, metres.
    range0: Vec<f32>,
    /// Texture level of each pixel.
    mip: Vec<u8>,
    tiles: Vec<Tile>,
    texture: FloorTexture,
    lin: LinearRgb,
    range: Vec<f32>,
    wx: Vec<f32>,
    wy: Vec<f32>,
    mask: Vec<u8>,
    water: WaterScratch,
    lut: SrgbLut,
    idx: Vec<u16>,
    frame: FrameBuf,
    gain: Option<f32>,
    view_segs: Vec<SegF>,
    cand: Vec<SegF>,
    truth: ImageTruth,
}

/// exp(−x) for x ≥ 0, as 1/(1 + x + x²/2 + x³/6) (within 10 % for x ≤ 3,
/// positive and decreasing everywhere; for soft shading only).
#[inline(always)]
fn soft_exp_neg(x: f32) -> f32 {
    1.0 / (1.0 + x * (1.0 + x * (0.5 + x * (1.0 / 6.0))))
}

#[inline(always)]
fn smooth(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

impl SimCamera {
    /// A camera `model` for `world` (bakes the floor texture and computes the
    /// per-pixel rays once).
    ///
    /// Errors: the model's first invalid field ([`CameraModel::validate`]),
    /// or `camera.pitch_deg` when some pixel's ray does not meet the floor.
    pub fn new(world: &World, model: CameraModel) -> Result<SimCamera, InvalidConfig> {
        model.validate()?;
        let (w, h) = (model.width as usize, model.height as usize);
        let texture = FloorTexture::bake(world);
        let focal = model.focal_px();
        let cam_h = model.height_m;
        let n = w * h;
        let (mut fx, mut fy, mut range0, mut mip) = (vec![0f32; n], vec![0f32; n], vec![0f32; n], vec![0u8; n]);
        for y in 0..h {
            for x in 0..w {
                let p = model
                    .image_to_floor(x as f64, y as f64)
                    .ok_or_else(|| InvalidConfig::new("camera.pitch_deg", "some pixels do not see the floor"))?;
                let i = y * w + x;
                fx[i] = p.x as f32;
                fy[i] = p.y as f32;
                let r = ((p.x - model.x_forward_m).powi(2) + p.y * p.y + cam_h * cam_h).sqrt();
                range0[i] = r as f32;
                let fp = r / focal * (r / cam_h).sqrt();
                let lvl = (fp / texture.texel_m as f64)
                    .log2()
                    .round()
                    .clamp(0.0, (MIP_LEVELS - 1) as f64);
                mip[i] = lvl as u8;
            }
        }
        let mut tiles = Vec::new();
        for y0 in (0..h).step_by(TILE_H) {
            for x0 in (0..w).step_by(TILE_W) {
                let (x1, y1) = ((x0 + TILE_W).min(w), (y0 + TILE_H).min(h));
                let c = |x: usize, y: usize| [fx[y * w + x], fy[y * w + x]];
                tiles.push(Tile {
                    x0,
                    x1,
                    y0,
                    y1,
                    corners: [c(x0, y0), c(x1 - 1, y0), c(x0, y1 - 1), c(x1 - 1, y1 - 1)],
                });
            }
        }
        let mut frame = FrameBuf::new(model.width, model.height, PixelFormat::Rgb8);
        frame.meta.seq = 0;
        Ok(SimCamera {
            model,
            w,
            focal: focal as f32,
            fx,
            fy,
            range0,
            mip,
            tiles,
            texture,
            lin: LinearRgb::new(w, h),
            range: vec![0.0; n],
            wx: vec![0.0; n],
            wy: vec![0.0; n],
            mask: vec![0; n],
            water: WaterScratch::default(),
            lut: SrgbLut::new(),
            idx: Vec::new(),
            frame,
            gain: None,
            view_segs: Vec::new(),
            cand: Vec::new(),
            truth: ImageTruth::default(),
        })
    }

    /// The camera model.
    pub fn model(&self) -> &CameraModel {
        &self.model
    }

    /// The last rendered frame (RGB8, packed).
    pub fn frame(&self) -> &FrameBuf {
        &self.frame
    }

    /// The truth of the last rendered frame.
    pub fn truth(&self) -> &ImageTruth {
        &self.truth
    }

    /// The visible-pipe mask of the last rendered frame: 1 where the pipe's
    /// coverage after burial exceeds ½, else 0; row-major W×H.
    pub fn pipe_mask(&self) -> &[u8] {
        &self.mask
    }

    /// Forgets the auto-exposure state (the next frame exposes from scratch).
    pub fn reset_exposure(&mut self) {
        self.gain = None;
    }

    /// Renders what the camera sees with the robot at `pose` at simulated
    /// time `time_s`, as frame number `frame_no` (the frame's `seq`; its
    /// `timestamp_ns` is `time_s` in nanoseconds, rounded down), and
    /// computes its truth. Returns the frame. Does not allocate once the
    /// first frame has been rendered (the water model's scratch grows to
    /// the frame size on first use).
    pub fn render(&mut self, world: &World, pose: &RobotState, time_s: f64, frame_no: u64) -> &FrameBuf {
        let turb = world.turbidity_at([pose.x, pose.y]);
        self.floor_pass(world, pose);
        self.mask.fill(0);
        let pipe_pixels = self.pipe_pass(world, pose);
        let spec = world.water_spec(turb, time_s);
        apply_water(&spec, &mut self.lin, &self.range, &mut self.water);
        let mean = mean_luma(&self.lin);
        let target = if mean > 0.0 {
            (0.18 / mean).clamp(0.05, 50.0) as f32
        } else {
            1.0
        };
        let gain = match self.gain {
            Some(g) => g + 0.3 * (target - g),
            None => target,
        };
        self.gain = Some(gain);
        for p in &mut self.lin.planes {
            for v in p.iter_mut() {
                *v *= gain;
            }
        }
        let sensor = world.sensor_spec(turb, frame_no);
        if let Some(snow) = &sensor.snow {
            add_snow(snow, sensor.seed, spec.veil, &mut self.lin);
        }
        add_noise(sensor.read_noise, sensor.shot_noise, sensor.seed, &mut self.lin);
        encode_srgb(&self.lin, 1.0, &self.lut, &mut self.idx, &mut self.frame);
        self.frame.meta.seq = frame_no;
        self.frame.meta.timestamp_ns = (time_s.max(0.0) * 1e9) as u64;
        let mut truth = image_truth(&self.model, world, pose);
        truth.pipe_pixels = pipe_pixels;
        truth.turbidity = turb;
        self.truth = truth;
        &self.frame
    }

    /// Floor and walls into `lin`, world coordinates into `wx`/`wy`, ranges
    /// into `range`.
    fn floor_pass(&mut self, world: &World, pose: &RobotState) {
        let w = self.w;
        let (sn, cs) = pose.heading_rad.sin_cos();
        let (sn, cs) = (sn as f32, cs as f32);
        let (px, py) = (pose.x as f32, pose.y as f32);
        let xf = self.model.x_forward_m as f32;
        let (cx, cy) = (px + cs * xf, py + sn * xf);
        let cam_h = self.model.height_m as f32;
        let pool = world.kind == WorldKind::Pool;
        let (len, wid) = (world.size_m[0] as f32, world.size_m[1] as f32);
        let tex = &self.texture;
        let [lr, lg, lb] = &mut self.lin.planes;
        let rows = self
            .fx
            .chunks_exact(w)
            .zip(self.fy.chunks_exact(w))
            .zip(self.wx.chunks_exact_mut(w).zip(self.wy.chunks_exact_mut(w)))
            .zip(self.range0.chunks_exact(w).zip(self.range.chunks_exact_mut(w)))
            .zip(self.mip.chunks_exact(w))
            .zip(
                lr.chunks_exact_mut(w)
                    .zip(lg.chunks_exact_mut(w))
                    .zip(lb.chunks_exact_mut(w)),
            );
        for (((((bx, by), (wxr, wyr)), (r0, rr)), mip), ((pr, pg), pb)) in rows {
            for (((x, y), &a), &b) in wxr.iter_mut().zip(wyr.iter_mut()).zip(bx).zip(by) {
                *x = px + cs * a - sn * b;
                *y = py + sn * a + cs * b;
            }
            rr.copy_from_slice(r0);
            for i in 0..w {
                let c = sample(tex, mip[i], wxr[i], wyr[i]);
                pr[i] = c[0];
                pg[i] = c[1];
                pb[i] = c[2];
            }
            if !pool {
                continue;
            }
            let outside = wxr
                .iter()
                .zip(wyr.iter())
                .any(|(&x, &y)| x < 0.0 || x > len || y < 0.0 || y > wid);
            if !outside {
                continue;
            }
            for i in 0..w {
                let (x, y) = (wxr[i], wyr[i]);
                if x >= 0.0 && x <= len && y >= 0.0 && y <= wid {
                    continue;
                }
                let (dx, dy) = (x - cx, y - cy);
                let tx = if x > len {
                    (len - cx) / dx
                } else if x < 0.0 {
                    -cx / dx
                } else {
                    1.0
                };
                let ty = if y > wid {
                    (wid - cy) / dy
                } else if y < 0.0 {
                    -cy / dy
                } else {
                    1.0
                };
                let t = tx.min(ty).clamp(0.0, 1.0);
                let (hx, hy) = (cx + t * dx, cy + t * dy);
                let z = cam_h * (1.0 - t);
                let along = if tx < ty { hy } else { hx };
                let c = sample(tex, mip[i], along, 3.0 + z);
                pr[i] = 0.9 * c[0];
                pg[i] = 0.9 * c[1];
                pb[i] = 0.9 * c[2];
                rr[i] = r0[i] * t.max(0.01);
                wxr[i] = hx;
                wyr[i] = hy;
            }
        }
    }

    /// The pipe over the floor (module docs, item 3); returns the number of
    /// pixels with coverage > ½.
    fn pipe_pass(&mut self, world: &World, pose: &RobotState) -> u32 {
        let a = world.pipe_radius_m as f32;
        let cam_h = self.model.height_m as f32;
        let k = (cam_h - a) / cam_h;
        let reach = 3.0 * a + 0.01;
        let (sn, cs) = pose.heading_rad.sin_cos();
        let (sn, cs) = (sn as f32, cs as f32);
        let (px, py) = (pose.x as f32, pose.y as f32);
        let xf = self.model.x_forward_m as f32;
        let (cx, cy) = (px + cs * xf, py + sn * xf);
        let to_world = |p: [f32; 2]| [px + cs * p[0] - sn * p[1], py + sn * p[0] + cs * p[1]];

        // Segments near the whole view.
        let mut vb = [cx, cy, cx, cy];
        for t in &self.tiles {
            for c in t.corners {
                let q = to_world(c);
                vb = [vb[0].min(q[0]), vb[1].min(q[1]), vb[2].max(q[0]), vb[3].max(q[1])];
            }
        }
        let vb = [vb[0] - reach, vb[1] - reach, vb[2] + reach, vb[3] + reach];
        self.view_segs.clear();
        let pipe = &world.pipe;
        for i in 0..pipe.segments() {
            let (p0, p1) = (pipe.points[i], pipe.points[i + 1]);
            let bb = [
                p0[0].min(p1[0]) as f32,
                p0[1].min(p1[1]) as f32,
                p0[0].max(p1[0]) as f32,
                p0[1].max(p1[1]) as f32,
            ];
            if bb[0] > vb[2] || bb[2] < vb[0] || bb[1] > vb[3] || bb[3] < vb[1] {
                continue;
            }
            let l = (pipe.cum[i + 1] - pipe.cum[i]) as f32;
            self.view_segs.push(SegF {
                ax: p0[0] as f32,
                ay: p0[1] as f32,
                tx: ((p1[0] - p0[0]) / (l as f64)) as f32,
                ty: ((p1[1] - p0[1]) / (l as f64)) as f32,
                len: l,
                s0: pipe.cum[i] as f32,
                bbox: bb,
            });
        }
        if self.view_segs.is_empty() {
            return 0;
        }
        let buried: Vec<[f32; 2]> = world.buried.iter().map(|b| [b[0] as f32, b[1] as f32]).collect();
        let ramp = 0.5 * BURIAL_RAMP_M as f32;
        let albedo = world.pipe_albedo;
        let pool = world.kind == WorldKind::Pool;
        let amb = if pool { 0.5f32 } else { 0.35 };
        // Sunlight for the pool (x, y, up), normalised.
        let (lx, ly, lu) = {
            let (x, y, u) = (0.3f32, 0.2f32, 1.0f32);
            let n = (x * x + y * y + u * u).sqrt();
            (x / n, y / n, u / n)
        };
        let (hsx, hsy, hsu) = (lx, ly, lu);
        let focal = self.focal;
        let w = self.w;
        let mut count = 0u32;
        let tiles = std::mem::take(&mut self.tiles);
        for t in &tiles {
            // World bounding box of the tile's floor points and axis-plane points.
            let mut bb = [f32::MAX, f32::MAX, f32::MIN, f32::MIN];
            for c in t.corners {
                let p = to_world(c);
                let q = [cx + (p[0] - cx) * k, cy + (p[1] - cy) * k];
                for v in [p, q] {
                    bb = [bb[0].min(v[0]), bb[1].min(v[1]), bb[2].max(v[0]), bb[3].max(v[1])];
                }
            }
            let bb = [bb[0] - reach, bb[1] - reach, bb[2] + reach, bb[3] + reach];
            self.cand.clear();
            self.cand.extend(
                self.view_segs
                    .iter()
                    .filter(|s| !(s.bbox[0] > bb[2] || s.bbox[2] < bb[0] || s.bbox[1] > bb[3] || s.bbox[3] < bb[1])),
            );
            if self.cand.is_empty() {
                continue;
            }
            let n = t.x1 - t.x0;
            for y in t.y0..t.y1 {
                let rs = y * w + t.x0..y * w + t.x1;
                let (wxr, wyr) = (&self.wx[rs.clone()], &self.wy[rs.clone()]);
                let r0 = &self.range0[rs.clone()];
                let mut qx = [0f32; TILE_W];
                let mut qy = [0f32; TILE_W];
                for (q, &p) in qx.iter_mut().zip(wxr.iter()) {
                    *q = cx + (p - cx) * k;
                }
                for (q, &p) in qy.iter_mut().zip(wyr.iter()) {
                    *q = cy + (p - cy) * k;
                }
                let mut best = [f32::MAX; TILE_W];
                let mut bdx = [0f32; TILE_W];
                let mut bdy = [0f32; TILE_W];
                let mut bs = [0f32; TILE_W];
                for s in &self.cand {
                    for i in 0..n {
                        let (vx, vy) = (qx[i] - s.ax, qy[i] - s.ay);
                        let along = (vx * s.tx + vy * s.ty).clamp(0.0, s.len);
                        let (dx, dy) = (vx - along * s.tx, vy - along * s.ty);
                        let d2 = dx * dx + dy * dy;
                        let better = d2 < best[i];
                        best[i] = if better { d2 } else { best[i] };
                        bdx[i] = if better { dx } else { bdx[i] };
                        bdy[i] = if better { dy } else { bdy[i] };
                        bs[i] = if better { s.s0 + along } else { bs[i] };
                    }
                }
                let [lr, lg, lb] = &mut self.lin.planes;
                let (pr, pg, pb) = (&mut lr[rs.clone()], &mut lg[rs.clone()], &mut lb[rs.clone()]);
                let rr = &mut self.range[rs.clone()];
                let mrow = &mut self.mask[rs.clone()];
                for i in 0..n {
                    let dist = best[i].sqrt().max(1e-6);
                    let (nx, ny) = (bdx[i] / dist, bdy[i] / dist);
                    let (ddx, ddy) = (wxr[i] - cx, wyr[i] - cy);
                    let dn = ddx * nx + ddy * ny;
                    let len2 = (dn * dn + cam_h * cam_h).sqrt();
                    let (en, eu) = (dn / len2, -cam_h / len2);
                    let rho = dist * cam_h / len2;
                    let tc = -dist * en;
                    let tin = tc - (a * a - rho * rho).max(0.0).sqrt();
                    let (nn, nu) = ((dist + tin * en) / a, (tin * eu) / a);
                    // Lighting in the plane across the axis.
                    let (l_n, l_u) = if pool { (lx * nx + ly * ny, lu) } else { (-en, -eu) };
                    let lam = (nn * l_n + nu * l_u).max(0.0);
                    let (h_n, h_u) = if pool {
                        let (hn, hu) = (hsx * nx + hsy * ny - en, hsu - eu);
                        let hl = (hn * hn + hu * hu).sqrt().max(1e-6);
                        (hn / hl, hu / hl)
                    } else {
                        (-en, -eu)
                    };
                    let mut sp = (nn * h_n + nu * h_u).max(0.0);
                    sp *= sp;
                    sp *= sp;
                    sp *= sp;
                    sp *= sp;
                    let shade = amb + (1.0 - amb) * lam;
                    let mut bur = 0.0f32;
                    for b in &buried {
                        let v =
                            smooth(b[0] - ramp, b[0] + ramp, bs[i]) * (1.0 - smooth(b[1] - ramp, b[1] + ramp, bs[i]));
                        bur = bur.max(v);
                    }
                    let rq = r0[i] * k;
                    let cov = ((a - rho) * focal / rq + 0.5).clamp(0.0, 1.0);
                    let alpha = cov * (1.0 - bur);
                    // Contact shadow on the floor beside the pipe.
                    let (fdx, fdy) = (bdx[i] + ddx * (1.0 - k), bdy[i] + ddy * (1.0 - k));
                    let dfl = (fdx * fdx + fdy * fdy).sqrt();
                    let ao = 1.0 - 0.4 * (1.0 - bur) * soft_exp_neg((dfl - a).max(0.0) / (0.6 * a));
                    let spec = 0.12 * sp;
                    pr[i] = pr[i] * ao * (1.0 - alpha) + (albedo[0] * shade + spec) * alpha;
                    pg[i] = pg[i] * ao * (1.0 - alpha) + (albedo[1] * shade + spec) * alpha;
                    pb[i] = pb[i] * ao * (1.0 - alpha) + (albedo[2] * shade + spec) * alpha;
                    rr[i] += (rq - rr[i]) * alpha;
                    let inside = alpha > 0.5;
                    mrow[i] = inside as u8;
                    count += inside as u32;
                }
            }
        }
        self.tiles = tiles;
        count
    }
}

/// Bilinear sample of the texture at world (x, y) metres on `level`
/// (texel centres at (i + ½)·texel; coordinates wrap with the period).
#[inline(always)]
fn sample(tex: &FloorTexture, level: u8, x: f32, y: f32) -> [f32; 3] {
    let l = (level as usize).min(MIP_LEVELS - 1);
    let n = TEXTURE_SIZE >> l;
    let mask = n as i32 - 1;
    let inv = 1.0 / (tex.texel_m * (1u32 << l) as f32);
    let (u, v) = (x * inv - 0.5, y * inv - 0.5);
    let (fu, fv) = (u.floor(), v.floor());
    let (tu, tv) = (u - fu, v - fv);
    let (iu, iv) = (fu as i32, fv as i32);
    let (u0, u1) = ((iu & mask) as usize, ((iu + 1) & mask) as usize);
    let (v0, v1) = ((iv & mask) as usize, ((iv + 1) & mask) as usize);
    let t = &tex.levels[l];
    let (a, b, c, d) = (t[v0 * n + u0], t[v0 * n + u1], t[v1 * n + u0], t[v1 * n + u1]);
    let mut out = [0f32; 3];
    for (k, o) in out.iter_mut().enumerate() {
        let top = a[k] as f32 + (b[k] as f32 - a[k] as f32) * tu;
        let bot = c[k] as f32 + (d[k] as f32 - c[k] as f32) * tu;
        *o = (top + (bot - top) * tv) * (1.0 / 255.0);
    }
    out
}

/// The pipe's axis in the image for the robot at `pose` (module docs,
/// "Truth"); `pipe_pixels` and `turbidity` are left 0.
pub fn image_truth(model: &CameraModel, world: &World, pose: &RobotState) -> ImageTruth {
    let a = world.pipe_radius_m;
    let axis_cam = CameraModel {
        height_m: model.height_m - a,
        ..*model
    };
    let (w, h) = (model.width as usize, model.height as usize);
    let (cx, cy) = image_centre(w, h);
    let (Some(p0), Some(p1)) = (
        axis_cam.image_to_floor(0.0, cy),
        axis_cam.image_to_floor(w as f64 - 1.0, cy),
    ) else {
        return ImageTruth::default();
    };
    let (sn, cs) = pose.heading_rad.sin_cos();
    let to_robot = |p: [f64; 2]| {
        let (dx, dy) = (p[0] - pose.x, p[1] - pose.y);
        [cs * dx + sn * dy, -sn * dx + cs * dy]
    };
    let pipe = &world.pipe;
    let (rx, ry) = (p1.x - p0.x, p1.y - p0.y);
    let mut best: Option<(f64, [f64; 2], f64, f64)> = None; // (|u − cx|, point, heading, s)
    let mut prev = pipe.points.first().map(|&p| to_robot(p));
    for i in 0..pipe.segments() {
        let (Some(a0), b0) = (prev, to_robot(pipe.points[i + 1])) else {
            break;
        };
        prev = Some(b0);
        let (sx, sy) = (b0[0] - a0[0], b0[1] - a0[1]);
        let den = sx * ry - sy * rx;
        if den.abs() < 1e-15 {
            continue;
        }
        let (qx, qy) = (p0.x - a0[0], p0.y - a0[1]);
        let s = (qx * ry - qy * rx) / den;
        let t = (qx * sy - qy * sx) / den;
        if !(0.0..=1.0).contains(&s) || !(0.0..=1.0).contains(&t) {
            continue;
        }
        let u = t * (w as f64 - 1.0);
        let d = (u - cx).abs();
        if best.is_none_or(|b| d < b.0) {
            let pt = [a0[0] + s * sx, a0[1] + s * sy];
            let arc = pipe.cum[i] + s * (pipe.cum[i + 1] - pipe.cum[i]);
            best = Some((d, pt, sy.atan2(sx), arc));
        }
    }
    let Some((_, pt, heading, s_m)) = best else {
        return ImageTruth::default();
    };
    let fp = FloorPoint { x: pt[0], y: pt[1] };
    let Some((angle_deg, offset_px)) = axis_cam.floor_line_to_image(fp, heading) else {
        return ImageTruth::default();
    };
    // Width: the two points ±a across the axis, projected, measured across the image axis.
    let (nx, ny) = (-heading.sin(), heading.cos());
    let width_px = match (
        axis_cam.floor_to_image(FloorPoint {
            x: pt[0] + a * nx,
            y: pt[1] + a * ny,
        }),
        axis_cam.floor_to_image(FloorPoint {
            x: pt[0] - a * nx,
            y: pt[1] - a * ny,
        }),
    ) {
        (Some(l), Some(r)) => {
            let (dx, dy) = pipetrack_common::geometry::axis_direction(angle_deg);
            let (ex, ey) = (r.0 - l.0, r.1 - l.1);
            (ex * -dy + ey * dx).abs()
        }
        _ => 0.0,
    };
    ImageTruth {
        crosses_middle_row: true,
        visible: world.burial_at(s_m) < 0.5,
        angle_deg,
        offset_px,
        width_px,
        s_m,
        pipe_pixels: 0,
        turbidity: 0.0,
    }
}
