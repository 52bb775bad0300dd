//! The image geometry every stage and tool agrees on (`docs/CONVENTIONS.md`).
//!
//! - Pixel coordinates: x right, y down, origin at the centre of the top-left
//!   pixel; a W×H frame's centre is ((W−1)/2, (H−1)/2).
//! - `angle_deg`: the pipe axis's angle from the image vertical, in (−90, 90],
//!   positive when the far (top) end leans right; 0 is straight up the image.
//! - `offset_px`: signed horizontal distance from the centre column to the
//!   axis on the middle row y = (H−1)/2; positive to the right.
//! - `width_px`: distance between the two edges across the axis (perpendicular
//!   to it) at the middle row.

/// The centre ((W−1)/2, (H−1)/2) of a `width`×`height` image.
pub fn image_centre(width: usize, height: usize) -> (f64, f64) {
    ((width as f64 - 1.0) / 2.0, (height as f64 - 1.0) / 2.0)
}

/// Wraps any angle in degrees into the convention's range (−90, 90].
///
/// Angles 180° apart describe the same undirected axis, so the result is the
/// representative in (−90, 90]; −90 maps to 90.
pub fn normalize_angle_deg(angle: f64) -> f64 {
    let mut a = (angle + 90.0).rem_euclid(180.0) - 90.0; // [−90, 90)
    if a <= -90.0 {
        a += 180.0;
    }
    a
}

/// The signed difference `a − b` between two axis angles, modulo 180°, in [−90, 90).
///
/// 89° and −89° are 2° apart, not 178°.
pub fn angle_diff_deg(a: f64, b: f64) -> f64 {
    (a - b + 90.0).rem_euclid(180.0) - 90.0
}

/// The axis angle of the direction (dx, dy) in image coordinates, in (−90, 90].
///
/// The direction is first turned to point up the image (dy ≤ 0); the angle is
/// then measured from the upward vertical, positive toward +x (right).
/// Returns 0 for a zero vector.
pub fn angle_of_direction(dx: f64, dy: f64) -> f64 {
    if dx == 0.0 && dy == 0.0 {
        return 0.0;
    }
    normalize_angle_deg(dx.atan2(-dy).to_degrees())
}

/// Unit vector pointing up the image along an axis at `angle_deg`: (sin a, −cos a).
pub fn axis_direction(angle_deg: f64) -> (f64, f64) {
    let a = angle_deg.to_radians();
    (a.sin(), -a.cos())
}

/// A pipe axis in the convention: its angle and where it crosses the middle row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Axis {
    /// Angle from the image vertical, (−90, 90], + when the top leans right.
    pub angle_deg: f64,
    /// x of the crossing with the middle row, minus the centre column.
    pub offset_px: f64,
}

impl Axis {
    /// x of the axis on row `y` of a `width`×`height` image; `None` when the
    /// axis is horizontal (it never crosses another row).
    pub fn x_at_row(&self, y: f64, width: usize, height: usize) -> Option<f64> {
        let (cx, cy) = image_centre(width, height);
        let (dx, dy) = axis_direction(self.angle_deg);
        if dy.abs() < 1e-9 {
            return None;
        }
        // From the middle-row point, move along the axis until row y.
        Some(cx + self.offset_px + (y - cy) * dx / dy)
    }

    /// The axis through image point (x, y) with the given angle; `None` when
    /// the axis is horizontal (it has no middle-row crossing).
    pub fn through_point(x: f64, y: f64, angle_deg: f64, width: usize, height: usize) -> Option<Axis> {
        let (cx, cy) = image_centre(width, height);
        let (dx, dy) = axis_direction(angle_deg);
        if dy.abs() < 1e-9 {
            return None;
        }
        let x_mid = x + (cy - y) * dx / dy;
        Some(Axis {
            angle_deg: normalize_angle_deg(angle_deg),
            offset_px: x_mid - cx,
        })
    }

