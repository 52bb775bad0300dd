//! PNG plots of a run: the top view of the pipe and the robot's path, and
//! the robot's actual vs ideal heading over time. A tiny plotter on an
//! `image::RgbImage`: axes with "nice" ticks labelled in the built-in
//! [`crate::font`], polylines, and a legend.

use std::path::Path;

use image::{Rgb, RgbImage};

use crate::font::{glyph, text_width, ADVANCE, GLYPH_H};
use crate::run::TraceSample;
use crate::scenario::WorldKind;
use crate::world::World;

/// White.
const WHITE: Rgb<u8> = Rgb([255, 255, 255]);
/// Axis and text colour.
const INK: Rgb<u8> = Rgb([30, 30, 30]);
/// Grid colour.
const GRID: Rgb<u8> = Rgb([225, 225, 225]);
/// The pipe.
const PIPE: Rgb<u8> = Rgb([120, 120, 120]);
/// Buried stretches of the pipe.
const BURIED: Rgb<u8> = Rgb([200, 170, 110]);
/// The robot's path / actual heading.
const ROBOT: Rgb<u8> = Rgb([30, 90, 200]);
/// The ideal heading.
const IDEAL: Rgb<u8> = Rgb([230, 120, 20]);
/// Pool walls.
const WALL: Rgb<u8> = Rgb([90, 160, 190]);

/// A drawing surface.
pub struct Canvas {
    /// The pixels.
    pub img: RgbImage,
}

impl Canvas {
    /// A white `w` × `h` canvas.
    pub fn new(w: u32, h: u32) -> Canvas {
        Canvas {
            img: RgbImage::from_pixel(w, h, WHITE),
        }
    }

    /// Sets pixel (x, y) if it lies on the canvas.
    pub fn put(&mut self, x: i64, y: i64, c: Rgb<u8>) {
        if x >= 0 && y >= 0 && (x as u32) < self.img.width() && (y as u32) < self.img.height() {
            self.img.put_pixel(x as u32, y as u32, c);
        }
    }

    /// A filled axis-aligned rectangle [x0, x1] × [y0, y1] (inclusive, clipped).
    pub fn fill_rect(&mut self, x0: i64, y0: i64, x1: i64, y1: i64, c: Rgb<u8>) {
        for y in y0.min(y1)..=y0.max(y1) {
            for x in x0.min(x1)..=x0.max(x1) {
                self.put(x, y, c);
            }
        }
    }

    /// A line from (x0, y0) to (x1, y1) of `width` pixels: squares of side
    /// `width` stamped every half pixel along it (clipped).
    pub fn line(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, width: u32, c: Rgb<u8>) {
        let n = ((x1 - x0).hypot(y1 - y0) * 2.0).ceil().max(1.0) as usize;
        let r0 = -((width as i64 - 1) / 2);
        let r1 = width as i64 / 2;
        for i in 0..=n {
            let t = i as f64 / n as f64;
            let (x, y) = ((x0 + (x1 - x0) * t).round() as i64, (y0 + (y1 - y0) * t).round() as i64);
            self.fill_rect(x + r0, y + r0, x + r1, y + r1, c);
        }
    }

    /// `s` with its top-left corner at (x, y), each font pixel drawn as a
    /// `scale` × `scale` square.
    pub fn text(&mut self, x: i64, y: i64, s: &str, scale: u32, c: Rgb<u8>) {
        let sc = scale as i64;
        for (k, ch) in s.chars().enumerate() {
            let rows = glyph(ch);
            let ox = x + k as i64 * ADVANCE as i64 * sc;
            for (r, bits) in rows.iter().enumerate() {
                for col in 0..5 {
                    if bits & (1 << (4 - col)) != 0 {
                        let (px, py) = (ox + col * sc, y + r as i64 * sc);
                        self.fill_rect(px, py, px + sc - 1, py + sc - 1, c);
                    }
                }
            }
        }
    }

    /// Writes the canvas as PNG.
    pub fn save(&self, path: &Path) -> image::ImageResult<()> {
        self.img.save_with_format(path, image::ImageFormat::Png)
    }
}

