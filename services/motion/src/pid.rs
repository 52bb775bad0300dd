//! PID with anti-windup, filtered derivative on the measurement, and output
//! and rate limits.

use pipetrack_common::config::InvalidConfig;
use serde::{Deserialize, Serialize};

/// Gains and limits of one PID loop. Unknown keys are rejected. Deserialised
/// on its own, missing keys take [`PidConfig::default`]; inside
/// `MotionConfig`, missing keys keep that loop's own defaults.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PidConfig {
    /// Proportional gain (output units per error unit).
    pub kp: f64,
    /// Integral gain (output units per error unit-second).
    pub ki: f64,
    /// Derivative gain (output units per error unit per second), applied to
    /// the negated, filtered rate of the measurement.
    pub kd: f64,
    /// Time constant of the first-order low-pass on the derivative, seconds
    /// (0 = unfiltered).
    pub derivative_tau_s: f64,
    /// The output is clamped to [−limit, limit].
    pub output_limit: f64,
    /// The output changes by at most this much per second (0 = no rate limit).
    pub rate_limit: f64,
}

impl Default for PidConfig {
    fn default() -> Self {
        PidConfig {
            kp: 1.0,
            ki: 0.0,
            kd: 0.0,
            derivative_tau_s: 0.1,
            output_limit: 1.0,
            rate_limit: 0.0,
        }
    }
}

impl PidConfig {
    /// Checks gains, time constant and rate limit are finite and ≥ 0, and the
    /// output limit finite and > 0. `name` prefixes the field in the error
    /// (e.g. `motion.heading_pid`).
    pub fn validate(&self, name: &'static str) -> Result<(), InvalidConfig> {
        for (field, v) in [
            ("kp", self.kp),
            ("ki", self.ki),
            ("kd", self.kd),
            ("derivative_tau_s", self.derivative_tau_s),
            ("rate_limit", self.rate_limit),
        ] {
            if !(v >= 0.0 && v.is_finite()) {
                return Err(InvalidConfig::new(
                    name,
                    format!("{field} must be finite and ≥ 0, got {v}"),
                ));
            }
        }
        if !(self.output_limit > 0.0 && self.output_limit.is_finite()) {
            return Err(InvalidConfig::new(name, "output_limit must be finite and > 0"));
        }
        Ok(())
    }
}

/// A PID controller.
///
/// # Rules of [`Pid::update`]
/// With error e = setpoint − measurement and step Δt:
/// - P = kp·e.
/// - D = kd·d̂, where d̂ is the low-passed negated measurement rate:
///   d̂ ← d̂ + Δt/(τ+Δt)·(−(m − m_prev)/Δt − d̂). On the first sample after a
///   reset there is no m_prev and d̂ = 0, so neither a setpoint step nor the
///   first measurement kicks the output.
/// - I: the candidate integral I + ki·e·Δt, clamped to ±output_limit.
/// - The allowed output range is [−limit, limit] intersected with
///   [u_prev − rate·Δt, u_prev + rate·Δt] (when a rate limit is set).
/// - Anti-windup (conditional integration): if P + I_candidate + D lies above
///   the range while e > 0, or below it while e < 0, the integral keeps its
///   old value; otherwise it takes the candidate.
/// - The output is P + I + D clamped to the allowed range.
///
/// A Δt that is ≤ 0 or not finite changes nothing and returns the previous output.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pid {
    cfg: PidConfig,
    integral: f64,
    prev_measurement: Option<f64>,
    d_filtered: f64,
    output: f64,
}

impl Pid {
    /// A controller with settings `cfg`, output 0, no history.
    pub fn new(cfg: PidConfig) -> Self {
        Pid {
            cfg,
            integral: 0.0,
            prev_measurement: None,
            d_filtered: 0.0,
            output: 0.0,
        }
    }

    /// The settings.
    pub fn config(&self) -> &PidConfig {
        &self.cfg
    }

    /// The last output.
    pub fn output(&self) -> f64 {
        self.output
    }

    /// The integral term's current value (output units).
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// Clears integral, derivative history and output.
    pub fn reset(&mut self) {
        *self = Pid::new(self.cfg);
    }

    /// Clears integral and derivative history but keeps `output` as the
    /// starting point of the rate limit (bumpless switch of inputs).
    /// `output` is clamped to the output limit.
    pub fn restart_from(&mut self, output: f64) {
        self.reset();
        self.output = output.clamp(-self.cfg.output_limit, self.cfg.output_limit);
    }

