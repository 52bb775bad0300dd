//! Control errors: where the pipe lies on the floor relative to the robot.

use pipetrack_common::{CameraModel, TrackState};

/// The pipe relative to the robot, on the floor, robot frame (x forward, y right).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ControlErrors {
    /// Angle from the robot's heading to the pipe's direction (turned to point
    /// forward), radians, in (−π/2, π/2]; + when the pipe runs off to the right.
    pub heading_rad: f64,
    /// Signed perpendicular distance from the robot's centre to the pipe axis,
    /// metres; + when the pipe lies to the right.
    pub cross_track_m: f64,
    /// Bearing of the look-ahead point (the point `lookahead_m` along the pipe
    /// from the point nearest the robot), radians:
    /// heading + atan2(cross_track, lookahead).
    pub lookahead_bearing_rad: f64,
}

/// The control errors of a track state's estimate, through `camera`.
///
/// Rules: the estimate's image axis (`angle_deg`, `offset_px`) is mapped to a
/// floor line with [`CameraModel::image_axis_to_floor`]; heading error is the
/// line's direction, cross-track error its signed distance from the robot's
/// centre, and the look-ahead bearing heading + atan2(cross_track, `lookahead_m`).
/// The status is not looked at: callers decide whether the estimate is
/// usable. `None` when the axis does not map onto the floor (above the
/// horizon) or the estimate is not finite.
pub fn control_errors(track: &TrackState, camera: &CameraModel, lookahead_m: f64) -> Option<ControlErrors> {
    let (a, o) = (track.angle_deg as f64, track.offset_px as f64);
    if !(a.is_finite() && o.is_finite()) {
        return None;
    }
    let line = camera.image_axis_to_floor(a, o)?;
    Some(ControlErrors {
        heading_rad: line.heading_rad,
        cross_track_m: line.lateral_m,
        lookahead_bearing_rad: line.heading_rad + line.lateral_m.atan2(lookahead_m),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use pipetrack_common::FloorPoint;

    fn state(angle: f64, offset: f64) -> TrackState {
        TrackState {
            angle_deg: angle as f32,
            offset_px: offset as f32,
            ..TrackState::default()
        }
    }

    #[test]
    fn centred_pipe_has_no_error() {
        let e = control_errors(&state(0.0, 0.0), &CameraModel::default(), 0.6).unwrap();
        assert!(e.heading_rad.abs() < 1e-9 && e.cross_track_m.abs() < 1e-9 && e.lookahead_bearing_rad.abs() < 1e-9);
    }

    #[test]
    fn parallel_pipe_to_the_right_is_pure_cross_track() {
        let cam = CameraModel::default();
        // Floor line y = 0.1 m, straight ahead, seen through the camera.
        let (a, o) = cam.floor_line_to_image(FloorPoint { x: 0.7, y: 0.1 }, 0.0).unwrap();
        let e = control_errors(&state(a, o), &cam, 0.6).unwrap();
        // f32 storage of the image measurements limits the precision.
        assert!(e.heading_rad.abs() < 1e-5, "{}", e.heading_rad);
        assert!((e.cross_track_m - 0.1).abs() < 1e-5, "{}", e.cross_track_m);
        assert!((e.lookahead_bearing_rad - (0.1f64 / 0.6).atan()).abs() < 1e-5);
    }

    #[test]
    fn turning_pipe_through_our_centre_is_pure_heading() {
        let cam = CameraModel::default();
        let h = 0.3;
        let (a, o) = cam.floor_line_to_image(FloorPoint { x: 0.0, y: 0.0 }, h).unwrap();
        assert!(a > 0.0);
        let e = control_errors(&state(a, o), &cam, 0.6).unwrap();
        assert!((e.heading_rad - h).abs() < 1e-5 && e.cross_track_m.abs() < 1e-5);
    }

    #[test]
    fn unusable_estimates() {
        let cam = CameraModel::default();
        assert!(control_errors(&state(f64::NAN, 0.0), &cam, 0.6).is_none());
    }
}
