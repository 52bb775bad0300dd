//! The mixer: body demand → four legs × (hip yaw, nozzle pitch, thrust), and
//! its inverse, leg setpoints → body force and torque.
//!
//! # Geometry (robot frame: x forward, y right, z down)
//! Leg i sits on the sphere's equator at azimuth ψᵢ (from +x toward +y) and
//! radius R: its jet acts at rᵢ = R·(cos ψᵢ, sin ψᵢ, 0). Joint 1, hip yaw α,
//! turns the nozzle about the vertical; joint 2, nozzle pitch β, tilts it in
//! that vertical plane. The force the jet exerts on the body is
//!
//! Fᵢ = T · (−cos β·cos(ψᵢ+α), −cos β·sin(ψᵢ+α), sin β)
//!
//! so at α = β = 0 the nozzle points straight out from the sphere and pushes
//! the body radially inward; β = 180° points it back over the leg and pushes
//! outward; β = 90° pushes the body down. Torque about the centre: rᵢ × Fᵢ.
//!
//! # Mixing
//! 1. Demand → planar wrench, a proportional map (linearised drag):
//!    Fx = `surge_n_per_mps`·surge, Fy = `sway_n_per_mps`·sway,
//!    Mz = `yaw_nm_per_radps`·yaw_rate.
//! 2. Allocation: the eight horizontal force components f = (f₁ₓ, f₁ᵧ, …)
//!    satisfy w = B f (Fx = Σfᵢₓ, Fy = Σfᵢᵧ, Mz = Σ rᵢₓfᵢᵧ − rᵢᵧfᵢₓ); the
//!    least-norm solution f = Bᵀ(BBᵀ)⁻¹ w is used. If any |fᵢ| exceeds
//!    `max_thrust_n`, the whole wrench is scaled down uniformly by
//!    s = max_thrust / max|fᵢ| so its direction (the ratio of Fx, Fy, Mz) is
//!    kept and the most loaded jet runs at full thrust.
//! 3. Each fᵢ becomes joint angles and thrust: two candidates give its
//!    direction φ exactly, (α = φ − ψᵢ − π, β = 0) and (α = φ − ψᵢ, β = 180°),
//!    α wrapped to (−180°, 180°]; each candidate's joints are clamped to their
//!    limits, its thrust is the projection of fᵢ on the resulting horizontal
//!    direction, clamped to [0, max_thrust]; the candidate whose horizontal
//!    force is closer to fᵢ wins, ties to β = 0. With the default limits
//!    (α ∈ ±90°, β ∈ [0°, 180°]) every direction is reachable exactly, so the
//!    delivered wrench is s·w. A zero fᵢ gives the neutral setpoint (joints at
//!    0 clamped to their limits, thrust 0).
//!
//! Depth is held by something else: planar setpoints use β ∈ {0, 180°}, which
//! has no vertical component, unless joint limits force another pitch.

use nalgebra::{Matrix3, SMatrix, Vector3};
use pipetrack_common::config::InvalidConfig;
use pipetrack_common::{BodyDemand, LegSetpoint, LEG_COUNT};
use serde::{Deserialize, Serialize};

/// Leg geometry, jet limits and the demand-to-wrench constants: the
/// `[motion.mixer]` section.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MixerConfig {
    /// Azimuth of each leg on the equator, degrees from forward toward the
    /// right. Default [45, 135, 225, 315].
    pub leg_azimuths_deg: [f64; LEG_COUNT],
    /// Distance of each jet from the sphere's vertical axis, metres. Default 0.22.
    pub leg_radius_m: f64,
    /// Hip yaw joint range [min, max], degrees. Default [−90, 90].
    pub hip_yaw_limits_deg: [f64; 2],
    /// Nozzle pitch joint range [min, max], degrees. Default [0, 180].
    pub nozzle_pitch_limits_deg: [f64; 2],
    /// Maximum thrust of one jet, newtons. Default 2.0.
    pub max_thrust_n: f64,
    /// Surge force per m/s of demanded surge, N/(m/s). Default 7.0 (the
    /// 350 mm sphere's drag, linearised at 0.3 m/s).
    pub surge_n_per_mps: f64,
    /// Sway force per m/s of demanded sway, N/(m/s). Default 7.0.
    pub sway_n_per_mps: f64,
    /// Yaw moment per rad/s of demanded yaw rate, N·m/(rad/s). Default 0.6.
    pub yaw_nm_per_radps: f64,
}

