//! The tracker's configuration: the `[tracker]` section.

use pipetrack_common::config::InvalidConfig;
use serde::{Deserialize, Serialize};

/// Tracker settings. Every field has a default (see [`TrackerConfig::default`]);
/// unknown keys are rejected.
///
/// Units: angles in degrees, offsets and widths in image pixels, time in seconds.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TrackerConfig {
    /// Process noise: spectral density of the white acceleration driving the
    /// angle, (deg/s²)²·s. Default 400 (the angle rate wanders by ~20 deg/s in
    /// 1 s). Sized for the lag of the constant-velocity model: under a steady
    /// acceleration `a` it trails by about `a·√(R·T/q)` (R the measurement
    /// variance, T the frame interval), ≈0.6° for the 33 deg/s² turns of a
    /// ±30° swing over 6 s at 30 fps; the former 100 trailed by ≈1.2°, worse
    /// than the detections themselves on the synthetic tracking sequence.
    pub accel_psd_angle: f64,
    /// Process noise for the offset, (px/s²)²·s. Default 10000 (~100 px/s in
    /// 1 s): a lag of ≈2.6 px on the 234 px/s² turns of a ±120 px swing over
    /// 4.5 s (≈5 px with the former 2500).
    pub accel_psd_offset: f64,
    /// Process noise for the width, (px/s²)²·s. Default 100 (~10 px/s in 1 s).
    pub accel_psd_width: f64,
    /// Measurement noise of a detection at confidence 1: angle std, degrees. Default 2.
    pub meas_std_angle_deg: f64,
    /// Measurement noise at confidence 1: offset std, pixels. Default 6.
    pub meas_std_offset_px: f64,
    /// Measurement noise at confidence 1: width std, pixels. Default 6.
    pub meas_std_width_px: f64,
    /// Confidence floor for the noise scaling: the measurement covariance is
    /// the base covariance divided by max(confidence, this) (confidence itself
    /// clamped to ≤ 1). Default 0.1 (a weak detection counts 10× noisier in variance).
    pub min_confidence: f64,
    /// Gate on the squared Mahalanobis distance of a detection (chi-square, 3
    /// degrees of freedom); detections beyond it are rejected. Default 11.34 (99 %).
    pub gate_chi2: f64,
    /// Seconds without an accepted detection after which a coasting track is lost. Default 1.0.
    pub lost_timeout_s: f64,
    /// A coasting track is lost once its offset std exceeds this, pixels. Default 80.
    pub max_offset_std_px: f64,
    /// A coasting track is lost once its angle std exceeds this, degrees. Default 20.
    pub max_angle_std_deg: f64,
    /// Consecutive mutually consistent detections that confirm a new track
    /// (from `lost` to `tracking`). 1 confirms on the first detection. Default 3.
    pub acquire_frames: u32,
    /// Initial std of the angle rate of a new track, deg/s. Default 20.
    pub init_std_angle_rate_dps: f64,
    /// Initial std of the offset rate of a new track, px/s. Default 100.
    pub init_std_offset_rate_pxps: f64,
    /// Initial std of the width rate of a new track, px/s. Default 30.
    pub init_std_width_rate_pxps: f64,
    /// Search-hint windows are this many standard deviations of the next
    /// frame's predicted innovation. Default 3.
    pub hint_sigmas: f64,
    /// Smallest angle window half-width in the hint, degrees. Default 3.
    pub hint_min_angle_tol_deg: f64,
    /// Largest angle window half-width in the hint, degrees. Default 30.
    pub hint_max_angle_tol_deg: f64,
    /// Smallest offset window half-width in the hint, pixels. Default 12.
    pub hint_min_offset_tol_px: f64,
    /// Largest offset window half-width in the hint, pixels. Default 160.
    pub hint_max_offset_tol_px: f64,
    /// Frame interval assumed for the next frame's hint until two frames have
    /// been seen, seconds. Default 1/30. Afterwards the last observed interval
    /// (clamped to 1 ms … 0.5 s) is used.
    pub nominal_frame_interval_s: f64,
}

