//! The motion stage's configuration: the `[motion]` section (with nested
//! `[motion.heading_pid]`, `[motion.cross_track_pid]` and `[motion.mixer]`).
//! The camera model is its own `[camera]` section
//! ([`CameraModel`](pipetrack_common::CameraModel)), shared with the simulator.

use pipetrack_common::config::InvalidConfig;
use serde::{Deserialize, Serialize};

use crate::mixer::MixerConfig;
use crate::pid::PidConfig;

/// Motion settings. Every field has a default (see [`MotionConfig::default`]);
/// unknown keys are rejected.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotionConfig {
    /// Look-ahead distance along the pipe, metres: the yaw loop steers at the
    /// point this far along the pipe from the point nearest the robot, which
    /// combines heading and cross-track error as heading + atan(cross / L).
    /// Default 0.6.
    pub lookahead_m: f64,
    /// Yaw-rate loop: look-ahead bearing (rad) → yaw rate (rad/s). Default
    /// kp 1.2, ki 0.2, kd 0.05, τ 0.1 s, limit 0.8 rad/s, rate 3 rad/s²; keys
    /// missing from a `[motion.heading_pid]` table keep these values.
    #[serde(deserialize_with = "heading_pid")]
    pub heading_pid: PidConfig,
    /// Sway loop: cross-track error (m) → sway speed (m/s). Default kp 0.6,
    /// ki 0.05, kd 0.05, τ 0.1 s, limit 0.15 m/s, rate 0.5 m/s²; keys missing
    /// from a `[motion.cross_track_pid]` table keep these values.
    #[serde(deserialize_with = "cross_track_pid")]
    pub cross_track_pid: PidConfig,
    /// Forward speed while following, m/s, reduced by cos(bearing) (0 when the
    /// look-ahead point is abeam or behind). Default 0.25.
    pub follow_surge_mps: f64,
    /// Forward speed in hold, m/s. Default 0.08.
    pub hold_surge_mps: f64,
    /// Forward speed while searching, m/s. Default 0.0.
    pub search_surge_mps: f64,
    /// Follow keeps steering on the tracker's prediction while the track has
    /// been coasting for at most this long, seconds; then hold. Default 0.25.
    pub coast_grace_s: f64,
    /// Time in hold before searching, seconds. Default 1.5.
    pub hold_s: f64,
    /// Time searching before giving up (stop), seconds. Default 20.
    pub search_s: f64,
    /// Search for the pipe from the first frame when it is not in view
    /// (a mission that starts beside the pipe) instead of waiting in Stop.
    /// Default false: on the robot a stage start never moves the legs on
    /// its own.
    pub search_at_start: bool,
    /// Yaw rate of the search sweep, degrees per second. Default 25.
    pub search_yaw_rate_dps: f64,
    /// First sweep: turn this far toward the side the pipe was last seen, degrees. Default 30.
    pub search_initial_amplitude_deg: f64,
    /// Each reversal widens the sweep by this much, degrees. Default 30.
    pub search_widen_deg: f64,
    /// The sweep never turns further than this from where the search began, degrees. Default 180.
    pub search_max_amplitude_deg: f64,
    /// Slew limit on the surge demand, m/s². Default 0.5.
    pub surge_accel_mps2: f64,
    /// Slew limit on the sway demand, m/s². Default 0.5.
    pub sway_accel_mps2: f64,
    /// Slew limit on the yaw-rate demand, rad/s². Default 3.0.
    pub yaw_accel_rps2: f64,
    /// Longest frame interval the loops integrate over, seconds; longer gaps
    /// count as this. Default 0.2.
    pub max_dt_s: f64,
    /// Leg geometry and jets.
    pub mixer: MixerConfig,
}

const DEFAULT_HEADING_PID: PidConfig = PidConfig {
    kp: 1.2,
    ki: 0.2,
    kd: 0.05,
    derivative_tau_s: 0.1,
    output_limit: 0.8,
    rate_limit: 3.0,
};

const DEFAULT_CROSS_TRACK_PID: PidConfig = PidConfig {
    kp: 0.6,
    ki: 0.05,
    kd: 0.05,
    derivative_tau_s: 0.1,
    output_limit: 0.15,
    rate_limit: 0.5,
};

/// A PID table in which every key is optional; absent keys keep a base value.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct PidPatch {
    kp: Option<f64>,
    ki: Option<f64>,
    kd: Option<f64>,
    derivative_tau_s: Option<f64>,
    output_limit: Option<f64>,
    rate_limit: Option<f64>,
}

impl PidPatch {
    fn over(self, base: PidConfig) -> PidConfig {
        PidConfig {
            kp: self.kp.unwrap_or(base.kp),
            ki: self.ki.unwrap_or(base.ki),
            kd: self.kd.unwrap_or(base.kd),
            derivative_tau_s: self.derivative_tau_s.unwrap_or(base.derivative_tau_s),
            output_limit: self.output_limit.unwrap_or(base.output_limit),
            rate_limit: self.rate_limit.unwrap_or(base.rate_limit),
        }
    }
}

