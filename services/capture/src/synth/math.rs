//! Small branch-free numeric helpers used inside per-pixel loops.
//!
//! They are written so that, inlined into a slice loop, the compiler can
//! vectorise them (no table look-ups, no calls into libm). All of them are
//! plain IEEE arithmetic, so their results do not depend on the machine or
//! on the version of any dependency.

/// Hermite smoothstep: 0 for `x ≤ e0`, 1 for `x ≥ e1`, `3t² − 2t³` between
/// (with `t = (x − e0)/(e1 − e0)`). Requires `e0 ≠ e1`; `e0 > e1` gives the
/// mirrored ramp.
#[inline(always)]
pub fn smoothstep(e0: f32, e1: f32, x: f32) -> f32 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

/// The smoothstep weight of a fraction `t` already in [0, 1]: `3t² − 2t³`.
#[inline(always)]
pub fn smooth01(t: f32) -> f32 {
    t * t * (3.0 - 2.0 * t)
}

/// `1.5·2²³`: adding it to a float of magnitude below 2²² rounds that float
/// to the nearest integer (ties to even) and leaves the integer, offset by
/// 2²², in the low mantissa bits — a float-to-integer conversion without a
/// (saturating, hence unvectorisable) cast.
pub const ROUND_MAGIC: f32 = 12_582_912.0;

/// The integer `round(v)` for |v| < 2²², via [`ROUND_MAGIC`] (two's
/// complement in the result's bits).
#[inline(always)]
pub fn round_bits(v: f32) -> u32 {
    (v + ROUND_MAGIC).to_bits().wrapping_sub(0x4B40_0000)
}

/// `eˣ` with a relative error below 5·10⁻⁶ for `x` in [−87, 88]; the input is
/// clamped to that range first (so very negative inputs give ≈ 1.6·10⁻³⁸,
/// never 0 or NaN).
///
/// Method: `eˣ = 2^(x·log₂e)`, split into the nearest integer n (put
/// straight into the float's exponent bits) and a fraction in [−½, ½] whose
/// power of two is a degree-5 Taylor polynomial.
#[inline(always)]
pub fn fast_exp(x: f32) -> f32 {
    let t = x.clamp(-87.0, 88.0) * std::f32::consts::LOG2_E;
    let y = t + ROUND_MAGIC;
    let f = t - (y - ROUND_MAGIC);
    let p = 1.0
        + f * (std::f32::consts::LN_2 + f * (0.240_226_5 + f * (0.055_504_1 + f * (0.009_618_13 + f * 0.001_333_36))));
    let bits = y.to_bits().wrapping_sub(0x4B40_0000).wrapping_add(127) << 23;
    f32::from_bits(bits) * p
}

/// `sin(2π·t)` for any finite `t` (t in turns), absolute error below 1.1·10⁻³.
///
/// Method: reduce to r in [−0.5, 0.5), take the parabola `8r − 16r|r|`
/// (exact at 0, ±¼, ±½) and apply one correction step `y + 0.225(y|y| − y)`.
#[inline(always)]
pub fn sin_turns(t: f32) -> f32 {
    let r = t - (t + 0.5).floor();
    let y = 8.0 * r - 16.0 * r * r.abs();
    y + 0.225 * (y * y.abs() - y)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fast_exp_is_accurate() {
        let mut x = -20.0f32;
        while x < 10.0 {
            let e = x.exp();
            let rel = ((fast_exp(x) - e) / e).abs();
            assert!(rel < 5e-6, "x={x} rel={rel}");
            x += 0.0137;
        }
        assert!(fast_exp(-1000.0) > 0.0);
        assert!(fast_exp(0.0) == 1.0);
        assert!((fast_exp(80.0) / 80f32.exp() - 1.0).abs() < 5e-6);
    }

    #[test]
    fn round_bits_rounds_to_nearest() {
        assert_eq!(round_bits(0.0), 0);
        assert_eq!(round_bits(4095.6), 4096);
        assert_eq!(round_bits(2.4), 2);
        assert_eq!(round_bits(-3.0) as i32, -3);
        assert_eq!(round_bits(-126.2) as i32, -126);
    }

    #[test]
    fn sin_turns_is_accurate() {
        let mut t = -3.0f32;
        while t < 3.0 {
            let err = (sin_turns(t) - (t * std::f32::consts::TAU).sin()).abs();
            assert!(err < 1.1e-3, "t={t} err={err}");
            t += 0.00093;
        }
    }

    #[test]
    fn smoothstep_ends() {
        assert_eq!(smoothstep(0.0, 1.0, -1.0), 0.0);
        assert_eq!(smoothstep(0.0, 1.0, 2.0), 1.0);
        assert!((smoothstep(0.0, 2.0, 1.0) - 0.5).abs() < 1e-6);
        assert!((smoothstep(1.0, 0.0, 0.0) - 1.0).abs() < 1e-6);
    }
}