    /// The segment of this axis (or of the line parallel to it at signed
    /// perpendicular distance `shift` px, + to the right) clipped to the image
    /// rectangle [0, W−1]×[0, H−1]; `None` if it misses the image.
    pub fn clip_to_image(&self, shift: f64, width: usize, height: usize) -> Option<[f64; 4]> {
        let (cx, cy) = image_centre(width, height);
        let (dx, dy) = axis_direction(self.angle_deg);
        let (nx, ny) = (-dy, dx); // to the right of the upward direction
        let px = cx + self.offset_px + shift * nx;
        let py = cy + shift * ny;
        clip_line(px, py, dx, dy, width, height)
    }
}

/// Clips the infinite line through (px, py) with direction (dx, dy) to the
/// rectangle [0, W−1]×[0, H−1] (Liang–Barsky); returns [x1, y1, x2, y2] or
/// `None` when the line misses it.
pub fn clip_line(px: f64, py: f64, dx: f64, dy: f64, width: usize, height: usize) -> Option<[f64; 4]> {
    let (xmax, ymax) = (width as f64 - 1.0, height as f64 - 1.0);
    let mut t0 = f64::NEG_INFINITY;
    let mut t1 = f64::INFINITY;
    for (p, d, hi) in [(px, dx, xmax), (py, dy, ymax)] {
        if d.abs() < 1e-12 {
            if p < 0.0 || p > hi {
                return None;
            }
        } else {
            let (a, b) = ((0.0 - p) / d, (hi - p) / d);
            let (lo, up) = if a < b { (a, b) } else { (b, a) };
            t0 = t0.max(lo);
            t1 = t1.min(up);
        }
    }
    (t0 <= t1).then_some([px + t0 * dx, py + t0 * dy, px + t1 * dx, py + t1 * dy])
}

/// What the convention measures of a pipe from its two edge lines.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PipeMeasure {
    /// Axis angle, (−90, 90].
    pub angle_deg: f64,
    /// Axis offset on the middle row: the midpoint of the two edges' crossings.
    pub offset_px: f64,
    /// Distance between the edges across the axis at the middle row.
    pub width_px: f64,
}