impl Default for MixerConfig {
    fn default() -> Self {
        MixerConfig {
            leg_azimuths_deg: [45.0, 135.0, 225.0, 315.0],
            leg_radius_m: 0.22,
            hip_yaw_limits_deg: [-90.0, 90.0],
            nozzle_pitch_limits_deg: [0.0, 180.0],
            max_thrust_n: 2.0,
            surge_n_per_mps: 7.0,
            sway_n_per_mps: 7.0,
            yaw_nm_per_radps: 0.6,
        }
    }
}

/// Force and moment in the horizontal plane, robot frame.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlanarWrench {
    /// Forward force, N.
    pub fx_n: f64,
    /// Rightward force, N.
    pub fy_n: f64,
    /// Yaw moment, N·m, + turning right.
    pub mz_nm: f64,
}

impl PlanarWrench {
    /// The wrench times `s`.
    pub fn scaled(self, s: f64) -> Self {
        PlanarWrench {
            fx_n: self.fx_n * s,
            fy_n: self.fy_n * s,
            mz_nm: self.mz_nm * s,
        }
    }
}

/// Full force and torque on the body, robot frame (x forward, y right, z down).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Wrench {
    /// Force [Fx, Fy, Fz], N.
    pub force_n: [f64; 3],
    /// Torque about the sphere's centre [Mx, My, Mz], N·m.
    pub torque_nm: [f64; 3],
}

impl Wrench {
    /// The horizontal part (Fx, Fy, Mz).
    pub fn planar(&self) -> PlanarWrench {
        PlanarWrench {
            fx_n: self.force_n[0],
            fy_n: self.force_n[1],
            mz_nm: self.torque_nm[2],
        }
    }
}

/// What [`Mixer::mix`] produced.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct MixOutput {
    /// Per-leg setpoints, in the configured leg order.
    pub legs: [LegSetpoint; LEG_COUNT],
    /// The wrench the demand asked for.
    pub demanded: PlanarWrench,
    /// The uniform scale applied to fit the thrust limit, (0, 1]; 1 when it fit.
    pub scale: f64,
    /// Whether the legs fall short of the demanded wrench: scale < 1, or a
    /// joint limit kept a jet off its direction.
    pub saturated: bool,
}

/// The mixer for one leg geometry.
#[derive(Clone, Debug)]
pub struct Mixer {
    cfg: MixerConfig,
    /// Jet positions (x, y), metres.
    pos: [(f64, f64); LEG_COUNT],
    /// Azimuths, radians.
    psi: [f64; LEG_COUNT],
    /// Least-norm allocation Bᵀ(BBᵀ)⁻¹: wrench → 8 force components.
    pinv: SMatrix<f64, 8, 3>,
    hip: [f64; 2],
    pitch: [f64; 2],
}

fn wrap_pi(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let w = (a + PI).rem_euclid(TAU) - PI; // [−π, π)
    if w <= -PI {
        w + TAU
    } else {
        w
    }
}

