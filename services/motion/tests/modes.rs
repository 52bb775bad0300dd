//! The mode machine's transitions, timings and per-mode behaviour.

use pipetrack_common::{CameraModel, MotionCommand, MotionMode, TrackState, TrackStatus};
use pipetrack_motion::{Controller, MotionConfig};

/// 25 fps, exact in nanoseconds.
const DT_NS: u64 = 40_000_000;
const DT: f64 = 0.04;

fn controller() -> Controller {
    Controller::new(MotionConfig::default(), CameraModel::default()).unwrap()
}

/// A frame-by-frame driver that keeps the tracker-side bookkeeping honest.
struct Drive {
    ctl: Controller,
    seq: u64,
    last_measured_seq: u64,
}

impl Drive {
    fn new() -> Self {
        Drive {
            ctl: controller(),
            seq: 0,
            last_measured_seq: 0,
        }
    }

    fn frame(&mut self, status: TrackStatus, angle: f32, offset: f32) -> MotionCommand {
        let measured = status == TrackStatus::Tracking;
        if measured {
            self.last_measured_seq = self.seq;
        }
        let since = self.seq - self.last_measured_seq;
        let st = TrackState {
            seq: self.seq,
            timestamp_ns: self.seq * DT_NS,
            status,
            measured,
            frames_since_measurement: since as u32,
            seconds_since_measurement: (since as f64 * DT) as f32,
            angle_deg: angle,
            offset_px: offset,
            width_px: 85.0,
            ..TrackState::default()
        };
        self.seq += 1;
        self.ctl.step(&st)
    }

    fn tracking(&mut self, n: usize, angle: f32, offset: f32) -> MotionCommand {
        let mut c = MotionCommand::default();
        for _ in 0..n {
            c = self.frame(TrackStatus::Tracking, angle, offset);
        }
        c
    }

    fn time(&self) -> f64 {
        (self.seq - 1) as f64 * DT
    }
}

#[test]
fn starts_stopped_and_follows_when_tracking() {
    let mut d = Drive::new();
    assert_eq!(d.ctl.mode(), MotionMode::Stop);
    let c = d.frame(TrackStatus::Lost, 0.0, 0.0);
    assert_eq!(c.mode, MotionMode::Stop);
    assert!(c.legs.iter().all(|l| l.thrust_n == 0.0));
    // Acquiring is not enough.
    assert_eq!(d.frame(TrackStatus::Acquiring, 0.0, 0.0).mode, MotionMode::Stop);
    let c = d.frame(TrackStatus::Tracking, 0.0, 0.0);
    assert_eq!(c.mode, MotionMode::Follow);
    assert_eq!(d.ctl.reason(), "pipe in view");
}

#[test]
fn follow_hold_search_stop_with_timings() {
    let cfg = MotionConfig::default();
    let mut d = Drive::new();
    d.tracking(50, 0.0, -40.0); // pipe a little to the left
    let lost_at = d.time();
    // Coasting within the grace (0.25 s): still following the prediction.
    let mut hold_at = None;
    for _ in 0..20 {
        let c = d.frame(TrackStatus::Coasting, 0.0, -40.0);
        if c.mode == MotionMode::Hold {
            hold_at = Some(d.time());
            break;
        }
        assert_eq!(c.mode, MotionMode::Follow);
    }
    let hold_at = hold_at.expect("never held");
    assert_eq!(d.ctl.reason(), "pipe not seen");
    // First frame with more than 0.25 s since the last measurement: 7 × 40 ms.
    assert!((hold_at - lost_at - 0.28).abs() < 1e-9, "{}", hold_at - lost_at);
    assert!(hold_at - lost_at > cfg.coast_grace_s);

    // The tracker gives up; hold continues until hold_s has passed.
    let mut search_at = None;
    for _ in 0..100 {
        let c = d.frame(TrackStatus::Lost, 0.0, 0.0);
        if c.mode == MotionMode::Search {
            search_at = Some(d.time());
            break;
        }
        assert_eq!(c.mode, MotionMode::Hold);
        assert!(c.demand.surge_mps <= cfg.follow_surge_mps as f32);
    }
    let search_at = search_at.expect("never searched");
    assert_eq!(d.ctl.reason(), "hold timed out");
    assert!((search_at - hold_at - cfg.hold_s).abs() < DT, "{}", search_at - hold_at);
    assert!(search_at - hold_at >= cfg.hold_s - 1e-9);

    let mut stop_at = None;
    for _ in 0..1000 {
        let c = d.frame(TrackStatus::Lost, 0.0, 0.0);
        if c.mode == MotionMode::Stop {
            stop_at = Some(d.time());
            // Safe: all jets off, legs neutral, no demand.
            assert!(c
                .legs
                .iter()
                .all(|l| l.thrust_n == 0.0 && l.hip_yaw_rad == 0.0 && l.nozzle_pitch_rad == 0.0));
            assert_eq!(c.demand.surge_mps, 0.0);
            assert_eq!(c.demand.yaw_rate_rps, 0.0);
            break;
        }
        assert_eq!(c.mode, MotionMode::Search);
    }
    let stop_at = stop_at.expect("never stopped");
    assert_eq!(d.ctl.reason(), "search timed out");
    assert!(
        (stop_at - search_at - cfg.search_s).abs() < DT,
        "{}",
        stop_at - search_at
    );
    // Stop stays stopped without a pipe.
    for _ in 0..100 {
        assert_eq!(d.frame(TrackStatus::Lost, 0.0, 0.0).mode, MotionMode::Stop);
    }
    // And follows again on reacquisition.
    assert_eq!(d.frame(TrackStatus::Tracking, 0.0, 0.0).mode, MotionMode::Follow);
}