/// Measures a pipe from its two edges, each given as a segment [x1, y1, x2, y2].
///
/// Rules: the axis angle is the mean of the two edge directions (each turned
/// to point up the image); the offset is the midpoint between the rows'
/// crossings of the two edges (lines extended) with the middle row, minus the
/// centre column, as the label files define it under perspective taper; the
/// width is the horizontal chord between those crossings times cos(angle).
/// `None` when an edge is degenerate or either edge is horizontal.
pub fn measure_from_edges(e1: [f64; 4], e2: [f64; 4], width: usize, height: usize) -> Option<PipeMeasure> {
    let (cx, cy) = image_centre(width, height);
    let cross = |e: [f64; 4]| -> Option<(f64, f64, f64)> {
        let (mut dx, mut dy) = (e[2] - e[0], e[3] - e[1]);
        let len = dx.hypot(dy);
        if len < 1e-9 {
            return None;
        }
        if dy > 0.0 {
            dx = -dx;
            dy = -dy;
        }
        if dy.abs() < 1e-9 * len {
            return None;
        }
        let x = e[0] + (cy - e[1]) * dx / dy;
        Some((x, dx / len, dy / len))
    };
    let (x1, ux1, uy1) = cross(e1)?;
    let (x2, ux2, uy2) = cross(e2)?;
    let angle = angle_of_direction(ux1 + ux2, uy1 + uy2);
    let chord = (x2 - x1).abs();
    Some(PipeMeasure {
        angle_deg: angle,
        offset_px: (x1 + x2) / 2.0 - cx,
        width_px: chord * angle.to_radians().cos(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-9
    }

    #[test]
    fn centre_of_640x480() {
        assert_eq!(image_centre(640, 480), (319.5, 239.5));
    }

    #[test]
    fn normalize_keeps_range_half_open() {
        assert!(close(normalize_angle_deg(90.0), 90.0));
        assert!(close(normalize_angle_deg(-90.0), 90.0));
        assert!(close(normalize_angle_deg(270.0), 90.0));
        assert!(close(normalize_angle_deg(100.0), -80.0));
        assert!(close(normalize_angle_deg(-100.0), 80.0));
        assert!(close(normalize_angle_deg(0.0), 0.0));
        assert!(close(normalize_angle_deg(179.0), -1.0));
    }

    #[test]
    fn angle_difference_is_modulo_180() {
        assert!(close(angle_diff_deg(89.0, -89.0), -2.0));
        assert!(close(angle_diff_deg(-89.0, 89.0), 2.0));
        assert!(close(angle_diff_deg(10.0, 4.0), 6.0));
    }

    #[test]
    fn direction_angle_follows_convention() {
        // Straight up the image.
        assert!(close(angle_of_direction(0.0, -1.0), 0.0));
        assert!(close(angle_of_direction(0.0, 1.0), 0.0));
        // Top leaning right: going up (dy<0) moves right (dx>0).
        assert!(close(angle_of_direction(1.0, -1.0), 45.0));
        assert!(close(angle_of_direction(-1.0, 1.0), 45.0));
        // Top leaning left.
        assert!(close(angle_of_direction(-1.0, -1.0), -45.0));
        // Horizontal is 90, never −90.
        assert!(close(angle_of_direction(1.0, 0.0), 90.0));
        assert!(close(angle_of_direction(-1.0, 0.0), 90.0));
    }

    #[test]
    fn axis_row_crossings() {
        let a = Axis {
            angle_deg: 45.0,
            offset_px: 10.0,
        };
        // On the middle row: centre + offset.
        assert!(close(a.x_at_row(239.5, 640, 480).unwrap(), 329.5));
        // 100 rows higher (smaller y), a 45° axis is 100 px further right.
        assert!(close(a.x_at_row(139.5, 640, 480).unwrap(), 429.5));
        assert!(Axis {
            angle_deg: 90.0,
            offset_px: 0.0
        }
        .x_at_row(0.0, 640, 480)
        .is_none());
        let b = Axis::through_point(429.5, 139.5, 45.0, 640, 480).unwrap();
        assert!(close(b.offset_px, 10.0));
    }

    #[test]
    fn clipping_a_vertical_axis_spans_all_rows() {
        let a = Axis {
            angle_deg: 0.0,
            offset_px: -19.5,
        };
        let s = a.clip_to_image(0.0, 640, 480).unwrap();
        assert!(close(s[0], 300.0) && close(s[2], 300.0));
        assert!(close(s[1].min(s[3]), 0.0) && close(s[1].max(s[3]), 479.0));
        // Shifted right by 20 px.
        let r = a.clip_to_image(20.0, 640, 480).unwrap();
        assert!(close(r[0], 320.0));
        // Far outside: misses.
        assert!(a.clip_to_image(1000.0, 640, 480).is_none());
    }

    #[test]
    fn measure_from_parallel_vertical_edges() {
        let m = measure_from_edges([300.0, 0.0, 300.0, 479.0], [340.0, 479.0, 340.0, 0.0], 640, 480).unwrap();
        assert!(close(m.angle_deg, 0.0));
        assert!(close(m.offset_px, 0.5));
        assert!(close(m.width_px, 40.0));
    }

    #[test]
    fn measure_from_tilted_edges_uses_perpendicular_width() {
        // Two 45° edges whose middle-row crossings are 40 px apart.
        let (cx, cy) = image_centre(640, 480);
        let e = |x0: f64| [x0 - 100.0, cy + 100.0, x0 + 100.0, cy - 100.0];
        let m = measure_from_edges(e(cx - 20.0), e(cx + 20.0), 640, 480).unwrap();
        assert!(close(m.angle_deg, 45.0));
        assert!(close(m.offset_px, 0.0));
        assert!((m.width_px - 40.0 * std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-9);
    }

    #[test]
    fn horizontal_edges_have_no_measure() {
        assert!(measure_from_edges([0.0, 10.0, 100.0, 10.0], [0.0, 50.0, 100.0, 50.0], 640, 480).is_none());
    }
}
