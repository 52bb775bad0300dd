//! The controller steering a kinematic robot onto a straight pipe, seen
//! through the camera model: checks the signs and the convergence end to end.

use pipetrack_common::{CameraModel, FloorPoint, MotionMode, TrackState, TrackStatus};
use pipetrack_motion::{Controller, MotionConfig};

/// Robot pose in the world: x north, y east, heading from north toward east.
#[derive(Clone, Copy)]
struct Pose {
    x: f64,
    y: f64,
    psi: f64,
}

/// The pipe is the world line y = 0, running north.
fn observe(cam: &CameraModel, p: Pose) -> Option<(f64, f64)> {
    // A point on the pipe ahead of the robot, in the robot frame.
    let (s, c) = p.psi.sin_cos();
    let wx = p.x + 0.7 * c; // any point; the projection uses the whole line
    let (dx, dy) = (wx - p.x, 0.0 - p.y);
    let fp = FloorPoint {
        x: c * dx + s * dy,
        y: -s * dx + c * dy,
    };
    // Pipe direction in the robot frame: world north minus robot heading.
    cam.floor_line_to_image(fp, -p.psi)
}

#[test]
fn converges_onto_the_pipe_from_an_offset_and_an_angle() {
    let cam = CameraModel::default();
    let mut ctl = Controller::new(MotionConfig::default(), cam).unwrap();
    // Start 0.15 m to the left of the pipe (y = −0.15), heading 15° to the left.
    let mut pose = Pose {
        x: 0.0,
        y: -0.15,
        psi: -15f64.to_radians(),
    };
    let dt = 1.0 / 30.0;
    for k in 0..900u64 {
        let (a, o) = observe(&cam, pose).expect("pipe out of view");
        let st = TrackState {
            seq: k,
            timestamp_ns: k * 33_333_333,
            status: TrackStatus::Tracking,
            measured: true,
            angle_deg: a as f32,
            offset_px: o as f32,
            width_px: 85.0,
            ..TrackState::default()
        };
        let cmd = ctl.step(&st);
        assert_eq!(cmd.mode, MotionMode::Follow);
        if k == 1 {
            // The pipe is to our right and turns right relative to us.
            assert!(cmd.cross_track_m > 0.0 && cmd.heading_error_rad > 0.0);
        }
        // Kinematics: the demand is achieved.
        let (u, v, r) = (
            cmd.demand.surge_mps as f64,
            cmd.demand.sway_mps as f64,
            cmd.demand.yaw_rate_rps as f64,
        );
        let (s, c) = pose.psi.sin_cos();
        pose.x += (u * c - v * s) * dt;
        pose.y += (u * s + v * c) * dt;
        pose.psi += r * dt;
    }
    assert!(pose.y.abs() < 0.01, "cross-track {}", pose.y);
    assert!(pose.psi.abs() < 1f64.to_radians(), "heading {}", pose.psi.to_degrees());
    assert!(pose.x > 5.0, "made way: {}", pose.x);
}
