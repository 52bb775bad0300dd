//! The constant-velocity Kalman filter on fixed-size nalgebra matrices.
//!
//! State x = [θ, o, w, θ̇, ȯ, ẇ]: axis angle (deg), offset (px), width (px) and
//! their rates (per second). Measurement z = [θ, o, w] = H x + v with
//! H = [I₃ 0₃].
//!
//! - Predict over Δt (the true time since the last frame):
//!   x ← A x, P ← A P Aᵀ + Q, with A = [[I, Δt I], [0, I]] and, for each of
//!   the three components with white-acceleration spectral density q,
//!   Q = q · [[Δt³/3, Δt²/2], [Δt²/2, Δt]] on its (position, rate) pair.
//! - Innovation: y = z − H x, except that the angle component is the
//!   difference modulo 180° ([`angle_diff_deg`]); S = H P Hᵀ + R; squared
//!   Mahalanobis distance d² = yᵀ S⁻¹ y.
//! - Update: K = P Hᵀ S⁻¹, x ← x + K y, and the Joseph form
//!   P ← (I − K H) P (I − K H)ᵀ + K R Kᵀ, then P ← (P + Pᵀ)/2, which keeps P
//!   symmetric positive definite in floating point.
//!
//! After every predict and update the angle is wrapped back into (−90, 90].

use nalgebra::{Matrix3, SMatrix, SVector, Vector3};
use pipetrack_common::geometry::{angle_diff_deg, normalize_angle_deg};

/// Filter state vector.
pub type StateVector = SVector<f64, 6>;
/// Filter state covariance.
pub type StateCovariance = SMatrix<f64, 6, 6>;
/// Measurement vector [angle, offset, width].
pub type Measurement = Vector3<f64>;
/// Measurement (or innovation) covariance.
pub type MeasurementCovariance = Matrix3<f64>;

/// Index of the angle in the state.
pub const ANGLE: usize = 0;
/// Index of the offset in the state.
pub const OFFSET: usize = 1;
/// Index of the width in the state.
pub const WIDTH: usize = 2;
/// Offset from a component's index to its rate's index.
pub const RATE: usize = 3;

/// One detection compared with the filter's prediction.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Innovation {
    /// z − H x, angle modulo 180°.
    pub y: Measurement,
    /// Innovation covariance S = H P Hᵀ + R.
    pub s: MeasurementCovariance,
    /// S⁻¹.
    pub s_inv: MeasurementCovariance,
    /// Squared Mahalanobis distance yᵀ S⁻¹ y.
    pub d2: f64,
}

/// Constant-velocity Kalman filter for the pipe's image axis.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ConstantVelocityKf {
    /// State estimate.
    pub x: StateVector,
    /// State covariance.
    pub p: StateCovariance,
}

impl ConstantVelocityKf {
    /// A filter with state `x` and covariance `p`; the angle is wrapped into (−90, 90].
    pub fn new(mut x: StateVector, p: StateCovariance) -> Self {
        x[ANGLE] = normalize_angle_deg(x[ANGLE]);
        ConstantVelocityKf { x, p }
    }

    /// The transition matrix A(Δt) = [[I, Δt I], [0, I]].
    pub fn transition(dt: f64) -> StateCovariance {
        let mut a = StateCovariance::identity();
        for j in 0..3 {
            a[(j, j + RATE)] = dt;
        }
        a
    }

    /// The process noise Q(Δt) for spectral densities `q` = [angle, offset, width].
    pub fn process_noise(dt: f64, q: [f64; 3]) -> StateCovariance {
        let mut m = StateCovariance::zeros();
        let (dt2, dt3) = (dt * dt, dt * dt * dt);
        for (j, &qj) in q.iter().enumerate() {
            m[(j, j)] = qj * dt3 / 3.0;
            m[(j, j + RATE)] = qj * dt2 / 2.0;
            m[(j + RATE, j)] = qj * dt2 / 2.0;
            m[(j + RATE, j + RATE)] = qj * dt;
        }
        m
    }

    /// Predicts the state `dt` seconds ahead with process densities `q`.
    /// `dt` ≤ 0 (or not finite) leaves the filter unchanged.
    pub fn predict(&mut self, dt: f64, q: [f64; 3]) {
        if !(dt > 0.0 && dt.is_finite()) {
            return;
        }
        let a = Self::transition(dt);
        self.x = a * self.x;
        self.x[ANGLE] = normalize_angle_deg(self.x[ANGLE]);
        self.p = a * self.p * a.transpose() + Self::process_noise(dt, q);
        self.symmetrize();
    }

    /// The filter's prediction as a measurement, H x.
    pub fn predicted_measurement(&self) -> Measurement {
        self.x.fixed_rows::<3>(0).into_owned()
    }

    /// Compares measurement `z` (noise covariance `r`) with the current state.
    ///
    /// Returns `None` when S is not positive definite (Cholesky fails), which
    /// the tracker treats as an unusable detection.
    pub fn innovation(&self, z: &Measurement, r: &MeasurementCovariance) -> Option<Innovation> {
        let mut y = z - self.predicted_measurement();
        y[ANGLE] = angle_diff_deg(z[ANGLE], self.x[ANGLE]);
        let s = self.p.fixed_view::<3, 3>(0, 0) + r;
        let s_inv = s.cholesky()?.inverse();
        let d2 = (y.transpose() * s_inv * y)[(0, 0)];
        Some(Innovation { y, s, s_inv, d2 })
    }

