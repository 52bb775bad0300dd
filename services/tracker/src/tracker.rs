//! The tracker: gating, coasting, loss and reacquisition around the filter.

use nalgebra::Vector3;
use pipetrack_common::config::InvalidConfig;
use pipetrack_common::{Detection, SearchHint, TrackState, TrackStatus, TRACK_STATE_DIM};

use crate::config::TrackerConfig;
use crate::kalman::{
    ConstantVelocityKf, Measurement, MeasurementCovariance, StateCovariance, StateVector, ANGLE, OFFSET, RATE, WIDTH,
};

/// Why a track was dropped to [`TrackStatus::Lost`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LossReason {
    /// No accepted detection for longer than `lost_timeout_s`.
    Timeout,
    /// The offset or angle standard deviation grew past its limit.
    CovarianceGrowth,
    /// A tentative track missed a frame before it was confirmed.
    AcquisitionBroken,
}

/// The pipe tracker. Feed it one [`Detection`] per frame, in capture order,
/// with [`Tracker::update`]; each call returns that frame's [`TrackState`].
///
/// # Rules, per frame
/// 1. Δt is the detection's `timestamp_ns` minus the previous frame's, in
///    seconds (0 on the first frame or when time goes backwards: no predict).
/// 2. A detection counts as *found* when `found` is set and angle, offset,
///    width and confidence are finite; anything else is a missed frame.
/// 3. **Lost**: a found detection starts a new filter from it (state = the
///    measurement, rates 0; covariance = its measurement noise and the
///    configured initial rate std devs) and the track becomes Acquiring, or
///    Tracking at once when `acquire_frames` is 1. The rejection counter is
///    kept; everything else restarts.
/// 4. Otherwise the filter predicts over Δt; a found detection is gated: its
///    squared Mahalanobis distance d² (noise = base noise / max(confidence,
///    `min_confidence`)) must be ≤ `gate_chi2`.
///    - Accepted: the filter is updated; an Acquiring track counts it and is
///      confirmed (Tracking) at `acquire_frames` consecutive accepted
///      detections, the seeding one included; a confirmed track is Tracking.
///    - Refused while Acquiring: the tentative track is abandoned and the
///      detection seeds a new one (not counted as a rejection). A miss while
///      Acquiring drops the track to Lost.
///    - Refused while Tracking/Coasting: `rejected_total` grows by one and the
///      track coasts.
/// 5. A coasting track is Lost when the time since its last accepted
///    detection exceeds `lost_timeout_s`, or its offset std exceeds
///    `max_offset_std_px`, or its angle std exceeds `max_angle_std_deg`. If
///    the frame that loses the track has a found detection, that detection
///    seeds a new track at once (rule 3), so a pipe that jumped is reacquired
///    without waiting an extra frame.
/// 6. The hint for the next frame comes from predicting one frame interval
///    ahead (the last observed Δt clamped to 1 ms … 0.5 s, or
///    `nominal_frame_interval_s` before there is one): its windows are
///    `hint_sigmas` × the predicted innovation std (prediction covariance plus
///    the measurement noise at confidence 1; the offset one converted
///    across the axis by |cos angle|), clamped to the configured min/max. The
///    hint is invalid when the status is Lost.
///
/// Status changes are logged with `tracing` (debug level; losses at info).
#[derive(Clone, Debug)]
pub struct Tracker {
    cfg: TrackerConfig,
    q: [f64; 3],
    kf: ConstantVelocityKf,
    status: TrackStatus,
    consecutive: u32,
    last_frame_ns: Option<u64>,
    last_measurement_ns: u64,
    frames_since: u32,
    rejected_total: u32,
    frame_interval_s: f64,
    last: TrackState,
}

impl Tracker {
    /// A tracker with settings `cfg`, in status Lost.
    ///
    /// Errors: the first invalid field ([`TrackerConfig::validate`]).
    pub fn new(cfg: TrackerConfig) -> Result<Self, InvalidConfig> {
        cfg.validate()?;
        Ok(Tracker {
            q: [cfg.accel_psd_angle, cfg.accel_psd_offset, cfg.accel_psd_width],
            frame_interval_s: cfg.nominal_frame_interval_s,
            cfg,
            kf: ConstantVelocityKf::new(StateVector::zeros(), StateCovariance::zeros()),
            status: TrackStatus::Lost,
            consecutive: 0,
            last_frame_ns: None,
            last_measurement_ns: 0,
            frames_since: 0,
            rejected_total: 0,
            last: TrackState::default(),
        })
    }