impl Mixer {
    /// A mixer for `cfg`.
    ///
    /// Errors: non-finite azimuths; radius, max thrust or a demand constant
    /// not > 0; a joint range with min > max; or a geometry whose allocation
    /// matrix BBᵀ is singular (all jets at one point).
    pub fn new(cfg: MixerConfig) -> Result<Self, InvalidConfig> {
        if cfg.leg_azimuths_deg.iter().any(|a| !a.is_finite()) {
            return Err(InvalidConfig::new("motion.mixer.leg_azimuths_deg", "must be finite"));
        }
        for (name, v) in [
            ("motion.mixer.leg_radius_m", cfg.leg_radius_m),
            ("motion.mixer.max_thrust_n", cfg.max_thrust_n),
            ("motion.mixer.surge_n_per_mps", cfg.surge_n_per_mps),
            ("motion.mixer.sway_n_per_mps", cfg.sway_n_per_mps),
            ("motion.mixer.yaw_nm_per_radps", cfg.yaw_nm_per_radps),
        ] {
            if !(v > 0.0 && v.is_finite()) {
                return Err(InvalidConfig::new(name, format!("must be finite and > 0, got {v}")));
            }
        }
        for (name, l) in [
            ("motion.mixer.hip_yaw_limits_deg", cfg.hip_yaw_limits_deg),
            ("motion.mixer.nozzle_pitch_limits_deg", cfg.nozzle_pitch_limits_deg),
        ] {
            if !(l[0].is_finite() && l[1].is_finite() && l[0] <= l[1]) {
                return Err(InvalidConfig::new(name, "must be finite with min ≤ max"));
            }
        }
        let psi = cfg.leg_azimuths_deg.map(f64::to_radians);
        let pos = psi.map(|p| (cfg.leg_radius_m * p.cos(), cfg.leg_radius_m * p.sin()));
        let mut b = SMatrix::<f64, 3, 8>::zeros();
        for (i, &(x, y)) in pos.iter().enumerate() {
            b[(0, 2 * i)] = 1.0;
            b[(1, 2 * i + 1)] = 1.0;
            b[(2, 2 * i)] = -y;
            b[(2, 2 * i + 1)] = x;
        }
        let bbt: Matrix3<f64> = b * b.transpose();
        let inv = bbt
            .try_inverse()
            .filter(|m| m.iter().all(|v| v.is_finite()))
            .ok_or_else(|| InvalidConfig::new("motion.mixer.leg_azimuths_deg", "legs cannot produce every wrench"))?;
        let pinv = b.transpose() * inv;
        Ok(Mixer {
            hip: cfg.hip_yaw_limits_deg.map(f64::to_radians),
            pitch: cfg.nozzle_pitch_limits_deg.map(f64::to_radians),
            cfg,
            pos,
            psi,
            pinv,
        })
    }

    /// The settings.
    pub fn config(&self) -> &MixerConfig {
        &self.cfg
    }

    /// The planar wrench a body demand asks for (rule 1 of the module docs).
    pub fn wrench_for(&self, d: &BodyDemand) -> PlanarWrench {
        PlanarWrench {
            fx_n: self.cfg.surge_n_per_mps * d.surge_mps as f64,
            fy_n: self.cfg.sway_n_per_mps * d.sway_mps as f64,
            mz_nm: self.cfg.yaw_nm_per_radps * d.yaw_rate_rps as f64,
        }
    }

    /// All jets off, joints at 0 (clamped to their limits).
    pub fn neutral(&self) -> [LegSetpoint; LEG_COUNT] {
        [LegSetpoint {
            hip_yaw_rad: 0.0f64.clamp(self.hip[0], self.hip[1]) as f32,
            nozzle_pitch_rad: 0.0f64.clamp(self.pitch[0], self.pitch[1]) as f32,
            thrust_n: 0.0,
        }; LEG_COUNT]
    }

    /// Mixes a body demand into leg setpoints (rules 1–3 of the module docs).
    pub fn mix(&self, d: &BodyDemand) -> MixOutput {
        self.allocate(&self.wrench_for(d))
    }

    /// Allocates a planar wrench to the legs (rules 2–3 of the module docs).
    /// Non-finite wrench components give the neutral setpoint with scale 0.
    pub fn allocate(&self, w: &PlanarWrench) -> MixOutput {
        if !(w.fx_n.is_finite() && w.fy_n.is_finite() && w.mz_nm.is_finite()) {
            return MixOutput {
                legs: self.neutral(),
                demanded: *w,
                scale: 0.0,
                saturated: true,
            };
        }
        let f = self.pinv * Vector3::new(w.fx_n, w.fy_n, w.mz_nm);
        let mut max_sq = 0.0f64;
        for i in 0..LEG_COUNT {
            max_sq = max_sq.max(f[2 * i] * f[2 * i] + f[2 * i + 1] * f[2 * i + 1]);
        }
        let max = max_sq.sqrt();
        let scale = if max > self.cfg.max_thrust_n {
            self.cfg.max_thrust_n / max
        } else {
            1.0
        };
        let mut legs = [LegSetpoint::default(); LEG_COUNT];
        let mut off_direction = false;
        for (i, leg) in legs.iter_mut().enumerate() {
            let (fx, fy) = (f[2 * i] * scale, f[2 * i + 1] * scale);
            let (sp, err) = self.leg_for_force(i, fx, fy);
            *leg = sp;
            off_direction |= err > 1e-9 * (1.0 + fx.hypot(fy));
        }
        MixOutput {
            legs,
            demanded: *w,
            scale,
            saturated: scale < 1.0 || off_direction,
        }
    }

