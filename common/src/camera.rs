//! The robot's camera as a pinhole looking forward-down at a flat floor.
//!
//! The tracker works in image pixels (`docs/CONVENTIONS.md`); the controller
//! needs metres and radians on the floor. [`CameraModel`] maps between the two
//! and is shared with the simulator, so both agree on what a pixel means.
//!
//! # Frames
//! - **Image**: x right, y down, origin at the top-left pixel's centre; the
//!   principal point is the image centre ((W−1)/2, (H−1)/2); pixels are square.
//! - **Robot** (body, "FRD"): origin at the sphere's centre, x forward, y to the
//!   right (starboard), z down. Floor points are given as (x, y) in this frame
//!   on the plane `height_m` below the camera. Angles on the floor are measured
//!   from +x toward +y, so a positive angle is to the right, as in the image.
//! - **Camera**: optical centre at (`x_forward_m`, 0, 0) in the robot frame,
//!   optical axis pitched down from the horizontal by `pitch_deg`, no roll or yaw.

use serde::{Deserialize, Serialize};

/// Pinhole camera on the robot, looking forward-down at a flat floor.
///
/// Loaded from the `[camera]` section of the configuration; every field has a
/// default (see [`CameraModel::default`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraModel {
    /// Image width in pixels. Default 640.
    pub width: u32,
    /// Image height in pixels. Default 480.
    pub height: u32,
    /// Horizontal field of view, degrees, across the full image width. Default 60.
    pub hfov_deg: f64,
    /// Downward pitch of the optical axis below the horizontal, degrees. Default 45.
    pub pitch_deg: f64,
    /// Height of the optical centre above the floor, metres. Default 0.45.
    pub height_m: f64,
    /// Forward distance of the optical centre from the robot's centre, metres
    /// (the camera sits at the front of the 350 mm sphere). Default 0.175.
    pub x_forward_m: f64,
}

impl Default for CameraModel {
    fn default() -> Self {
        CameraModel {
            width: 640,
            height: 480,
            hfov_deg: 60.0,
            pitch_deg: 45.0,
            height_m: 0.45,
            x_forward_m: 0.175,
        }
    }
}

/// A point on the floor in the robot frame, metres (x forward, y right).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FloorPoint {
    /// Forward distance from the robot's centre.
    pub x: f64,
    /// Lateral distance, + to the right.
    pub y: f64,
}

/// An undirected straight line on the floor (the pipe axis), robot frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FloorLine {
    /// The point of the line closest to the robot's centre.
    pub foot: FloorPoint,
    /// Direction of the line, radians from +x toward +y, in (−π/2, π/2]: the
    /// line's direction turned to point forward (a line exactly across the
    /// robot's path is +π/2).
    pub heading_rad: f64,
    /// Signed perpendicular distance from the robot's centre to the line,
    /// metres: + when the line lies to the right of the centre, looking along
    /// `heading_rad`.
    pub lateral_m: f64,
}

impl CameraModel {
    /// Focal length in pixels: (W/2) / tan(hfov/2).
    pub fn focal_px(&self) -> f64 {
        (self.width as f64 / 2.0) / (self.hfov_deg.to_radians() / 2.0).tan()
    }

    /// Checks the model can map anything: positive image size, 0 < hfov < 180,
    /// 0 < pitch ≤ 90 (the camera must look down), positive height.
    /// Returns the first failing field's name and why.
    pub fn validate(&self) -> Result<(), crate::config::InvalidConfig> {
        use crate::config::InvalidConfig;
        if self.width == 0 || self.height == 0 {
            return Err(InvalidConfig::new("camera.width/height", "must be positive"));
        }
        if !(self.hfov_deg > 0.0 && self.hfov_deg < 180.0) {
            return Err(InvalidConfig::new("camera.hfov_deg", "must be in (0, 180)"));
        }
        if !(self.pitch_deg > 0.0 && self.pitch_deg <= 90.0) {
            return Err(InvalidConfig::new("camera.pitch_deg", "must be in (0, 90]"));
        }
        if !(self.height_m > 0.0 && self.height_m.is_finite()) {
            return Err(InvalidConfig::new("camera.height_m", "must be positive"));
        }
        if !self.x_forward_m.is_finite() {
            return Err(InvalidConfig::new("camera.x_forward_m", "must be finite"));
        }
        Ok(())
    }

    /// The floor point seen at image pixel (`u`, `v`).
    ///
    /// The pixel's ray leaves the optical centre; the result is where it meets
    /// the floor plane. `None` when the ray does not go down enough to meet the
    /// floor (at or above the horizon: the ray's downward component is below
    /// 1e-9 of its length scale). Pixels outside the image are mapped as well.
    pub fn image_to_floor(&self, u: f64, v: f64) -> Option<FloorPoint> {
        let f = self.focal_px();
        let (cx, cy) = crate::geometry::image_centre(self.width as usize, self.height as usize);
        let xc = (u - cx) / f; // right
        let yc = (v - cy) / f; // down, in the image
        let (s, c) = self.pitch_deg.to_radians().sin_cos();
        // Camera axes in the robot frame: optical (c, 0, s), right (0, 1, 0),
        // image-down (−s, 0, c).
        let rx = c - yc * s;
        let ry = xc;
        let rz = s + yc * c;
        if rz <= 1e-9 {
            return None;
        }
        let t = self.height_m / rz;
        Some(FloorPoint {
            x: self.x_forward_m + t * rx,
            y: t * ry,
        })
    }