/// "Nice" tick positions covering [lo, hi] with about `target` intervals:
/// the step is 1, 2 or 5 × 10ⁿ, the smallest of those ≥ (hi − lo)/target;
/// ticks are the multiples of the step within [lo, hi] (a tiny tolerance
/// keeps the ends). Returns (step, ticks). A degenerate range gives step 1
/// and the single tick `lo`.
pub fn nice_ticks(lo: f64, hi: f64, target: usize) -> (f64, Vec<f64>) {
    let span = hi - lo;
    if !(span > 0.0 && span.is_finite()) {
        return (1.0, vec![lo]);
    }
    let raw = span / target.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 5.0, 10.0]
        .iter()
        .map(|m| m * mag)
        .find(|&s| s >= raw * (1.0 - 1e-9))
        .unwrap_or(10.0 * mag);
    let first = (lo / step - 1e-9).ceil() as i64;
    let last = (hi / step + 1e-9).floor() as i64;
    (step, (first..=last).map(|i| i as f64 * step).collect())
}

/// A tick label: as many decimals as the step needs (0 for steps ≥ 1,
/// otherwise −floor(log10 step)), with "-0" printed as "0".
fn tick_label(v: f64, step: f64) -> String {
    let dec = if step >= 1.0 {
        0
    } else {
        (-step.log10().floor()) as usize
    };
    let s = format!("{v:.dec$}");
    if s.trim_start_matches('-').chars().all(|c| c == '0' || c == '.') {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

/// A rectangular plot area mapping data to pixels.
#[derive(Clone, Copy, Debug)]
pub struct Axes {
    /// Plot area in pixels: left, top, right, bottom.
    pub area: [f64; 4],
    /// Data x range [min, max].
    pub x: [f64; 2],
    /// Data y range [min, max].
    pub y: [f64; 2],
    /// Whether data y grows downward on the page (the world's top view,
    /// z down) instead of upward.
    pub y_down: bool,
}

impl Axes {
    /// Pixel of data point (x, y).
    pub fn px(&self, x: f64, y: f64) -> (f64, f64) {
        let [l, t, r, b] = self.area;
        let u = l + (x - self.x[0]) / (self.x[1] - self.x[0]) * (r - l);
        let fy = (y - self.y[0]) / (self.y[1] - self.y[0]);
        let v = if self.y_down {
            t + fy * (b - t)
        } else {
            b - fy * (b - t)
        };
        (u, v)
    }

    /// Draws the frame, grid, ticks with numbers and the axis labels.
    pub fn draw(&self, c: &mut Canvas, xlabel: &str, ylabel: &str) {
        let [l, t, r, b] = self.area;
        let (xs, xt) = nice_ticks(self.x[0], self.x[1], 8);
        let (ys, yt) = nice_ticks(self.y[0], self.y[1], 6);
        for &v in &xt {
            let (u, _) = self.px(v, self.y[0]);
            c.line(u, t, u, b, 1, GRID);
            c.line(u, b, u, b + 5.0, 1, INK);
            let s = tick_label(v, xs);
            c.text(u as i64 - text_width(&s, 2) as i64 / 2, b as i64 + 9, &s, 2, INK);
        }
        for &v in &yt {
            let (_, y) = self.px(self.x[0], v);
            c.line(l, y, r, y, 1, GRID);
            c.line(l - 5.0, y, l, y, 1, INK);
            let s = tick_label(v, ys);
            c.text(
                l as i64 - 9 - text_width(&s, 2) as i64,
                y as i64 - GLYPH_H as i64,
                &s,
                2,
                INK,
            );
        }
        c.line(l, t, r, t, 1, INK);
        c.line(l, b, r, b, 1, INK);
        c.line(l, t, l, b, 1, INK);
        c.line(r, t, r, b, 1, INK);
        let xl = text_width(xlabel, 2) as f64;
        c.text(((l + r - xl) / 2.0) as i64, b as i64 + 32, xlabel, 2, INK);
        c.text(8, t as i64 - 28, ylabel, 2, INK);
    }

    /// A polyline through data points, `width` pixels wide.
    pub fn polyline(&self, c: &mut Canvas, pts: impl IntoIterator<Item = (f64, f64)>, width: u32, col: Rgb<u8>) {
        let mut prev: Option<(f64, f64)> = None;
        for (x, y) in pts {
            let p = self.px(x, y);
            if let Some(q) = prev {
                c.line(q.0, q.1, p.0, p.1, width, col);
            }
            prev = Some(p);
        }
    }
}

/// A legend box in the top-right corner of `axes`: one line sample and name per entry.
pub fn legend(c: &mut Canvas, axes: &Axes, entries: &[(&str, Rgb<u8>)]) {
    let w = entries.iter().map(|e| text_width(e.0, 2)).max().unwrap_or(0) as i64 + 50;
    let h = entries.len() as i64 * 22 + 10;
    let (x1, y0) = (axes.area[2] as i64 - 10, axes.area[1] as i64 + 10);
    let x0 = x1 - w;
    c.fill_rect(x0, y0, x1, y0 + h, WHITE);
    for (x, y) in [(x0, y0), (x1, y0 + h)] {
        c.line(x0 as f64, y as f64, x1 as f64, y as f64, 1, INK);
        c.line(x as f64, y0 as f64, x as f64, (y0 + h) as f64, 1, INK);
    }
    for (i, (name, col)) in entries.iter().enumerate() {
        let y = y0 + 12 + i as i64 * 22;
        c.line(
            (x0 + 8) as f64,
            (y + 6) as f64,
            (x0 + 36) as f64,
            (y + 6) as f64,
            3,
            *col,
        );
        c.text(x0 + 42, y, name, 2, INK);
    }
}

/// Top view of the pipe (grey; buried stretches sand-coloured), the pool's
/// walls, and the robot's path (blue, with its start as a square), seen from
/// above: x to the right, y downward (the world's z points down). Equal
/// scales on both axes; the view covers the pipe, the path and the pool with
/// a 0.2 m margin. `title` is written above the plot. Size 1000 × 800.
pub fn top_view(world: &World, trace: &[TraceSample], title: &str, path: &Path) -> image::ImageResult<()> {
    let mut c = Canvas::new(1000, 800);
    let mut bb = [f64::MAX, f64::MAX, f64::MIN, f64::MIN];
    let mut grow = |x: f64, y: f64| {
        bb = [bb[0].min(x), bb[1].min(y), bb[2].max(x), bb[3].max(y)];
    };
    for p in &world.pipe.points {
        grow(p[0], p[1]);
    }
    for s in trace {
        grow(s.x_m, s.y_m);
    }
    if world.kind == WorldKind::Pool {
        grow(0.0, 0.0);
        grow(world.size_m[0], world.size_m[1]);
    }
    let m = 0.2;
    let (mut x0, mut y0, mut x1, mut y1) = (bb[0] - m, bb[1] - m, bb[2] + m, bb[3] + m);
    let area = [110.0, 70.0, 970.0, 720.0];
    let (aw, ah) = (area[2] - area[0], area[3] - area[1]);
    // Equal scales: widen the range that is too narrow.
    let scale = (aw / (x1 - x0)).min(ah / (y1 - y0));
    let (cx, cy) = ((x0 + x1) / 2.0, (y0 + y1) / 2.0);
    x0 = cx - aw / scale / 2.0;
    x1 = cx + aw / scale / 2.0;
    y0 = cy - ah / scale / 2.0;
    y1 = cy + ah / scale / 2.0;
    let axes = Axes {
        area,
        x: [x0, x1],
        y: [y0, y1],
        y_down: true,
    };
    axes.draw(&mut c, "x [m]", "y [m]");
    if world.kind == WorldKind::Pool {
        let (l, w) = (world.size_m[0], world.size_m[1]);
        axes.polyline(&mut c, [(0.0, 0.0), (l, 0.0), (l, w), (0.0, w), (0.0, 0.0)], 3, WALL);
    }
    let pw = ((2.0 * world.pipe_radius_m * scale).round() as u32).clamp(3, 40);
    axes.polyline(&mut c, world.pipe.points.iter().map(|p| (p[0], p[1])), pw, PIPE);
    for b in &world.buried {
        let n = ((b[1] - b[0]) / 0.01).ceil().max(1.0) as usize;
        let pts = (0..=n).map(|i| {
            let (p, _) = world.pipe.at(b[0] + (b[1] - b[0]) * i as f64 / n as f64);
            (p[0], p[1])
        });
        axes.polyline(&mut c, pts, pw, BURIED);
    }
    axes.polyline(&mut c, trace.iter().map(|s| (s.x_m, s.y_m)), 2, ROBOT);
    if let Some(s) = trace.first() {
        let (u, v) = axes.px(s.x_m, s.y_m);
        c.fill_rect(u as i64 - 5, v as i64 - 5, u as i64 + 5, v as i64 + 5, ROBOT);
    }
    let mut entries = vec![("pipe", PIPE), ("robot path", ROBOT)];
    if !world.buried.is_empty() {
        entries.insert(1, ("buried", BURIED));
    }
    if world.kind == WorldKind::Pool {
        entries.push(("pool wall", WALL));
    }
    legend(&mut c, &axes, &entries);
    c.text(110, 16, title, 2, INK);
    c.save(path)
}

/// The robot's actual heading (blue) and the ideal heading (orange: the
/// pipe's direction at the point nearest the robot) over time, degrees.
/// The y range covers both curves with a 5 % margin (at least ±5°). Size 1000 × 600.
pub fn heading(trace: &[TraceSample], title: &str, path: &Path) -> image::ImageResult<()> {
    let mut c = Canvas::new(1000, 600);
    let t1 = trace.last().map_or(1.0, |s| s.t_s.max(1e-3));
    let (mut lo, mut hi) = (f64::MAX, f64::MIN);
    for s in trace {
        lo = lo.min(s.heading_deg.min(s.ideal_heading_deg));
        hi = hi.max(s.heading_deg.max(s.ideal_heading_deg));
    }
    if lo > hi {
        (lo, hi) = (-5.0, 5.0);
    }
    let mid = (lo + hi) / 2.0;
    let half = ((hi - lo) / 2.0 * 1.05).max(5.0);
    let axes = Axes {
        area: [110.0, 70.0, 970.0, 520.0],
        x: [0.0, t1],
        y: [mid - half, mid + half],
        y_down: false,
    };
    axes.draw(&mut c, "t [s]", "heading [deg]");
    axes.polyline(&mut c, trace.iter().map(|s| (s.t_s, s.ideal_heading_deg)), 3, IDEAL);
    axes.polyline(&mut c, trace.iter().map(|s| (s.t_s, s.heading_deg)), 2, ROBOT);
    legend(&mut c, &axes, &[("actual", ROBOT), ("ideal", IDEAL)]);
    c.text(110, 16, title, 2, INK);
    c.save(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_nice() {
        let (s, t) = nice_ticks(0.0, 2.87, 8);
        assert_eq!(s, 0.5);
        assert_eq!(t, vec![0.0, 0.5, 1.0, 1.5, 2.0, 2.5]);
        let (s, t) = nice_ticks(-13.0, 47.0, 6);
        assert_eq!(s, 10.0);
        assert_eq!(t.first(), Some(&-10.0));
        assert_eq!(t.last(), Some(&40.0));
        assert_eq!(tick_label(-0.0, 0.5), "0.0");
        assert_eq!(tick_label(1.5, 0.5), "1.5");
        assert_eq!(tick_label(20.0, 10.0), "20");
    }

    #[test]
    fn axes_map_corners() {
        let a = Axes {
            area: [10.0, 20.0, 110.0, 220.0],
            x: [0.0, 1.0],
            y: [0.0, 2.0],
            y_down: false,
        };
        assert_eq!(a.px(0.0, 0.0), (10.0, 220.0));
        assert_eq!(a.px(1.0, 2.0), (110.0, 20.0));
        let d = Axes { y_down: true, ..a };
        assert_eq!(d.px(0.0, 0.0), (10.0, 20.0));
    }
}