    /// Joint angles and thrust for leg `i` to push the body with horizontal
    /// force (fx, fy) (rule 3), and the size of the horizontal force error.
    fn leg_for_force(&self, i: usize, fx: f64, fy: f64) -> (LegSetpoint, f64) {
        let mag = fx.hypot(fy);
        if mag < 1e-12 {
            return (self.neutral()[i], mag);
        }
        let phi = fy.atan2(fx);
        let psi = self.psi[i];
        let candidates = [
            (wrap_pi(phi - psi - std::f64::consts::PI), 0.0),
            (wrap_pi(phi - psi), std::f64::consts::PI),
        ];
        let mut best = (LegSetpoint::default(), f64::INFINITY);
        for (alpha, beta) in candidates {
            let a = alpha.clamp(self.hip[0], self.hip[1]);
            let b = beta.clamp(self.pitch[0], self.pitch[1]);
            let cb = b.cos();
            let (ux, uy) = (-cb * (psi + a).cos(), -cb * (psi + a).sin());
            let n2 = ux * ux + uy * uy;
            let t = if n2 > 1e-12 {
                ((fx * ux + fy * uy) / n2).clamp(0.0, self.cfg.max_thrust_n)
            } else {
                0.0
            };
            let err = (fx - t * ux).hypot(fy - t * uy);
            if err < best.1 - 1e-12 {
                best = (
                    LegSetpoint {
                        hip_yaw_rad: a as f32,
                        nozzle_pitch_rad: b as f32,
                        thrust_n: t as f32,
                    },
                    err,
                );
            }
        }
        best
    }