    /// One control step; see the type's rules. Returns the new output.
    pub fn update(&mut self, setpoint: f64, measurement: f64, dt: f64) -> f64 {
        if !(dt > 0.0 && dt.is_finite()) {
            return self.output;
        }
        let c = &self.cfg;
        let e = setpoint - measurement;
        if let Some(prev) = self.prev_measurement {
            let raw = -(measurement - prev) / dt;
            let alpha = dt / (c.derivative_tau_s + dt);
            self.d_filtered += alpha * (raw - self.d_filtered);
        }
        self.prev_measurement = Some(measurement);

        let p = c.kp * e;
        let d = c.kd * self.d_filtered;
        let i_try = (self.integral + c.ki * e * dt).clamp(-c.output_limit, c.output_limit);

        let (mut lo, mut hi) = (-c.output_limit, c.output_limit);
        if c.rate_limit > 0.0 {
            lo = lo.max(self.output - c.rate_limit * dt);
            hi = hi.min(self.output + c.rate_limit * dt);
        }
        let u_try = p + i_try + d;
        let winding = (u_try > hi && e > 0.0) || (u_try < lo && e < 0.0);
        if !winding {
            self.integral = i_try;
        }
        self.output = (p + self.integral + d).clamp(lo, hi);
        self.output
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> PidConfig {
        PidConfig {
            kp: 2.0,
            ki: 1.0,
            kd: 0.2,
            derivative_tau_s: 0.05,
            output_limit: 0.5,
            rate_limit: 2.0,
        }
    }

    /// Integrator plant y' = u, setpoint step 0 → 1.
    #[test]
    fn step_response_respects_limits_and_settles() {
        let mut pid = Pid::new(cfg());
        let dt = 0.01;
        let (mut y, mut prev_u, mut peak) = (0.0f64, 0.0f64, 0.0f64);
        for k in 0..1000 {
            let u = pid.update(1.0, y, dt);
            assert!(u.abs() <= 0.5 + 1e-12, "output limit broken at {k}: {u}");
            assert!((u - prev_u).abs() <= 2.0 * dt + 1e-12, "rate limit broken at {k}");
            prev_u = u;
            y += u * dt;
            peak = peak.max(y);
        }
        assert!((y - 1.0).abs() < 0.01, "did not settle: {y}");
        assert!(peak < 1.1, "overshoot {peak}");
    }

    #[test]
    fn no_windup_while_saturated() {
        let mut pid = Pid::new(cfg());
        let dt = 0.01;
        // Plant stuck for 20 s: the error stays 1 and the output saturates.
        for _ in 0..2000 {
            pid.update(1.0, 0.0, dt);
        }
        assert_eq!(pid.output(), 0.5);
        // Without anti-windup the integral would be ki·e·t = 20.
        assert!(pid.integral() <= 0.5, "integral wound up to {}", pid.integral());
        // Released: the integrator plant rises; overshoot stays small.
        let (mut y, mut peak) = (0.0f64, 0.0f64);
        for _ in 0..1500 {
            let u = pid.update(1.0, y, dt);
            y += u * dt;
            peak = peak.max(y);
        }
        assert!(peak < 1.15, "overshoot after saturation {peak}");
        assert!((y - 1.0).abs() < 0.02);
    }

    #[test]
    fn setpoint_steps_do_not_kick_the_derivative() {
        let mut pid = Pid::new(PidConfig {
            kp: 1.0,
            ki: 0.0,
            kd: 100.0,
            derivative_tau_s: 0.0,
            output_limit: 1000.0,
            rate_limit: 0.0,
        });
        assert_eq!(pid.update(0.0, 0.0, 0.01), 0.0);
        // Setpoint jumps, measurement steady: only P responds.
        assert!((pid.update(3.0, 0.0, 0.01) - 3.0).abs() < 1e-12);
        // Measurement moves by 0.01 in 0.01 s: D = −kd · 1 = −100.
        assert!((pid.update(3.0, 0.01, 0.01) - (2.99 - 100.0)).abs() < 1e-9);
    }

    #[test]
    fn derivative_is_low_passed() {
        let mut pid = Pid::new(PidConfig {
            kp: 0.0,
            ki: 0.0,
            kd: 1.0,
            derivative_tau_s: 0.09,
            output_limit: 1000.0,
            rate_limit: 0.0,
        });
        pid.update(0.0, 0.0, 0.01);
        // A measurement step of 1 in 0.01 s: raw rate −100, filtered by
        // Δt/(τ+Δt) = 0.1 → −10.
        assert!((pid.update(0.0, 1.0, 0.01) + 10.0).abs() < 1e-9);
        // Then the raw rate is 0 and the filter decays by 0.9 per step.
        assert!((pid.update(0.0, 1.0, 0.01) + 9.0).abs() < 1e-9);
    }

    #[test]
    fn rate_limit_ramps_and_bad_steps_change_nothing() {
        let mut pid = Pid::new(PidConfig {
            kp: 10.0,
            output_limit: 5.0,
            rate_limit: 1.0,
            ..PidConfig::default()
        });
        assert!((pid.update(1.0, 0.0, 0.1) - 0.1).abs() < 1e-12);
        assert!((pid.update(1.0, 0.0, 0.1) - 0.2).abs() < 1e-12);
        assert_eq!(pid.update(1.0, 0.0, 0.0), pid.output());
        assert_eq!(pid.update(1.0, 0.0, f64::NAN), pid.output());
        pid.restart_from(7.0);
        assert_eq!(pid.output(), 5.0);
        assert_eq!(pid.integral(), 0.0);
    }

    #[test]
    fn validation() {
        assert!(cfg().validate("p").is_ok());
        let bad = PidConfig {
            output_limit: 0.0,
            ..cfg()
        };
        assert!(bad.validate("p").is_err());
    }
}