#[test]
fn reacquisition_returns_to_follow_from_hold_and_search() {
    let mut d = Drive::new();
    d.tracking(30, 0.0, 0.0);
    for _ in 0..10 {
        d.frame(TrackStatus::Coasting, 0.0, 0.0);
    }
    assert_eq!(d.ctl.mode(), MotionMode::Hold);
    assert_eq!(d.frame(TrackStatus::Tracking, 0.0, 0.0).mode, MotionMode::Follow);
    for _ in 0..10 {
        d.frame(TrackStatus::Coasting, 0.0, 0.0);
    }
    for _ in 0..60 {
        d.frame(TrackStatus::Lost, 0.0, 0.0);
    }
    assert_eq!(d.ctl.mode(), MotionMode::Search);
    // A coasting state is not a reacquisition.
    assert_eq!(d.frame(TrackStatus::Coasting, 0.0, 0.0).mode, MotionMode::Search);
    assert_eq!(d.frame(TrackStatus::Tracking, 0.0, 0.0).mode, MotionMode::Follow);
}

#[test]
fn a_lost_track_while_following_holds_at_once() {
    let mut d = Drive::new();
    d.tracking(10, 0.0, 0.0);
    assert_eq!(d.frame(TrackStatus::Lost, 0.0, 0.0).mode, MotionMode::Hold);
    assert_eq!(d.ctl.reason(), "no usable estimate");
}

#[test]
fn follow_steers_toward_the_pipe() {
    let mut d = Drive::new();
    // Pipe to the right, parallel-ish: yaw and sway to the right.
    let c = d.tracking(30, 0.0, 80.0);
    assert!(c.cross_track_m > 0.0);
    assert!(c.demand.yaw_rate_rps > 0.0 && c.demand.sway_mps > 0.0);
    // The mirror image steers the mirror way.
    let mut d = Drive::new();
    let m = d.tracking(30, 0.0, -80.0);
    assert!((m.demand.yaw_rate_rps + c.demand.yaw_rate_rps).abs() < 1e-6);
    assert!((m.demand.sway_mps + c.demand.sway_mps).abs() < 1e-6);
    assert!((m.demand.surge_mps - c.demand.surge_mps).abs() < 1e-6);
    // Centred: no steering, full speed after the slew.
    let mut d = Drive::new();
    let c = d.tracking(60, 0.0, 0.0);
    assert!(c.demand.yaw_rate_rps.abs() < 1e-6 && c.demand.sway_mps.abs() < 1e-6);
    assert!((c.demand.surge_mps - 0.25).abs() < 1e-6);
    // The surge ramp obeys the slew limit: 0.5 m/s² → 0.02 m/s per frame.
    let mut d = Drive::new();
    let mut prev = 0.0;
    for _ in 0..20 {
        let c = d.frame(TrackStatus::Tracking, 0.0, 0.0);
        assert!(c.demand.surge_mps - prev <= 0.02 + 1e-6);
        prev = c.demand.surge_mps;
    }
}

#[test]
fn hold_slows_down_and_keeps_the_last_good_heading() {
    let cfg = MotionConfig::default();
    let mut d = Drive::new();
    // The pipe turns off to the right (top leaning right, centred).
    d.tracking(3, 12.0, 0.0);
    let heading = d.frame(TrackStatus::Tracking, 12.0, 0.0).heading_error_rad as f64;
    assert!(heading > 0.1);
    // Lost at once: Hold. Integrate the commanded yaw over the hold.
    let mut turned = 0.0;
    let mut c = d.frame(TrackStatus::Lost, 0.0, 0.0);
    assert_eq!(c.mode, MotionMode::Hold);
    turned += c.demand.yaw_rate_rps as f64 * DT;
    for _ in 0..35 {
        c = d.frame(TrackStatus::Lost, 0.0, 0.0);
        assert_eq!(c.mode, MotionMode::Hold);
        turned += c.demand.yaw_rate_rps as f64 * DT;
    }
    // Slowed down to the hold speed, and turned onto the pipe's last heading
    // (the turn already made in the last followed frame counts too).
    assert!((c.demand.surge_mps as f64 - cfg.hold_surge_mps).abs() < 1e-6);
    assert!(
        turned > 0.6 * heading && turned < 1.2 * heading,
        "turned {turned} of {heading}"
    );
    assert!(
        c.demand.yaw_rate_rps.abs() < 0.1,
        "still turning at {}",
        c.demand.yaw_rate_rps
    );
}