    /// Force and torque on the body from the legs' setpoints (the module
    /// docs' jet model), for the simulator. Setpoints are used as given,
    /// without clamping to limits.
    pub fn inverse(&self, legs: &[LegSetpoint; LEG_COUNT]) -> Wrench {
        let (mut f, mut m) = ([0.0f64; 3], [0.0f64; 3]);
        for (i, leg) in legs.iter().enumerate() {
            let (a, b, t) = (leg.hip_yaw_rad as f64, leg.nozzle_pitch_rad as f64, leg.thrust_n as f64);
            let dir = self.psi[i] + a;
            let fi = [-t * b.cos() * dir.cos(), -t * b.cos() * dir.sin(), t * b.sin()];
            let (x, y) = self.pos[i];
            // r × F with r = (x, y, 0).
            let mi = [y * fi[2], -x * fi[2], x * fi[1] - y * fi[0]];
            for k in 0..3 {
                f[k] += fi[k];
                m[k] += mi[k];
            }
        }
        Wrench {
            force_n: f,
            torque_nm: m,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn mixer() -> Mixer {
        Mixer::new(MixerConfig::default()).unwrap()
    }

    fn demand(s: f64, w: f64, r: f64) -> BodyDemand {
        BodyDemand {
            surge_mps: s as f32,
            sway_mps: w as f32,
            yaw_rate_rps: r as f32,
        }
    }

    fn close(a: PlanarWrench, b: PlanarWrench, tol: f64) -> bool {
        (a.fx_n - b.fx_n).abs() < tol && (a.fy_n - b.fy_n).abs() < tol && (a.mz_nm - b.mz_nm).abs() < tol
    }

    #[test]
    fn pure_surge_uses_all_legs_evenly() {
        let m = mixer();
        let out = m.mix(&demand(0.2, 0.0, 0.0));
        assert!(!out.saturated && out.scale == 1.0);
        for leg in &out.legs {
            assert!((leg.thrust_n - 1.4 / 4.0).abs() < 1e-5);
            assert!(leg.nozzle_pitch_rad == 0.0 || (leg.nozzle_pitch_rad as f64 - std::f64::consts::PI).abs() < 1e-6);
        }
        // Rear legs (135°, 225°) push inward-forward with the nozzle straight out.
        assert!(out.legs[1].hip_yaw_rad.abs() < 0.8 && out.legs[1].nozzle_pitch_rad == 0.0);
        let w = m.inverse(&out.legs);
        assert!(close(w.planar(), out.demanded, 1e-5));
        assert!(w.force_n[2].abs() < 1e-5 && w.torque_nm[0].abs() < 1e-5 && w.torque_nm[1].abs() < 1e-5);
    }

    #[test]
    fn pure_yaw_gives_only_moment() {
        let m = mixer();
        let out = m.mix(&demand(0.0, 0.0, 0.5));
        let w = m.inverse(&out.legs).planar();
        assert!(w.fx_n.abs() < 1e-5 && w.fy_n.abs() < 1e-5);
        assert!((w.mz_nm - 0.3).abs() < 1e-5);
        // Each jet pushes tangentially with Mz / (4R).
        for leg in &out.legs {
            assert!((leg.thrust_n as f64 - 0.3 / (4.0 * 0.22)).abs() < 1e-5);
        }
    }

    #[test]
    fn inverse_matches_hand_computation() {
        let m = mixer();
        let mut legs = m.neutral();
        // Leg 0 at 45°: α = 0, β = 0, 1 N pushes toward 225° at (R/√2, R/√2).
        legs[0].thrust_n = 1.0;
        let w = m.inverse(&legs);
        let h = std::f64::consts::FRAC_1_SQRT_2;
        assert!((w.force_n[0] + h).abs() < 1e-6 && (w.force_n[1] + h).abs() < 1e-6);
        assert!(w.torque_nm[2].abs() < 1e-6); // radial: no moment
                                              // Pitched 90°: straight down, moments about x and y.
        legs[0].nozzle_pitch_rad = std::f32::consts::FRAC_PI_2;
        let w = m.inverse(&legs);
        assert!((w.force_n[2] - 1.0).abs() < 1e-6);
        assert!((w.torque_nm[0] - 0.22 * h).abs() < 1e-6);
        assert!((w.torque_nm[1] + 0.22 * h).abs() < 1e-6);
    }

    #[test]
    fn saturation_scales_uniformly() {
        let m = mixer();
        let out = m.mix(&demand(3.0, 0.0, 4.0));
        assert!(out.saturated && out.scale < 1.0);
        let max = out.legs.iter().map(|l| l.thrust_n).fold(0.0f32, f32::max);
        assert!((max - 2.0).abs() < 1e-5);
        let w = m.inverse(&out.legs).planar();
        assert!(close(w, out.demanded.scaled(out.scale), 1e-5));
    }

    #[test]
    fn narrow_joint_limits_report_saturation() {
        let m = Mixer::new(MixerConfig {
            hip_yaw_limits_deg: [-20.0, 20.0],
            nozzle_pitch_limits_deg: [0.0, 0.0],
            ..MixerConfig::default()
        })
        .unwrap();
        // Pure sway cannot be made exactly with jets that only push inward ±20°.
        let out = m.mix(&demand(0.0, 0.1, 0.0));
        assert!(out.saturated);
        for leg in &out.legs {
            assert!(leg.hip_yaw_rad.abs() <= 20f32.to_radians() + 1e-6);
            assert_eq!(leg.nozzle_pitch_rad, 0.0);
            assert!(leg.thrust_n >= 0.0);
        }
    }

    #[test]
    fn degenerate_geometry_is_refused() {
        let e = Mixer::new(MixerConfig {
            leg_radius_m: 0.0,
            ..MixerConfig::default()
        })
        .unwrap_err();
        assert_eq!(e.field, "motion.mixer.leg_radius_m");
    }

    #[test]
    fn wrap_is_half_open() {
        use std::f64::consts::PI;
        assert!((wrap_pi(3.0 * PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(-PI) - PI).abs() < 1e-12);
        assert!((wrap_pi(0.5) - 0.5).abs() < 1e-12);
    }
}
