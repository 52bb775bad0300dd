//! Property tests: the inverse of the mix is the demanded wrench, within saturation.

use pipetrack_common::{BodyDemand, LegSetpoint};
use pipetrack_motion::{Mixer, MixerConfig, PlanarWrench};

/// Deterministic pseudo-random numbers (splitmix64).
struct Rng(u64);

impl Rng {
    fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^= z >> 31;
        lo + (hi - lo) * ((z >> 11) as f64 / (1u64 << 53) as f64)
    }
}

fn rel_close(a: PlanarWrench, b: PlanarWrench, tol: f64) -> bool {
    let scale = 1.0 + b.fx_n.abs() + b.fy_n.abs() + b.mz_nm.abs();
    ((a.fx_n - b.fx_n).abs() + (a.fy_n - b.fy_n).abs() + (a.mz_nm - b.mz_nm).abs()) < tol * scale
}

fn check_within_limits(m: &Mixer, legs: &[LegSetpoint; 4]) {
    let c = m.config();
    for l in legs {
        let (a, b) = (l.hip_yaw_rad as f64, l.nozzle_pitch_rad as f64);
        assert!(a >= c.hip_yaw_limits_deg[0].to_radians() - 1e-6 && a <= c.hip_yaw_limits_deg[1].to_radians() + 1e-6);
        assert!(
            b >= c.nozzle_pitch_limits_deg[0].to_radians() - 1e-6
                && b <= c.nozzle_pitch_limits_deg[1].to_radians() + 1e-6
        );
        assert!(l.thrust_n >= 0.0 && l.thrust_n as f64 <= c.max_thrust_n + 1e-6);
    }
}

#[test]
fn inverse_of_mix_is_the_demanded_wrench_within_saturation() {
    let m = Mixer::new(MixerConfig::default()).unwrap();
    let mut rng = Rng(42);
    let (mut saturated, mut free) = (0, 0);
    for _ in 0..20_000 {
        let d = BodyDemand {
            surge_mps: rng.uniform(-1.2, 1.2) as f32,
            sway_mps: rng.uniform(-1.2, 1.2) as f32,
            yaw_rate_rps: rng.uniform(-6.0, 6.0) as f32,
        };
        let out = m.mix(&d);
        let want = m.wrench_for(&d);
        assert_eq!(out.demanded, want);
        check_within_limits(&m, &out.legs);
        let got = m.inverse(&out.legs);
        // Planar setpoints: no vertical force, no roll or pitch moment.
        assert!(got.force_n[2].abs() < 1e-5 && got.torque_nm[0].abs() < 1e-5 && got.torque_nm[1].abs() < 1e-5);
        let got = got.planar();
        assert!(out.scale > 0.0 && out.scale <= 1.0);
        if out.scale < 1.0 {
            saturated += 1;
            assert!(out.saturated);
            // Direction preserved: the delivered wrench is the demand scaled
            // down, and the most loaded jet is at full thrust.
            assert!(
                rel_close(got, want.scaled(out.scale), 1e-5),
                "{got:?} vs {want:?}×{}",
                out.scale
            );
            let max = out.legs.iter().map(|l| l.thrust_n as f64).fold(0.0, f64::max);
            assert!((max - m.config().max_thrust_n).abs() < 1e-5);
        } else {
            free += 1;
            assert!(!out.saturated);
            assert!(rel_close(got, want, 1e-5), "{got:?} vs {want:?}");
        }
    }
    // Both regimes were exercised.
    assert!(saturated > 1000 && free > 1000, "{saturated} saturated, {free} free");
}

#[test]
fn inverse_of_mix_holds_for_other_geometries() {
    let mut rng = Rng(7);
    for _ in 0..50 {
        let base = rng.uniform(0.0, 90.0);
        let cfg = MixerConfig {
            // Uneven spacing and another radius.
            leg_azimuths_deg: [
                base,
                base + rng.uniform(60.0, 120.0),
                base + 180.0 + rng.uniform(-20.0, 20.0),
                base + 270.0 + rng.uniform(-20.0, 20.0),
            ],
            leg_radius_m: rng.uniform(0.1, 0.4),
            max_thrust_n: rng.uniform(0.5, 5.0),
            ..MixerConfig::default()
        };
        let m = Mixer::new(cfg).unwrap();
        for _ in 0..200 {
            let w = PlanarWrench {
                fx_n: rng.uniform(-8.0, 8.0),
                fy_n: rng.uniform(-8.0, 8.0),
                mz_nm: rng.uniform(-2.0, 2.0),
            };
            let out = m.allocate(&w);
            check_within_limits(&m, &out.legs);
            let got = m.inverse(&out.legs).planar();
            assert!(
                rel_close(got, w.scaled(out.scale), 1e-5),
                "{got:?} vs {w:?}×{}",
                out.scale
            );
        }
    }
}

#[test]
fn limited_joints_stay_in_range_and_never_push_against_the_demand() {
    // With jets that only swing ±45° and never flip, some directions are
    // unreachable: the mixer keeps to its limits and reports saturation, and
    // each jet delivers the projection of its least-norm share fᵢ on a
    // reachable direction, so fᵢ·deliveredᵢ ≥ 0. Summed over the jets that is
    // deliveredᵀ (BBᵀ)⁻¹ demanded ≥ 0, with (BBᵀ)⁻¹ = diag(1/4, 1/4, 1/(4R²))
    // for four evenly spaced legs.
    let m = Mixer::new(MixerConfig {
        hip_yaw_limits_deg: [-45.0, 45.0],
        nozzle_pitch_limits_deg: [0.0, 0.0],
        ..MixerConfig::default()
    })
    .unwrap();
    let mut rng = Rng(99);
    let r2 = m.config().leg_radius_m.powi(2);
    let mut limited = 0;
    for _ in 0..2000 {
        let d = BodyDemand {
            surge_mps: rng.uniform(-0.5, 0.5) as f32,
            sway_mps: rng.uniform(-0.5, 0.5) as f32,
            yaw_rate_rps: rng.uniform(-2.0, 2.0) as f32,
        };
        let out = m.mix(&d);
        check_within_limits(&m, &out.legs);
        let got = m.inverse(&out.legs).planar();
        let want = out.demanded.scaled(out.scale);
        if !out.saturated {
            assert!(rel_close(got, want, 1e-5));
        } else {
            limited += 1;
        }
        let agreement = got.fx_n * want.fx_n / 4.0 + got.fy_n * want.fy_n / 4.0 + got.mz_nm * want.mz_nm / (4.0 * r2);
        assert!(agreement >= -1e-9, "pushes against the demand: {got:?} vs {want:?}");
    }
    assert!(limited > 100, "joint limits never bit: {limited}");
}