#[test]
fn search_turns_toward_the_last_side_and_widens() {
    let cfg = MotionConfig::default();
    for (offset, side) in [(-60.0f32, -1.0f64), (60.0, 1.0)] {
        let mut d = Drive::new();
        d.tracking(30, 0.0, offset);
        while d.ctl.mode() != MotionMode::Search {
            d.frame(TrackStatus::Lost, 0.0, 0.0);
        }
        // Dead-reckon the sweep from the search's start.
        let (mut turn, mut extremes, mut last_sign) = (0.0f64, Vec::new(), 0.0f64);
        let mut first_sign = 0.0;
        for _ in 0..((cfg.search_s / DT) as usize - 2) {
            let c = d.frame(TrackStatus::Lost, 0.0, 0.0);
            assert_eq!(c.mode, MotionMode::Search);
            let r = c.demand.yaw_rate_rps as f64;
            assert!(r.abs() <= cfg.search_yaw_rate_dps.to_radians() + 1e-6);
            let s = r.signum();
            if first_sign == 0.0 && r.abs() > 1e-3 {
                first_sign = s;
            }
            if last_sign != 0.0 && s != last_sign {
                extremes.push(turn.to_degrees());
            }
            last_sign = s;
            turn += r * DT;
        }
        assert_eq!(first_sign, side, "first turn toward the side the pipe was last seen");
        assert!(extremes.len() >= 3, "{extremes:?}");
        // Reversals at +30°, −60°, +90° … (times the side), within one frame's turn
        // plus the slew ramp.
        for (k, e) in extremes.iter().take(3).enumerate() {
            let expect = side * (if k % 2 == 0 { 1.0 } else { -1.0 }) * (30.0 + 30.0 * k as f64);
            assert!((e - expect).abs() < 6.0, "reversal {k} at {e}, expected {expect}");
        }
    }
}

#[test]
fn search_at_start_searches_until_the_pipe_is_seen_then_follows() {
    // Default: a fresh controller waits in Stop, legs neutral.
    let mut d = Drive::new();
    for _ in 0..50 {
        assert_eq!(d.frame(TrackStatus::Lost, 0.0, 0.0).mode, MotionMode::Stop);
    }
    // With search_at_start it searches from the first frame…
    let cfg = MotionConfig {
        search_at_start: true,
        search_surge_mps: 0.05,
        ..MotionConfig::default()
    };
    let mut d = Drive::new();
    d.ctl = Controller::new(cfg.clone(), CameraModel::default()).unwrap();
    let first = d.frame(TrackStatus::Lost, 0.0, 0.0);
    assert_eq!(first.mode, MotionMode::Search);
    assert_eq!(d.ctl.reason(), "search at start");
    let mut c = first;
    for _ in 0..25 {
        c = d.frame(TrackStatus::Acquiring, 0.0, 0.0);
        assert_eq!(c.mode, MotionMode::Search);
    }
    assert!(
        c.demand.yaw_rate_rps.abs() > 0.1 && c.demand.surge_mps > 0.0,
        "{:?}",
        c.demand
    );
    // …follows once the pipe is in view, and does not search again on its own.
    assert_eq!(d.tracking(3, 0.0, 0.0).mode, MotionMode::Follow);
    // …and times out into Stop as any search does.
    let mut d = Drive::new();
    d.ctl = Controller::new(cfg.clone(), CameraModel::default()).unwrap();
    let mut stopped_at = None;
    for k in 0..((cfg.search_s / DT) as usize + 5) {
        if d.frame(TrackStatus::Lost, 0.0, 0.0).mode == MotionMode::Stop {
            stopped_at = Some(k);
            break;
        }
    }
    let k = stopped_at.expect("the search timed out");
    assert!(
        (k as f64 * DT - cfg.search_s).abs() <= 2.0 * DT,
        "stopped after {k} frames"
    );
    // Stop stays (the start's search is not repeated).
    for _ in 0..50 {
        assert_eq!(d.frame(TrackStatus::Lost, 0.0, 0.0).mode, MotionMode::Stop);
    }
}