    /// The image pixel (u, v) where floor point `p` appears.
    ///
    /// `None` when the point is not in front of the camera (its depth along
    /// the optical axis is below 1e-9 m). The pixel may lie outside the image;
    /// see [`CameraModel::in_image`].
    pub fn floor_to_image(&self, p: FloorPoint) -> Option<(f64, f64)> {
        let f = self.focal_px();
        let (cx, cy) = crate::geometry::image_centre(self.width as usize, self.height as usize);
        let (s, c) = self.pitch_deg.to_radians().sin_cos();
        let (px, py, pz) = (p.x - self.x_forward_m, p.y, self.height_m);
        let zc = px * c + pz * s;
        if zc <= 1e-9 {
            return None;
        }
        let xc = py;
        let yc = -px * s + pz * c;
        Some((cx + f * xc / zc, cy + f * yc / zc))
    }

    /// Whether pixel (u, v) lies in [0, W−1]×[0, H−1].
    pub fn in_image(&self, u: f64, v: f64) -> bool {
        u >= 0.0 && v >= 0.0 && u <= self.width as f64 - 1.0 && v <= self.height as f64 - 1.0
    }

    /// The floor line of an image axis given in the convention's terms
    /// (`angle_deg` from the image vertical, `offset_px` on the middle row).
    ///
    /// Rules: a flat floor maps image lines to floor lines, so two image points
    /// on the axis fix it: the middle-row crossing (cx + offset, cy) and the
    /// point 50 px further up the axis; if that one is above the horizon, the
    /// point 50 px down the axis is used instead. `None` when neither pair
    /// reaches the floor or the two floor points coincide.
    pub fn image_axis_to_floor(&self, angle_deg: f64, offset_px: f64) -> Option<FloorLine> {
        let (cx, cy) = crate::geometry::image_centre(self.width as usize, self.height as usize);
        let (dx, dy) = crate::geometry::axis_direction(angle_deg);
        let (u0, v0) = (cx + offset_px, cy);
        let p0 = self.image_to_floor(u0, v0)?;
        const STEP: f64 = 50.0;
        let p1 = self
            .image_to_floor(u0 + STEP * dx, v0 + STEP * dy)
            .or_else(|| self.image_to_floor(u0 - STEP * dx, v0 - STEP * dy))?;
        floor_line_through(p0, p1)
    }

    /// The image axis (angle_deg, offset_px) of a floor line through `p` with
    /// direction `heading_rad` — the inverse of [`CameraModel::image_axis_to_floor`].
    ///
    /// Rules: two floor points on the line, `p` and `p` + 0.1 m along the
    /// heading (or −0.1 m if that one is behind the camera), are projected; the
    /// image line through them gives the angle and the middle-row crossing.
    /// `None` when a point is behind the camera, the points coincide in the
    /// image, or the image line is horizontal.
    pub fn floor_line_to_image(&self, p: FloorPoint, heading_rad: f64) -> Option<(f64, f64)> {
        let (s, c) = heading_rad.sin_cos();
        let a = self.floor_to_image(p)?;
        let b = self
            .floor_to_image(FloorPoint {
                x: p.x + 0.1 * c,
                y: p.y + 0.1 * s,
            })
            .or_else(|| {
                self.floor_to_image(FloorPoint {
                    x: p.x - 0.1 * c,
                    y: p.y - 0.1 * s,
                })
            })?;
        let (dx, dy) = (b.0 - a.0, b.1 - a.1);
        if dx.hypot(dy) < 1e-12 {
            return None;
        }
        let angle = crate::geometry::angle_of_direction(dx, dy);
        let axis = crate::geometry::Axis::through_point(a.0, a.1, angle, self.width as usize, self.height as usize)?;
        Some((axis.angle_deg, axis.offset_px))
    }
}

