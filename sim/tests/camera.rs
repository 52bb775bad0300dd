//! The camera's truth follows the image convention, and the rendered frames
//! agree with it (the detector finds the pipe where the truth says).

use pipetrack_sim::camera::image_truth;
use pipetrack_sim::{RobotState, Scenario, SimCamera, World};
use pipetrack_vision::{PipeDetector, VisionParams};

fn pose(x: f64, y: f64, heading_deg: f64) -> RobotState {
    RobotState {
        x,
        y,
        heading_rad: heading_deg.to_radians(),
        ..RobotState::default()
    }
}

#[test]
fn pipe_straight_ahead_is_vertical_and_centred() {
    let sc = Scenario::builtin_default();
    let world = World::from_scenario(&sc);
    let cam = sc.camera_model();
    // The default pipe runs along y = 1.0 from x = 0.3 to 2.6.
    let t = image_truth(&cam, &world, &pose(1.0, 1.0, 0.0));
    assert!(t.visible && t.crosses_middle_row);
    assert!(t.angle_deg.abs() < 1e-9 && t.offset_px.abs() < 1e-9, "{t:?}");
    // 50 mm seen from 0.45 − 0.025 m above its axis, 0.45 m ahead of the camera.
    assert!(t.width_px > 35.0 && t.width_px < 60.0, "{}", t.width_px);
    // The crossing lies ahead of the robot: x_forward + (h − a)/tan(pitch).
    let ahead = 0.175 + (0.45 - 0.025) / 45f64.to_radians().tan();
    assert!((t.s_m - (1.0 + ahead - 0.3)).abs() < 1e-9, "{}", t.s_m);
}

#[test]
fn turning_the_robot_right_leans_the_pipe_left() {
    let sc = Scenario::builtin_default();
    let world = World::from_scenario(&sc);
    let cam = sc.camera_model();
    // Heading +10° turns the robot toward +y (to its right): the pipe now
    // runs off to the robot's left, so its far end leans left (angle < 0).
    let r = image_truth(&cam, &world, &pose(1.0, 1.0, 10.0));
    let l = image_truth(&cam, &world, &pose(1.0, 1.0, -10.0));
    assert!(r.visible && l.visible);
    assert!(r.angle_deg < -2.0 && r.angle_deg > -30.0, "{r:?}");
    // The same as projecting the floor line by hand: through the robot's
    // centre, heading −10° relative to it, on the axis plane (h − a).
    let axis_cam = pipetrack_common::CameraModel {
        height_m: cam.height_m - 0.025,
        ..cam
    };
    let (a, o) = axis_cam
        .floor_line_to_image(pipetrack_common::FloorPoint { x: 0.0, y: 0.0 }, -10f64.to_radians())
        .unwrap();
    assert!(
        (a - r.angle_deg).abs() < 1e-9 && (o - r.offset_px).abs() < 1e-9,
        "{a} {o} vs {r:?}"
    );
    assert!(
        (r.angle_deg + l.angle_deg).abs() < 1e-9,
        "mirror: {} {}",
        r.angle_deg,
        l.angle_deg
    );
    // The pipe passes under the robot's centre, so at the middle row (ahead)
    // it lies left of the centre column.
    assert!(r.offset_px < 0.0 && l.offset_px > 0.0);
    // A pipe parallel to the robot 10 cm to its right: offset > 0, and under
    // perspective it leans toward the vanishing point (angle < 0).
    let p = image_truth(&cam, &world, &pose(1.0, 0.9, 0.0));
    assert!(p.offset_px > 20.0 && p.angle_deg < 0.0, "{p:?}");
}

#[test]
fn pipe_end_and_burial_hide_the_middle_row() {
    let sc = Scenario::builtin_default();
    let mut world = World::from_scenario(&sc);
    let cam = sc.camera_model();
    // The middle row looks 0.6 m ahead: from x = 2.3 it is beyond the end at 2.6.
    let t = image_truth(&cam, &world, &pose(2.3, 1.0, 0.0));
    assert!(!t.crosses_middle_row && !t.visible);
    // Bury the stretch the middle row crosses.
    let t = image_truth(&cam, &world, &pose(1.0, 1.0, 0.0));
    world.buried = vec![[t.s_m - 0.3, t.s_m + 0.3]];
    let b = image_truth(&cam, &world, &pose(1.0, 1.0, 0.0));
    assert!(b.crosses_middle_row && !b.visible);
}