    /// The settings in use.
    pub fn config(&self) -> &TrackerConfig {
        &self.cfg
    }

    /// The state returned by the last [`Tracker::update`] (all default before the first).
    pub fn state(&self) -> &TrackState {
        &self.last
    }

    /// The filter (state and covariance) as it is now.
    pub fn filter(&self) -> &ConstantVelocityKf {
        &self.kf
    }

    /// Forgets everything, including the rejection counter: as if just created.
    pub fn reset(&mut self) {
        *self = Tracker::new(self.cfg.clone()).expect("config was validated at creation");
    }

    /// Processes one frame's detection and returns the frame's track state
    /// (rules in the type's documentation). Does not allocate.
    pub fn update(&mut self, det: &Detection) -> TrackState {
        let t = det.timestamp_ns;
        let dt = match self.last_frame_ns {
            Some(t0) if t > t0 => (t - t0) as f64 * 1e-9,
            _ => 0.0,
        };
        if dt > 0.0 {
            self.frame_interval_s = dt.clamp(1e-3, 0.5);
        }
        self.last_frame_ns = Some(t);

        let found = det.found
            && det.angle_deg.is_finite()
            && det.offset_px.is_finite()
            && det.width_px.is_finite()
            && det.confidence.is_finite();
        let z = Measurement::new(det.angle_deg as f64, det.offset_px as f64, det.width_px as f64);
        let r = self.measurement_noise(det.confidence as f64);

        let mut measured = false;
        let mut innovation = [0.0f32; 3];
        let mut d2 = 0.0f32;

        if self.status == TrackStatus::Lost {
            if found {
                self.seed(&z, &r, t);
                measured = true;
            } else {
                self.frames_since = self.frames_since.saturating_add(1);
            }
        } else {
            self.kf.predict(dt, self.q);
            self.frames_since = self.frames_since.saturating_add(1);
            let inn = if found { self.kf.innovation(&z, &r) } else { None };
            if let Some(inn) = &inn {
                innovation = [inn.y[0] as f32, inn.y[1] as f32, inn.y[2] as f32];
                d2 = inn.d2 as f32;
            }
            match inn {
                Some(inn) if inn.d2 <= self.cfg.gate_chi2 => {
                    self.kf.update(&inn, &r);
                    self.frames_since = 0;
                    self.last_measurement_ns = t;
                    measured = true;
                    if self.status == TrackStatus::Acquiring {
                        self.consecutive += 1;
                        if self.consecutive >= self.cfg.acquire_frames {
                            self.set_status(TrackStatus::Tracking, "confirmed");
                        }
                    } else {
                        self.set_status(TrackStatus::Tracking, "detection accepted");
                    }
                }
                _ if self.status == TrackStatus::Acquiring => {
                    if found {
                        tracing::debug!(seq = det.seq, d2 = d2, "tentative track inconsistent; restarting");
                        self.seed(&z, &r, t);
                        measured = true;
                    } else {
                        self.lose(LossReason::AcquisitionBroken, det.seq);
                    }
                }
                _ => {
                    if found {
                        self.rejected_total = self.rejected_total.saturating_add(1);
                        tracing::debug!(seq = det.seq, d2 = d2, "detection rejected by the gate");
                    }
                    self.set_status(
                        TrackStatus::Coasting,
                        if found { "detection rejected" } else { "no detection" },
                    );
                    if let Some(reason) = self.loss_check(t) {
                        self.lose(reason, det.seq);
                        if found {
                            self.seed(&z, &r, t);
                            measured = true;
                        }
                    }
                }
            }
        }

        self.last = self.output(det, measured, innovation, d2);
        self.last
    }

    /// Measurement covariance for a detection of confidence `c`: the base
    /// variances divided by max(min(c, 1), `min_confidence`).
    fn measurement_noise(&self, c: f64) -> MeasurementCovariance {
        let c = if c.is_finite() { c.min(1.0) } else { 0.0 };
        let scale = 1.0 / c.max(self.cfg.min_confidence);
        MeasurementCovariance::from_diagonal(&Vector3::new(
            self.cfg.meas_std_angle_deg.powi(2) * scale,
            self.cfg.meas_std_offset_px.powi(2) * scale,
            self.cfg.meas_std_width_px.powi(2) * scale,
        ))
    }