/// The floor line through two points; `None` if they are closer than 1e-12 m.
fn floor_line_through(p0: FloorPoint, p1: FloorPoint) -> Option<FloorLine> {
    let (mut dx, mut dy) = (p1.x - p0.x, p1.y - p0.y);
    let len = dx.hypot(dy);
    if len < 1e-12 {
        return None;
    }
    dx /= len;
    dy /= len;
    // Point the direction forward; a line straight across points to +y.
    if dx < 0.0 || (dx == 0.0 && dy < 0.0) {
        dx = -dx;
        dy = -dy;
    }
    let heading = dy.atan2(dx);
    // Normal to the right of the direction: (−dy, dx).
    let lateral = -dy * p0.x + dx * p0.y;
    Some(FloorLine {
        foot: FloorPoint {
            x: -dy * lateral,
            y: dx * lateral,
        },
        heading_rad: heading,
        lateral_m: lateral,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn optical_axis_hits_floor_at_height_over_tan_pitch() {
        let cam = CameraModel::default();
        let p = cam.image_to_floor(319.5, 239.5).unwrap();
        // 45° down from 0.45 m: 0.45 m ahead of the camera.
        assert!((p.x - (0.175 + 0.45)).abs() < 1e-12);
        assert!(p.y.abs() < 1e-12);
        // Right of centre in the image is right (+y) on the floor.
        assert!(cam.image_to_floor(400.0, 239.5).unwrap().y > 0.0);
        // Higher in the image is further away.
        assert!(cam.image_to_floor(319.5, 100.0).unwrap().x > p.x);
    }

    #[test]
    fn image_floor_round_trip() {
        let cam = CameraModel::default();
        for v in (0..480).step_by(37) {
            for u in (0..640).step_by(41) {
                let (u, v) = (u as f64, v as f64);
                let p = cam.image_to_floor(u, v).unwrap();
                let (u2, v2) = cam.floor_to_image(p).unwrap();
                assert!((u - u2).abs() < 1e-9 && (v - v2).abs() < 1e-9, "{u},{v} -> {u2},{v2}");
            }
        }
    }

    #[test]
    fn rays_above_the_horizon_miss_the_floor() {
        let cam = CameraModel {
            pitch_deg: 10.0,
            ..CameraModel::default()
        };
        // Vertical half-FOV ≈ 23.4° > 10°: the top rows look above the horizon.
        assert!(cam.image_to_floor(319.5, 0.0).is_none());
        assert!(cam.image_to_floor(319.5, 479.0).is_some());
        // A point behind the camera has no pixel.
        assert!(cam.floor_to_image(FloorPoint { x: -1.0, y: 0.0 }).is_none());
    }

    #[test]
    fn image_axis_maps_to_floor_and_back() {
        let cam = CameraModel::default();
        // A vertical axis through the centre is the robot's own centreline.
        let l = cam.image_axis_to_floor(0.0, 0.0).unwrap();
        assert!(l.heading_rad.abs() < 1e-12 && l.lateral_m.abs() < 1e-12);
        // A vertical image axis right of centre lies to our right and, under
        // perspective, diverges further right with distance.
        let l = cam.image_axis_to_floor(0.0, 50.0).unwrap();
        assert!(l.heading_rad > 0.0 && l.lateral_m > 0.0);
        // A floor line straight ahead 0.1 m to the right leans left in the image.
        let (a, o) = cam.floor_line_to_image(FloorPoint { x: 0.6, y: 0.1 }, 0.0).unwrap();
        assert!(a < 0.0 && o > 0.0, "{a} {o}");
        // Top leaning right through the centre: heading right; the line
        // crosses our path ahead, so the centre lies to its right (lateral < 0).
        let l = cam.image_axis_to_floor(10.0, 0.0).unwrap();
        assert!(l.heading_rad > 0.0 && l.lateral_m < 0.0);
        for &(a, o) in &[(0.0, 0.0), (12.0, -80.0), (-35.0, 140.0), (60.0, 10.0), (-80.0, -20.0)] {
            let l = cam.image_axis_to_floor(a, o).unwrap();
            let (a2, o2) = cam.floor_line_to_image(l.foot, l.heading_rad).unwrap();
            assert!(crate::geometry::angle_diff_deg(a, a2).abs() < 1e-7, "{a} vs {a2}");
            assert!((o - o2).abs() < 1e-7, "{o} vs {o2}");
        }
    }

    #[test]
    fn lateral_distance_is_perpendicular() {
        // A floor line y = 0.1 straight ahead: lateral 0.1, heading 0.
        let l = floor_line_through(FloorPoint { x: 1.0, y: 0.1 }, FloorPoint { x: 0.5, y: 0.1 }).unwrap();
        assert!((l.lateral_m - 0.1).abs() < 1e-12 && l.heading_rad.abs() < 1e-12);
        // The line x + y = 1 at 45°... its direction (1, −1)/√2 points forward-left.
        let l = floor_line_through(FloorPoint { x: 1.0, y: 0.0 }, FloorPoint { x: 0.0, y: 1.0 }).unwrap();
        assert!((l.heading_rad + std::f64::consts::FRAC_PI_4).abs() < 1e-12);
        // Distance from the origin is 1/√2; the line lies to the right of the
        // forward-left direction.
        assert!((l.lateral_m - std::f64::consts::FRAC_1_SQRT_2).abs() < 1e-12);
        assert!((l.foot.x - 0.5).abs() < 1e-12 && (l.foot.y - 0.5).abs() < 1e-12);
    }

    #[test]
    fn validation_names_the_field() {
        let bad = CameraModel {
            pitch_deg: -5.0,
            ..CameraModel::default()
        };
        assert_eq!(bad.validate().unwrap_err().field, "camera.pitch_deg");
        assert!(CameraModel::default().validate().is_ok());
    }
}
