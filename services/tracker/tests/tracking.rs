//! Behaviour of the tracker on synthetic detection sequences.

use pipetrack_common::geometry::angle_diff_deg;
use pipetrack_common::{Detection, TrackStatus};
use pipetrack_tracker::{Tracker, TrackerConfig};

/// Deterministic pseudo-random numbers (splitmix64) with Gaussian samples.
struct Rng(u64);

impl Rng {
    fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    fn uniform(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    fn gauss(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// A pipe moving at constant velocity in the image.
#[derive(Clone, Copy)]
struct Truth {
    angle0: f64,
    angle_rate: f64,
    offset0: f64,
    offset_rate: f64,
    width0: f64,
    width_rate: f64,
}

impl Truth {
    fn at(&self, t: f64) -> (f64, f64, f64) {
        (
            pipetrack_common::geometry::normalize_angle_deg(self.angle0 + self.angle_rate * t),
            self.offset0 + self.offset_rate * t,
            self.width0 + self.width_rate * t,
        )
    }
}

const TRUTH: Truth = Truth {
    angle0: -10.0,
    angle_rate: 6.0,
    offset0: -60.0,
    offset_rate: 30.0,
    width0: 80.0,
    width_rate: 3.0,
};

/// Frame interval 40 ms (25 fps), exact in nanoseconds.
const DT_NS: u64 = 40_000_000;

fn det(seq: u64, (a, o, w): (f64, f64, f64), conf: f32) -> Detection {
    Detection {
        seq,
        timestamp_ns: seq * DT_NS,
        width: 640,
        height: 480,
        found: true,
        angle_deg: a as f32,
        offset_px: o as f32,
        width_px: w as f32,
        confidence: conf,
        ..Detection::default()
    }
}

fn miss(seq: u64) -> Detection {
    Detection {
        seq,
        timestamp_ns: seq * DT_NS,
        width: 640,
        height: 480,
        ..Detection::default()
    }
}

fn t_of(seq: u64) -> f64 {
    (seq * DT_NS) as f64 * 1e-9
}

fn noisy(rng: &mut Rng, cfg: &TrackerConfig, (a, o, w): (f64, f64, f64)) -> (f64, f64, f64) {
    (
        a + cfg.meas_std_angle_deg * rng.gauss(),
        o + cfg.meas_std_offset_px * rng.gauss(),
        w + cfg.meas_std_width_px * rng.gauss(),
    )
}

fn tracker() -> Tracker {
    Tracker::new(TrackerConfig::default()).unwrap()
}

/// Runs `n` noisy frames from seq `start`; returns the last state.
fn run_noisy(tr: &mut Tracker, rng: &mut Rng, start: u64, n: u64) -> pipetrack_common::TrackState {
    let cfg = tr.config().clone();
    let mut s = *tr.state();
    for seq in start..start + n {
        s = tr.update(&det(seq, noisy(rng, &cfg, TRUTH.at(t_of(seq))), 1.0));
    }
    s
}

#[test]
fn converges_on_noisy_constant_velocity_truth() {
    let mut tr = tracker();
    let cfg = tr.config().clone();
    let mut rng = Rng(7);
    let (mut se_raw, mut se_filt, mut n) = (0.0, 0.0, 0.0);
    let mut refused = 0;
    for seq in 0..250u64 {
        let truth = TRUTH.at(t_of(seq));
        let z = noisy(&mut rng, &cfg, truth);
        let s = tr.update(&det(seq, z, 1.0));
        refused += u32::from(!s.measured);
        if seq >= 50 && s.measured {
            assert_eq!(s.status, TrackStatus::Tracking);
            se_raw += (z.1 - truth.1).powi(2);
            se_filt += (s.offset_px as f64 - truth.1).powi(2);
            n += 1.0;
        }
    }
    let s = *tr.state();
    let truth = TRUTH.at(t_of(249));
    // The last estimate is within 3σ of the filter's own uncertainty (and
    // that uncertainty is well below the measurement noise).
    let sd = |i: usize| (s.covariance_diag[i] as f64).sqrt();
    assert!(sd(0) < cfg.meas_std_angle_deg && sd(1) < cfg.meas_std_offset_px && sd(2) < cfg.meas_std_width_px);
    assert!(
        angle_diff_deg(s.angle_deg as f64, truth.0).abs() < 3.0 * sd(0),
        "angle {}",
        s.angle_deg
    );
    assert!(
        (s.offset_px as f64 - truth.1).abs() < 3.0 * sd(1),
        "offset {}",
        s.offset_px
    );
    assert!(
        (s.width_px as f64 - truth.2).abs() < 3.0 * sd(2),
        "width {}",
        s.width_px
    );
    // The rates are learned, within 3σ of the filter's own uncertainty.
    assert!(
        (s.angle_rate_dps as f64 - TRUTH.angle_rate).abs() < 3.0 * sd(3),
        "{}",
        s.angle_rate_dps
    );
    assert!(
        (s.offset_rate_pxps as f64 - TRUTH.offset_rate).abs() < 3.0 * sd(4),
        "{}",
        s.offset_rate_pxps
    );
    // A 99 % gate refuses about 1 % of good detections: at most a handful here.
    assert!(refused <= 6, "{refused} good detections refused");
    assert_eq!(s.rejected_total, refused);
    // Filtering beats the raw measurements clearly.
    let (rms_raw, rms_filt) = ((se_raw / n).sqrt(), (se_filt / n).sqrt());
    assert!(rms_filt < 0.7 * rms_raw, "filtered rms {rms_filt} vs raw {rms_raw}");
    // Reported covariance is the filter's, and positive.
    assert!(s.covariance_diag.iter().all(|&v| v > 0.0));
    assert!((s.covariance_diag[1] as f64 - tr.filter().p[(1, 1)]).abs() < 1e-3);
}

#[test]
fn first_frames_acquire_then_track() {
    let mut tr = tracker();
    let s0 = tr.update(&det(0, TRUTH.at(0.0), 1.0));
    assert_eq!(s0.status, TrackStatus::Acquiring);
    assert_eq!(s0.status.json_name(), "lost");
    assert!(s0.measured && s0.hint.valid);
    let s1 = tr.update(&det(1, TRUTH.at(t_of(1)), 1.0));
    assert_eq!(s1.status, TrackStatus::Acquiring);
    let s2 = tr.update(&det(2, TRUTH.at(t_of(2)), 1.0));
    assert_eq!(s2.status, TrackStatus::Tracking);
    assert_eq!(s2.status.json_name(), "tracking");
}

#[test]
fn outliers_are_rejected_and_counted() {
    let mut tr = tracker();
    let mut rng = Rng(11);
    run_noisy(&mut tr, &mut rng, 0, 60);
    let cfg = tr.config().clone();
    let mut outliers = 0;
    let before = tr.state().rejected_total;
    let mut refused_good = 0;
    for seq in 60..160u64 {
        let truth = TRUTH.at(t_of(seq));
        let is_outlier = seq % 7 == 0;
        let z = if is_outlier {
            // A fish or a shadow: far off in offset and angle.
            (
                truth.0 + 35.0,
                truth.1 + 150.0 * if seq % 2 == 0 { 1.0 } else { -1.0 },
                truth.2 * 0.5,
            )
        } else {
            noisy(&mut rng, &cfg, truth)
        };
        let s = tr.update(&det(seq, z, 0.9));
        if is_outlier {
            outliers += 1;
            assert!(!s.measured, "outlier at {seq} accepted");
            assert_eq!(s.status, TrackStatus::Coasting);
            assert!(s.mahalanobis_d2 > cfg.gate_chi2 as f32);
            assert_eq!(s.frames_since_measurement, 1);
        } else if s.measured {
            assert_eq!(s.status, TrackStatus::Tracking);
        } else {
            refused_good += 1;
        }
        assert!(
            (s.offset_px as f64 - truth.1).abs() < 10.0,
            "estimate pulled at {seq}: {}",
            s.offset_px
        );
        assert_eq!(s.rejected_total, before + outliers + refused_good);
    }
    // 63, 70, …, 154.
    assert_eq!(outliers, 14);
    assert!(refused_good <= 3, "{refused_good} good detections refused");
}

#[test]
fn coasts_through_a_ten_frame_gap_then_resumes() {
    let mut tr = tracker();
    let mut rng = Rng(3);
    run_noisy(&mut tr, &mut rng, 0, 80);
    let std_before = tr.state().covariance_diag[1].sqrt();
    let tol_before = tr.state().hint.offset_tol_px;
    let mut last_std = std_before;
    for (k, seq) in (80..90u64).enumerate() {
        let s = tr.update(&miss(seq));
        assert_eq!(s.status, TrackStatus::Coasting);
        assert!(!s.measured);
        assert_eq!(s.frames_since_measurement, k as u32 + 1);
        assert!((s.seconds_since_measurement - (k as f32 + 1.0) * 0.04).abs() < 1e-5);
        // The prediction follows the constant-velocity truth.
        let truth = TRUTH.at(t_of(seq));
        assert!(
            (s.offset_px as f64 - truth.1).abs() < 8.0,
            "coast {k}: {} vs {}",
            s.offset_px,
            truth.1
        );
        assert!(angle_diff_deg(s.angle_deg as f64, truth.0).abs() < 2.5);
        // Uncertainty grows, and the hint widens with it.
        let sd = s.covariance_diag[1].sqrt();
        assert!(sd > last_std);
        last_std = sd;
        assert!(s.hint.valid);
    }
    assert!(tr.state().hint.offset_tol_px > tol_before);
    let cfg = tr.config().clone();
    let s = tr.update(&det(90, noisy(&mut rng, &cfg, TRUTH.at(t_of(90))), 1.0));
    assert_eq!(s.status, TrackStatus::Tracking);
    assert!(s.measured);
    assert_eq!(s.frames_since_measurement, 0);
    assert_eq!(s.rejected_total, 0);
    let s = run_noisy(&mut tr, &mut rng, 91, 20);
    assert_eq!(s.status, TrackStatus::Tracking);
    assert!(s.covariance_diag[1].sqrt() < std_before * 1.5);
}

#[test]
fn dropped_frames_use_the_true_interval() {
    // Frames arrive with gaps of 1..4 intervals; the prediction spans each gap.
    let mut tr = tracker();
    let mut rng = Rng(5);
    let cfg = tr.config().clone();
    let mut seq = 0u64;
    let mut k = 0;
    let (mut refused, mut sum_d2, mut n) = (0, 0.0, 0.0);
    while seq < 600 {
        let s = tr.update(&det(seq, noisy(&mut rng, &cfg, TRUTH.at(t_of(seq))), 1.0));
        refused += u32::from(!s.measured);
        if k > 10 {
            sum_d2 += s.mahalanobis_d2 as f64;
            n += 1.0;
        }
        k += 1;
        seq += 1 + (k % 4);
    }
    assert!(refused <= 4, "{refused} refused");
    // Innovations consistent with their covariance: mean d² ≈ 3 (3 dof). A
    // filter that ignored the gaps would see mean d² far above that.
    let mean_d2 = sum_d2 / n;
    assert!(mean_d2 > 2.0 && mean_d2 < 4.0, "mean d² {mean_d2}");
    let s = *tr.state();
    let sd = (s.covariance_diag[4] as f64).sqrt();
    assert!(
        (s.offset_rate_pxps as f64 - TRUTH.offset_rate).abs() < 3.0 * sd,
        "{}",
        s.offset_rate_pxps
    );
}

#[test]
fn lost_after_the_timeout() {
    let mut tr = tracker();
    let mut rng = Rng(9);
    run_noisy(&mut tr, &mut rng, 0, 30);
    assert_eq!(tr.config().lost_timeout_s, 1.0);
    // 1.0 s at 40 ms per frame: coasting for 25 missed frames, lost at the 26th.
    for k in 1..=25u64 {
        let s = tr.update(&miss(29 + k));
        assert_eq!(s.status, TrackStatus::Coasting, "frame {k} after the last measurement");
    }
    let s = tr.update(&miss(29 + 26));
    assert_eq!(s.status, TrackStatus::Lost);
    assert!(!s.hint.valid);
    assert_eq!(s.status.json_name(), "lost");
    let s = tr.update(&miss(29 + 27));
    assert_eq!(s.status, TrackStatus::Lost);
    assert_eq!(s.frames_since_measurement, 27);
}

#[test]
fn lost_when_the_covariance_grows() {
    let cfg = TrackerConfig {
        max_offset_std_px: 15.0,
        lost_timeout_s: 100.0,
        ..TrackerConfig::default()
    };
    let mut tr = Tracker::new(cfg).unwrap();
    let mut rng = Rng(13);
    run_noisy(&mut tr, &mut rng, 0, 30);
    let mut seq = 30;
    loop {
        let before = tr.filter().p[(1, 1)].sqrt();
        let s = tr.update(&miss(seq));
        if s.status == TrackStatus::Lost {
            // Dropped on the first frame whose predicted std passed 15 px.
            assert!(s.covariance_diag[1].sqrt() > 15.0);
            assert!(before <= 15.0);
            break;
        }
        assert_eq!(s.status, TrackStatus::Coasting);
        seq += 1;
        assert!(seq < 200, "never lost");
    }
}

#[test]
fn reacquisition_restarts_cleanly() {
    let mut tr = tracker();
    let mut rng = Rng(17);
    run_noisy(&mut tr, &mut rng, 0, 40);
    // One outlier, so the counter is non-zero and must survive the restart.
    let far = TRUTH.at(t_of(40));
    tr.update(&det(40, (far.0, far.1 + 200.0, far.2), 1.0));
    assert_eq!(tr.state().rejected_total, 1);
    let mut seq = 41;
    while tr.state().status != TrackStatus::Lost {
        tr.update(&miss(seq));
        seq += 1;
    }
    // The pipe reappears elsewhere, standing still.
    let place = (25.0, 120.0, 60.0);
    let s = tr.update(&det(seq, place, 1.0));
    assert_eq!(s.status, TrackStatus::Acquiring);
    assert!(s.measured);
    assert_eq!(s.frames_since_measurement, 0);
    assert_eq!((s.angle_deg, s.offset_px, s.width_px), (25.0, 120.0, 60.0));
    assert_eq!(
        (s.angle_rate_dps, s.offset_rate_pxps, s.width_rate_pxps),
        (0.0, 0.0, 0.0)
    );
    assert_eq!(s.rejected_total, 1);
    tr.update(&det(seq + 1, place, 1.0));
    let s = tr.update(&det(seq + 2, place, 1.0));
    assert_eq!(s.status, TrackStatus::Tracking);
    assert!((s.offset_px - 120.0).abs() < 1e-3 && s.offset_rate_pxps.abs() < 1e-3);
}

#[test]
fn an_inconsistent_tentative_track_restarts_and_a_miss_drops_it() {
    let mut tr = tracker();
    assert_eq!(tr.update(&det(0, (0.0, 0.0, 80.0), 1.0)).status, TrackStatus::Acquiring);
    // Far away: the tentative track restarts from here.
    let s = tr.update(&det(1, (40.0, 200.0, 80.0), 1.0));
    assert_eq!(s.status, TrackStatus::Acquiring);
    assert_eq!(s.offset_px, 200.0);
    assert_eq!(s.rejected_total, 0);
    let s = tr.update(&miss(2));
    assert_eq!(s.status, TrackStatus::Lost);
}

#[test]
fn a_pipe_turning_through_ninety_degrees_stays_tracked() {
    let truth = Truth {
        angle0: 70.0,
        angle_rate: 20.0,
        offset0: 0.0,
        offset_rate: 0.0,
        width0: 80.0,
        width_rate: 0.0,
    };
    let mut tr = tracker();
    let mut rng = Rng(19);
    let cfg = tr.config().clone();
    for seq in 0..60u64 {
        let s = tr.update(&det(seq, noisy(&mut rng, &cfg, truth.at(t_of(seq))), 1.0));
        assert!(s.angle_deg > -90.0 && s.angle_deg <= 90.0);
        assert!(s.status != TrackStatus::Lost);
    }
    // Passing ±90° is not an outlier.
    assert!(tr.state().rejected_total <= 2, "{}", tr.state().rejected_total);
    let s = tr.state();
    // 70 + 20·2.36 = 117.2 ≡ −62.8.
    assert!(
        angle_diff_deg(s.angle_deg as f64, truth.at(t_of(59)).0).abs() < 2.5,
        "{}",
        s.angle_deg
    );
    assert!((s.angle_rate_dps - 20.0).abs() < 5.0);
}

#[test]
fn low_confidence_detections_count_less() {
    let mut hi = tracker();
    let mut rng = Rng(23);
    run_noisy(&mut hi, &mut rng, 0, 40);
    let mut lo = hi.clone();
    let truth = TRUTH.at(t_of(40));
    let z = (truth.0, truth.1 + 12.0, truth.2);
    let a = hi.update(&det(40, z, 1.0));
    let b = lo.update(&det(40, z, 0.2));
    assert!(a.measured && b.measured);
    assert_eq!(a.innovation, b.innovation);
    // Both started from the same prediction; the weak detection pulls less.
    let pred = z.1 as f32 - a.innovation[1];
    let (pull_hi, pull_lo) = (a.offset_px - pred, b.offset_px - pred);
    assert!(
        pull_hi > 0.0 && pull_lo > 0.0 && pull_lo < 0.5 * pull_hi,
        "{pull_hi} {pull_lo}"
    );
    assert!(b.mahalanobis_d2 < a.mahalanobis_d2);
}

#[test]
fn hint_follows_the_prediction_within_limits() {
    let mut tr = tracker();
    let mut rng = Rng(29);
    let s = run_noisy(&mut tr, &mut rng, 0, 100);
    let cfg = tr.config().clone();
    let h = s.hint;
    assert!(h.valid);
    // The hint is one frame ahead: state + rate · 40 ms.
    assert!((h.offset_px - (s.offset_px + s.offset_rate_pxps * 0.04)).abs() < 1e-3);
    assert!((h.angle_deg - (s.angle_deg + s.angle_rate_dps * 0.04)).abs() < 1e-3);
    assert!(
        h.angle_tol_deg >= cfg.hint_min_angle_tol_deg as f32 && h.angle_tol_deg <= cfg.hint_max_angle_tol_deg as f32
    );
    assert!(h.offset_tol_px >= cfg.hint_min_offset_tol_px as f32);
    // The offset window covers the truth of the next frame.
    let next = TRUTH.at(t_of(100));
    assert!((h.offset_px as f64 - next.1).abs() < h.offset_tol_px as f64);
    // A long coast widens it up to the cap.
    let cfg2 = TrackerConfig {
        lost_timeout_s: 10.0,
        max_offset_std_px: 1e4,
        max_angle_std_deg: 1e4,
        ..TrackerConfig::default()
    };
    let mut tr2 = Tracker::new(cfg2.clone()).unwrap();
    run_noisy(&mut tr2, &mut rng, 0, 30);
    let mut s2 = *tr2.state();
    for seq in 30..200 {
        s2 = tr2.update(&miss(seq));
    }
    assert_eq!(s2.status, TrackStatus::Coasting);
    assert_eq!(s2.hint.offset_tol_px, cfg2.hint_max_offset_tol_px as f32);
    assert_eq!(s2.hint.angle_tol_deg, cfg2.hint_max_angle_tol_deg as f32);
}

#[test]
fn repeated_or_backward_timestamps_do_not_predict() {
    let mut tr = tracker();
    let mut rng = Rng(31);
    run_noisy(&mut tr, &mut rng, 0, 20);
    let before = *tr.filter();
    let mut d = miss(19); // same timestamp as the last frame
    d.seq = 20;
    let s = tr.update(&d);
    assert_eq!(tr.filter().x, before.x);
    assert_eq!(s.status, TrackStatus::Coasting);
    d.timestamp_ns = 5 * DT_NS; // backwards
    tr.update(&d);
    assert_eq!(tr.filter().x, before.x);
}

#[test]
fn non_finite_measurements_are_misses() {
    let mut tr = tracker();
    let mut d = det(0, (0.0, 0.0, 80.0), 1.0);
    d.offset_px = f32::NAN;
    assert_eq!(tr.update(&d).status, TrackStatus::Lost);
    assert!(!tr.state().measured);
}

#[test]
fn single_frame_confirmation_and_reset() {
    let cfg = TrackerConfig {
        acquire_frames: 1,
        ..TrackerConfig::default()
    };
    let mut tr = Tracker::new(cfg).unwrap();
    assert_eq!(tr.update(&det(0, (0.0, 0.0, 80.0), 1.0)).status, TrackStatus::Tracking);
    tr.reset();
    assert_eq!(tr.state().status, TrackStatus::Lost);
    assert_eq!(tr.update(&miss(1)).status, TrackStatus::Lost);
}