/// The mask's band on row `y`: (centre, width) of the longest run of 1s.
fn band(mask: &[u8], y: usize) -> Option<(f64, f64)> {
    let row = &mask[y * 640..(y + 1) * 640];
    let (mut best, mut start) = (None::<(usize, usize)>, None);
    for x in 0..=640 {
        let on = row.get(x) == Some(&1);
        match (on, start) {
            (true, None) => start = Some(x),
            (false, Some(s)) => {
                if best.is_none_or(|b| x - s > b.1 - b.0) {
                    best = Some((s, x));
                }
                start = None;
            }
            _ => {}
        }
    }
    best.map(|(a, b)| ((a + b - 1) as f64 / 2.0, (b - a) as f64))
}

#[test]
fn rendered_pipe_lies_where_the_truth_says() {
    let sc = Scenario::builtin_default();
    let world = World::from_scenario(&sc);
    let mut cam = SimCamera::new(&world, sc.camera_model()).unwrap();
    let mut det = PipeDetector::new(&VisionParams::default());
    let poses = [
        pose(0.9, 1.0, 0.0),
        pose(1.0, 0.95, 8.0),
        pose(1.2, 1.06, -12.0),
        pose(1.4, 0.9, 3.0),
    ];
    for (k, p) in poses.iter().enumerate() {
        let frame = cam.render(&world, p, k as f64 / 30.0, k as u64);
        assert_eq!(
            (frame.meta.width, frame.meta.height, frame.meta.seq),
            (640, 480, k as u64)
        );
        let d = det.detect(&frame.view(), None);
        let t = *cam.truth();
        assert!(t.visible && t.pipe_pixels > 5000, "{t:?}");
        assert_eq!(
            t.pipe_pixels as usize,
            cam.pipe_mask().iter().map(|&m| m as usize).sum::<usize>()
        );
        // The rendered band's centre on the two middle rows is the true offset.
        let (c0, w0) = band(cam.pipe_mask(), 239).unwrap();
        let (c1, _) = band(cam.pipe_mask(), 240).unwrap();
        let centre = 0.5 * (c0 + c1) - 319.5;
        assert!(
            (centre - t.offset_px).abs() < 1.5,
            "pose {p:?}: band {centre} vs truth {}",
            t.offset_px
        );
        // Its width along the row is the true width across the axis / cos(angle).
        let along = t.width_px / t.angle_deg.to_radians().cos();
        assert!((w0 - along).abs() < 0.1 * along + 2.0, "{w0} vs {along}");
        // The band's centres 100 rows up and down give the true angle.
        let (up, _) = band(cam.pipe_mask(), 139).unwrap();
        let (down, _) = band(cam.pipe_mask(), 339).unwrap();
        let angle = (up - down).atan2(200.0).to_degrees();
        assert!(
            (angle - t.angle_deg).abs() < 1.0,
            "pose {p:?}: band angle {angle} vs truth {}",
            t.angle_deg
        );
        // The detector finds it there (within the run report's hit tolerance).
        assert!(d.found, "pose {p:?}");
        let da = pipetrack_common::geometry::angle_diff_deg(d.angle_deg as f64, t.angle_deg);
        assert!(
            da.abs() <= 5.0,
            "pose {p:?}: angle {} vs truth {}",
            d.angle_deg,
            t.angle_deg
        );
        assert!(
            (d.offset_px as f64 - t.offset_px).abs() <= 20.0,
            "pose {p:?}: offset {} vs {}",
            d.offset_px,
            t.offset_px
        );
    }
    // Looking away from the pipe: no pipe pixels and no truth.
    cam.render(&world, &pose(1.0, 0.4, -90.0), 1.0, 9);
    assert_eq!(cam.truth().pipe_pixels, 0);
    assert!(!cam.truth().crosses_middle_row);
}