impl Default for TrackerConfig {
    fn default() -> Self {
        TrackerConfig {
            accel_psd_angle: 400.0,
            accel_psd_offset: 10_000.0,
            accel_psd_width: 100.0,
            meas_std_angle_deg: 2.0,
            meas_std_offset_px: 6.0,
            meas_std_width_px: 6.0,
            min_confidence: 0.1,
            gate_chi2: 11.34,
            lost_timeout_s: 1.0,
            max_offset_std_px: 80.0,
            max_angle_std_deg: 20.0,
            acquire_frames: 3,
            init_std_angle_rate_dps: 20.0,
            init_std_offset_rate_pxps: 100.0,
            init_std_width_rate_pxps: 30.0,
            hint_sigmas: 3.0,
            hint_min_angle_tol_deg: 3.0,
            hint_max_angle_tol_deg: 30.0,
            hint_min_offset_tol_px: 12.0,
            hint_max_offset_tol_px: 160.0,
            nominal_frame_interval_s: 1.0 / 30.0,
        }
    }
}

impl TrackerConfig {
    /// Checks every value is usable: noise densities ≥ 0, standard deviations,
    /// gate, timeout, hint sigmas and frame interval > 0, `min_confidence` in
    /// (0, 1], `acquire_frames` ≥ 1, each hint minimum ≤ its maximum. Returns the
    /// first failing field.
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        let nonneg = [
            ("tracker.accel_psd_angle", self.accel_psd_angle),
            ("tracker.accel_psd_offset", self.accel_psd_offset),
            ("tracker.accel_psd_width", self.accel_psd_width),
            ("tracker.hint_min_angle_tol_deg", self.hint_min_angle_tol_deg),
            ("tracker.hint_min_offset_tol_px", self.hint_min_offset_tol_px),
        ];
        for (name, v) in nonneg {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(InvalidConfig::new(name, format!("must be finite and ≥ 0, got {v}")));
            }
        }
        let positive = [
            ("tracker.meas_std_angle_deg", self.meas_std_angle_deg),
            ("tracker.meas_std_offset_px", self.meas_std_offset_px),
            ("tracker.meas_std_width_px", self.meas_std_width_px),
            ("tracker.gate_chi2", self.gate_chi2),
            ("tracker.lost_timeout_s", self.lost_timeout_s),
            ("tracker.max_offset_std_px", self.max_offset_std_px),
            ("tracker.max_angle_std_deg", self.max_angle_std_deg),
            ("tracker.init_std_angle_rate_dps", self.init_std_angle_rate_dps),
            ("tracker.init_std_offset_rate_pxps", self.init_std_offset_rate_pxps),
            ("tracker.init_std_width_rate_pxps", self.init_std_width_rate_pxps),
            ("tracker.hint_sigmas", self.hint_sigmas),
            ("tracker.nominal_frame_interval_s", self.nominal_frame_interval_s),
        ];
        for (name, v) in positive {
            if !(v > 0.0 && v.is_finite()) {
                return Err(InvalidConfig::new(name, format!("must be finite and > 0, got {v}")));
            }
        }
        if !(self.min_confidence > 0.0 && self.min_confidence <= 1.0) {
            return Err(InvalidConfig::new("tracker.min_confidence", "must be in (0, 1]"));
        }
        if self.acquire_frames == 0 {
            return Err(InvalidConfig::new("tracker.acquire_frames", "must be ≥ 1"));
        }
        if self.hint_min_angle_tol_deg > self.hint_max_angle_tol_deg {
            return Err(InvalidConfig::new(
                "tracker.hint_max_angle_tol_deg",
                "must be ≥ hint_min_angle_tol_deg",
            ));
        }
        if self.hint_min_offset_tol_px > self.hint_max_offset_tol_px {
            return Err(InvalidConfig::new(
                "tracker.hint_max_offset_tol_px",
                "must be ≥ hint_min_offset_tol_px",
            ));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pipetrack_common::config::section_from_str;

    #[test]
    fn defaults_are_valid_and_partial_sections_fill_in() {
        assert!(TrackerConfig::default().validate().is_ok());
        let c: TrackerConfig = section_from_str("[tracker]\ngate_chi2 = 7.81\n", "tracker", "t").unwrap();
        assert_eq!(c.gate_chi2, 7.81);
        assert_eq!(c.acquire_frames, TrackerConfig::default().acquire_frames);
    }

    #[test]
    fn unknown_keys_and_bad_values_are_refused() {
        let e = section_from_str::<TrackerConfig>("[tracker]\ngate = 3\n", "tracker", "t").unwrap_err();
        assert!(e.to_string().contains("gate"), "{e}");
        let c = TrackerConfig {
            acquire_frames: 0,
            ..TrackerConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().field, "tracker.acquire_frames");
        let c = TrackerConfig {
            meas_std_offset_px: 0.0,
            ..TrackerConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().field, "tracker.meas_std_offset_px");
    }
}