    /// Applies an innovation computed by [`ConstantVelocityKf::innovation`]
    /// with the same `r` (Joseph-form covariance update).
    pub fn update(&mut self, inn: &Innovation, r: &MeasurementCovariance) {
        // P Hᵀ is the first three columns of P.
        let pht: SMatrix<f64, 6, 3> = self.p.fixed_view::<6, 3>(0, 0).into_owned();
        let k = pht * inn.s_inv;
        self.x += k * inn.y;
        self.x[ANGLE] = normalize_angle_deg(self.x[ANGLE]);
        // I − K H: identity minus K in the first three columns.
        let mut ikh = StateCovariance::identity();
        let mut left = ikh.fixed_view_mut::<6, 3>(0, 0);
        left -= k;
        self.p = ikh * self.p * ikh.transpose() + k * r * k.transpose();
        self.symmetrize();
    }

    fn symmetrize(&mut self) {
        self.p = (self.p + self.p.transpose()) * 0.5;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// One predict/update on a single (position, rate) pair, written out by
    /// hand as scalars, against the matrix filter.
    #[test]
    fn matches_hand_computed_predict_update() {
        let (dt, q, r): (f64, f64, f64) = (0.1, 50.0, 4.0);
        let (pos0, vel0, p0, v0): (f64, f64, f64, f64) = (10.0, 20.0, 9.0, 100.0);
        let z = 13.5;

        // Hand computation for the offset component.
        // Predict: x = pos + dt·vel = 12; P = A P Aᵀ + Q.
        let xp = pos0 + dt * vel0;
        let p11 = p0 + dt * dt * v0 + q * dt.powi(3) / 3.0; // 9 + 1 + 0.016667 = 10.016667
        let p12 = dt * v0 + q * dt * dt / 2.0; // 10 + 0.25 = 10.25
        let p22 = v0 + q * dt; // 105
                               // Update: S = P11 + r, K = [P11, P12]/S.
        let s = p11 + r;
        let (k1, k2) = (p11 / s, p12 / s);
        let y = z - xp;
        let pos1 = xp + k1 * y;
        let vel1 = vel0 + k2 * y;
        let (u11, u12, u22) = (p11 * r / s, p12 * r / s, p22 - p12 * p12 / s);
        // Literal values of the above, checked by hand: S = 14.016667,
        // K1 = 0.714625, pos1 = 13.071938, vel1 = 21.096908.
        assert!((s - 14.016_666_7).abs() < 1e-6);
        assert!((pos1 - 13.071_938).abs() < 1e-5);
        assert!((vel1 - 21.096_908).abs() < 1e-5);

        let mut x = StateVector::zeros();
        x[OFFSET] = pos0;
        x[OFFSET + RATE] = vel0;
        x[WIDTH] = 50.0;
        let mut p = StateCovariance::identity();
        p[(OFFSET, OFFSET)] = p0;
        p[(OFFSET + RATE, OFFSET + RATE)] = v0;
        let mut kf = ConstantVelocityKf::new(x, p);
        kf.predict(dt, [0.0, q, 0.0]);
        assert!((kf.x[OFFSET] - xp).abs() < 1e-12);
        assert!((kf.p[(OFFSET, OFFSET)] - p11).abs() < 1e-12);
        assert!((kf.p[(OFFSET, OFFSET + RATE)] - p12).abs() < 1e-12);
        assert!((kf.p[(OFFSET + RATE, OFFSET + RATE)] - p22).abs() < 1e-12);

        let rm = MeasurementCovariance::from_diagonal(&Vector3::new(1.0, r, 1.0));
        let zv = Measurement::new(kf.x[ANGLE], z, kf.x[WIDTH]);
        let inn = kf.innovation(&zv, &rm).unwrap();
        assert!((inn.d2 - y * y / s).abs() < 1e-12);
        kf.update(&inn, &rm);
        assert!((kf.x[OFFSET] - pos1).abs() < 1e-12);
        assert!((kf.x[OFFSET + RATE] - vel1).abs() < 1e-12);
        assert!((kf.p[(OFFSET, OFFSET)] - u11).abs() < 1e-9);
        assert!((kf.p[(OFFSET, OFFSET + RATE)] - u12).abs() < 1e-9);
        assert!((kf.p[(OFFSET + RATE, OFFSET)] - u12).abs() < 1e-9);
        assert!((kf.p[(OFFSET + RATE, OFFSET + RATE)] - u22).abs() < 1e-9);
        // The untouched width component: unchanged state.
        assert!((kf.x[WIDTH] - 50.0).abs() < 1e-12);
    }

    #[test]
    fn angle_innovation_wraps_modulo_180() {
        let mut x = StateVector::zeros();
        x[ANGLE] = 89.0;
        let kf = ConstantVelocityKf::new(x, StateCovariance::identity());
        let inn = kf
            .innovation(&Measurement::new(-89.0, 0.0, 0.0), &MeasurementCovariance::identity())
            .unwrap();
        assert!((inn.y[ANGLE] - 2.0).abs() < 1e-12);
        let mut kf2 = kf;
        kf2.update(&inn, &MeasurementCovariance::identity());
        // Moves 1° toward −89 through 90: to 90 (equal weights).
        assert!((kf2.x[ANGLE] - 90.0).abs() < 1e-9, "{}", kf2.x[ANGLE]);
    }

    #[test]
    fn covariance_stays_symmetric_positive_definite() {
        let mut kf = ConstantVelocityKf::new(StateVector::zeros(), StateCovariance::identity() * 1e4);
        let r = MeasurementCovariance::from_diagonal(&Vector3::new(1e-6, 1e-6, 1e-6));
        for i in 0..2000 {
            kf.predict(0.033, [400.0, 1e4, 400.0]);
            let z = Measurement::new((i as f64 * 0.7).sin(), i as f64 * 0.1, 80.0);
            let inn = kf.innovation(&z, &r).unwrap();
            kf.update(&inn, &r);
        }
        assert_eq!(kf.p, kf.p.transpose());
        assert!(kf.p.cholesky().is_some());
    }
}
