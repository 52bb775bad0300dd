//! Pictures for people: a frame with the detected pipe drawn on it.

use pipetrack_common::{geometry, Detection, FrameBuf, PixelFormat, TrackState};

/// An RGB colour.
pub type Rgb = [u8; 3];

/// Edge colour (green).
pub const EDGE: Rgb = [40, 255, 60];
/// Pipe axis colour (magenta).
pub const AXIS: Rgb = [255, 40, 220];
/// Image centre line colour (yellow).
pub const CENTRE: Rgb = [255, 230, 0];
/// Filtered (tracker) axis colour (cyan).
pub const TRACK: Rgb = [0, 220, 255];

/// An RGB copy of `frame` with the detection drawn: the image's centre column
/// and middle row (thin, yellow), the two pipe edges (green), the pipe axis
/// (magenta) and a dot where the axis crosses the middle row.
pub fn draw_detection(frame: &FrameBuf, det: &Detection) -> image::RgbImage {
    let mut img = to_rgb(frame);
    let (w, h) = (img.width() as usize, img.height() as usize);
    let (cx, cy) = geometry::image_centre(w, h);
    draw_line(&mut img, [cx, 0.0, cx, h as f64 - 1.0], CENTRE, 1);
    draw_line(&mut img, [0.0, cy, w as f64 - 1.0, cy], CENTRE, 1);
    if det.found {
        let thick = (w.max(h) / 320).max(1) as i32 + 1;
        for e in &det.edges {
            draw_line(&mut img, e.to_array(), EDGE, thick);
        }
        let axis = geometry::Axis {
            angle_deg: det.angle_deg as f64,
            offset_px: det.offset_px as f64,
        };
        if det.offset_px.is_finite() {
            if let Some(seg) = axis.clip_to_image(0.0, w, h) {
                draw_line(&mut img, seg, AXIS, thick);
            }
            let x = cx + det.offset_px as f64;
            draw_disc(&mut img, x, cy, 2.0 + thick as f64, AXIS);
        }
    }
    img
}

/// Draws the tracker's filtered axis over `img` (normally the output of
/// [`draw_detection`]): a cyan line along the estimated axis, clipped to the
/// image, and a cyan ring (outer radius 5 + thickness, `thickness` wide, so
/// the detection's dot stays visible inside) where it crosses the middle row.
/// The line is solid when the status is `Tracking` and dashed (12 px on, 8 px
/// off, along the clipped segment from its bottom end) when `Coasting`; nothing is drawn for
/// `Lost` or `Acquiring` (no trusted estimate) or a non-finite estimate.
/// Thickness follows [`draw_detection`]'s: `max(w, h) / 320` (at least 1) + 1.
pub fn draw_track(img: &mut image::RgbImage, state: &TrackState) {
    let (a, o) = (state.angle_deg as f64, state.offset_px as f64);
    if !state.status.has_estimate() || !a.is_finite() || !o.is_finite() {
        return;
    }
    let (w, h) = (img.width() as usize, img.height() as usize);
    let thick = (w.max(h) / 320).max(1) as i32 + 1;
    let axis = geometry::Axis {
        angle_deg: a,
        offset_px: o,
    };
    if let Some(seg) = axis.clip_to_image(0.0, w, h) {
        if state.status == pipetrack_common::TrackStatus::Coasting {
            let [x1, y1, x2, y2] = seg;
            let len = (x2 - x1).hypot(y2 - y1);
            let (on, period) = (12.0, 20.0);
            let mut s = 0.0;
            while s < len {
                let e = (s + on).min(len);
                let p = |t: f64| (x1 + (x2 - x1) * t / len, y1 + (y2 - y1) * t / len);
                let ((ax, ay), (bx, by)) = (p(s), p(e));
                draw_line(img, [ax, ay, bx, by], TRACK, thick);
                s += period;
            }
        } else {
            draw_line(img, seg, TRACK, thick);
        }
    }
    let (cx, cy) = geometry::image_centre(w, h);
    let (r_out, r_in) = (5.0 + thick as f64, 5.0);
    let (x0, y0) = ((cx + o).round() as i32, cy.round() as i32);
    let ri = r_out.ceil() as i32;
    for dy in -ri..=ri {
        for dx in -ri..=ri {
            let d2 = (dx * dx + dy * dy) as f64;
            if d2 <= r_out * r_out && d2 > r_in * r_in {
                put(img, x0 + dx, y0 + dy, TRACK);
            }
        }
    }
}

/// The frame as an RGB image.
pub fn to_rgb(frame: &FrameBuf) -> image::RgbImage {
    let (w, h) = (frame.meta.width, frame.meta.height);
    let data: Vec<u8> = match frame.meta.format {
        PixelFormat::Rgb8 => frame.data.clone(),
        PixelFormat::Bgr8 => frame.data.chunks_exact(3).flat_map(|p| [p[2], p[1], p[0]]).collect(),
        PixelFormat::Gray8 => frame.data.iter().flat_map(|&v| [v, v, v]).collect(),
    };
    image::RgbImage::from_raw(w, h, data).expect("frame size matches its data")
}

/// Draws a segment [x1, y1, x2, y2] `thick` pixels wide (square brush),
/// clipped to the image.
pub fn draw_line(img: &mut image::RgbImage, seg: [f64; 4], colour: Rgb, thick: i32) {
    let [x1, y1, x2, y2] = seg;
    let steps = (x2 - x1).abs().max((y2 - y1).abs()).ceil().max(1.0) as usize;
    let r = thick / 2;
    for i in 0..=steps {
        let t = i as f64 / steps as f64;
        let (x, y) = ((x1 + t * (x2 - x1)).round() as i32, (y1 + t * (y2 - y1)).round() as i32);
        for dy in -r..=(thick - 1 - r) {
            for dx in -r..=(thick - 1 - r) {
                put(img, x + dx, y + dy, colour);
            }
        }
    }
}

/// Draws a filled disc.
pub fn draw_disc(img: &mut image::RgbImage, x: f64, y: f64, radius: f64, colour: Rgb) {
    let r = radius.ceil() as i32;
    for dy in -r..=r {
        for dx in -r..=r {
            if ((dx * dx + dy * dy) as f64) <= radius * radius {
                put(img, x.round() as i32 + dx, y.round() as i32 + dy, colour);
            }
        }
    }
}

fn put(img: &mut image::RgbImage, x: i32, y: i32, colour: Rgb) {
    if x >= 0 && y >= 0 && (x as u32) < img.width() && (y as u32) < img.height() {
        img.put_pixel(x as u32, y as u32, image::Rgb(colour));
    }
}