    /// Starts a fresh filter from measurement `z` with noise `r` at time `t`.
    fn seed(&mut self, z: &Measurement, r: &MeasurementCovariance, t: u64) {
        let mut x = StateVector::zeros();
        x.fixed_rows_mut::<3>(0).copy_from(z);
        let mut p = StateCovariance::zeros();
        for j in 0..3 {
            p[(j, j)] = r[(j, j)];
        }
        p[(ANGLE + RATE, ANGLE + RATE)] = self.cfg.init_std_angle_rate_dps.powi(2);
        p[(OFFSET + RATE, OFFSET + RATE)] = self.cfg.init_std_offset_rate_pxps.powi(2);
        p[(WIDTH + RATE, WIDTH + RATE)] = self.cfg.init_std_width_rate_pxps.powi(2);
        self.kf = ConstantVelocityKf::new(x, p);
        self.consecutive = 1;
        self.frames_since = 0;
        self.last_measurement_ns = t;
        if self.cfg.acquire_frames <= 1 {
            self.set_status(TrackStatus::Tracking, "new track (confirmed at once)");
        } else {
            self.set_status(TrackStatus::Acquiring, "new tentative track");
        }
    }

    /// Whether a coasting track at time `t` must be dropped, and why.
    fn loss_check(&self, t: u64) -> Option<LossReason> {
        let since = t.saturating_sub(self.last_measurement_ns) as f64 * 1e-9;
        if since > self.cfg.lost_timeout_s {
            return Some(LossReason::Timeout);
        }
        let offset_std = self.kf.p[(OFFSET, OFFSET)].sqrt();
        let angle_std = self.kf.p[(ANGLE, ANGLE)].sqrt();
        if offset_std > self.cfg.max_offset_std_px || angle_std > self.cfg.max_angle_std_deg {
            return Some(LossReason::CovarianceGrowth);
        }
        None
    }

    fn lose(&mut self, reason: LossReason, seq: u64) {
        tracing::info!(seq = seq, reason = ?reason, from = self.status.name(), "track lost");
        self.status = TrackStatus::Lost;
        self.consecutive = 0;
    }

    fn set_status(&mut self, status: TrackStatus, why: &'static str) {
        if status != self.status {
            tracing::debug!(
                from = self.status.name(),
                to = status.name(),
                reason = why,
                "track status"
            );
            self.status = status;
        }
    }

    fn output(&self, det: &Detection, measured: bool, innovation: [f32; 3], d2: f32) -> TrackState {
        let x = &self.kf.x;
        let mut cov = [0.0f32; TRACK_STATE_DIM];
        for (i, c) in cov.iter_mut().enumerate() {
            *c = self.kf.p[(i, i)] as f32;
        }
        let since_s = det.timestamp_ns.saturating_sub(self.last_measurement_ns) as f64 * 1e-9;
        TrackState {
            seq: det.seq,
            timestamp_ns: det.timestamp_ns,
            status: self.status,
            measured,
            frames_since_measurement: self.frames_since,
            seconds_since_measurement: if measured { 0.0 } else { since_s as f32 },
            rejected_total: self.rejected_total,
            angle_deg: x[ANGLE] as f32,
            offset_px: x[OFFSET] as f32,
            width_px: x[WIDTH] as f32,
            angle_rate_dps: x[ANGLE + RATE] as f32,
            offset_rate_pxps: x[OFFSET + RATE] as f32,
            width_rate_pxps: x[WIDTH + RATE] as f32,
            covariance_diag: cov,
            innovation,
            mahalanobis_d2: d2,
            hint: self.hint(),
        }
    }

    /// The search hint for the next frame (rule 6).
    fn hint(&self) -> SearchHint {
        if self.status == TrackStatus::Lost {
            return SearchHint::default();
        }
        let mut next = self.kf;
        next.predict(self.frame_interval_s, self.q);
        let r = self.measurement_noise(1.0);
        let k = self.cfg.hint_sigmas;
        let angle = next.x[ANGLE];
        let angle_sd = (next.p[(ANGLE, ANGLE)] + r[(0, 0)]).sqrt();
        let offset_sd = (next.p[(OFFSET, OFFSET)] + r[(1, 1)]).sqrt();
        let across = angle.to_radians().cos().abs();
        SearchHint {
            valid: true,
            angle_deg: angle as f32,
            offset_px: next.x[OFFSET] as f32,
            width_px: next.x[WIDTH] as f32,
            angle_tol_deg: (k * angle_sd).clamp(self.cfg.hint_min_angle_tol_deg, self.cfg.hint_max_angle_tol_deg)
                as f32,
            offset_tol_px: (k * offset_sd * across)
                .clamp(self.cfg.hint_min_offset_tol_px, self.cfg.hint_max_offset_tol_px)
                as f32,
        }
    }
}