fn heading_pid<'de, D: serde::Deserializer<'de>>(d: D) -> Result<PidConfig, D::Error> {
    Ok(PidPatch::deserialize(d)?.over(DEFAULT_HEADING_PID))
}

fn cross_track_pid<'de, D: serde::Deserializer<'de>>(d: D) -> Result<PidConfig, D::Error> {
    Ok(PidPatch::deserialize(d)?.over(DEFAULT_CROSS_TRACK_PID))
}

impl Default for MotionConfig {
    fn default() -> Self {
        MotionConfig {
            lookahead_m: 0.6,
            heading_pid: DEFAULT_HEADING_PID,
            cross_track_pid: DEFAULT_CROSS_TRACK_PID,
            follow_surge_mps: 0.25,
            hold_surge_mps: 0.08,
            search_surge_mps: 0.0,
            coast_grace_s: 0.25,
            hold_s: 1.5,
            search_s: 20.0,
            search_at_start: false,
            search_yaw_rate_dps: 25.0,
            search_initial_amplitude_deg: 30.0,
            search_widen_deg: 30.0,
            search_max_amplitude_deg: 180.0,
            surge_accel_mps2: 0.5,
            sway_accel_mps2: 0.5,
            yaw_accel_rps2: 3.0,
            max_dt_s: 0.2,
            mixer: MixerConfig::default(),
        }
    }
}

impl MotionConfig {
    /// Checks the values are usable: look-ahead, search yaw rate and
    /// amplitudes, slew limits and `max_dt_s` finite and > 0; speeds, timings
    /// and widening finite and ≥ 0; the PID settings
    /// ([`PidConfig::validate`]). The mixer is checked by `Mixer::new`.
    /// Returns the first failing field.
    pub fn validate(&self) -> Result<(), InvalidConfig> {
        for (name, v) in [
            ("motion.lookahead_m", self.lookahead_m),
            ("motion.search_yaw_rate_dps", self.search_yaw_rate_dps),
            ("motion.search_initial_amplitude_deg", self.search_initial_amplitude_deg),
            ("motion.search_max_amplitude_deg", self.search_max_amplitude_deg),
            ("motion.surge_accel_mps2", self.surge_accel_mps2),
            ("motion.sway_accel_mps2", self.sway_accel_mps2),
            ("motion.yaw_accel_rps2", self.yaw_accel_rps2),
            ("motion.max_dt_s", self.max_dt_s),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(InvalidConfig::new(name, format!("must be finite and > 0, got {v}")));
            }
        }
        for (name, v) in [
            ("motion.follow_surge_mps", self.follow_surge_mps),
            ("motion.hold_surge_mps", self.hold_surge_mps),
            ("motion.search_surge_mps", self.search_surge_mps),
            ("motion.coast_grace_s", self.coast_grace_s),
            ("motion.hold_s", self.hold_s),
            ("motion.search_s", self.search_s),
            ("motion.search_widen_deg", self.search_widen_deg),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(InvalidConfig::new(name, format!("must be finite and ≥ 0, got {v}")));
            }
        }
        self.heading_pid.validate("motion.heading_pid")?;
        self.cross_track_pid.validate("motion.cross_track_pid")?;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use pipetrack_common::config::section_from_str;

    #[test]
    fn nested_sections_load_with_defaults() {
        let text = "[motion]\nhold_s = 2.0\n[motion.heading_pid]\nkp = 3.0\n[motion.mixer]\nmax_thrust_n = 1.5\n";
        let c: MotionConfig = section_from_str(text, "motion", "t").unwrap();
        assert_eq!(c.hold_s, 2.0);
        assert_eq!(c.heading_pid.kp, 3.0);
        // A partial PID table keeps the loop's own defaults for the rest.
        assert_eq!(c.heading_pid.output_limit, 0.8);
        assert_eq!(c.heading_pid.ki, 0.2);
        assert_eq!(c.cross_track_pid, MotionConfig::default().cross_track_pid);
        assert_eq!(c.mixer.max_thrust_n, 1.5);
        assert_eq!(c.mixer.leg_azimuths_deg, [45.0, 135.0, 225.0, 315.0]);
        assert!(MotionConfig::default().validate().is_ok());
    }

    #[test]
    fn unknown_keys_are_refused() {
        let e = section_from_str::<MotionConfig>("[motion.mixer]\nlegs = 4\n", "motion", "t").unwrap_err();
        assert!(e.to_string().contains("legs"), "{e}");
        let e = section_from_str::<MotionConfig>("[motion.heading_pid]\nkpp = 4\n", "motion", "t").unwrap_err();
        assert!(e.to_string().contains("kpp"), "{e}");
        let c = MotionConfig {
            lookahead_m: 0.0,
            ..MotionConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().field, "motion.lookahead_m");
    }
}
