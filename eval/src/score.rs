//! Whether a detection agrees with the truth.

use pipetrack_common::{geometry, Detection};

/// How close a detection must be to count as a hit.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Tolerance {
    /// Largest |angle error| (modulo 180°), degrees.
    pub angle_deg: f64,
    /// Largest |offset error|, pixels (checked only where the truth has an offset).
    pub offset_px: f64,
}

impl Tolerance {
    /// Synthetic frames (exact truth): 3° and 12 px.
    pub const SYNTHETIC: Tolerance = Tolerance {
        angle_deg: 3.0,
        offset_px: 12.0,
    };
    /// Hand-labelled photos (labels good to about ±3–5°): 8° and 25 px.
    pub const REAL: Tolerance = Tolerance {
        angle_deg: 8.0,
        offset_px: 25.0,
    };
}

/// What a detection was, judged against the truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outcome {
    /// Pipe present, found, within tolerance.
    Hit { angle_err: f64, offset_err: Option<f64> },
    /// Pipe present and found, but outside tolerance.
    Wrong { angle_err: f64, offset_err: Option<f64> },
    /// Pipe present, not found.
    Missed,
    /// No pipe, none reported.
    CorrectReject,
    /// No pipe, one reported.
    FalseDetection,
}

impl Outcome {
    /// True for [`Outcome::Hit`] and [`Outcome::CorrectReject`].
    pub fn is_correct(&self) -> bool {
        matches!(self, Outcome::Hit { .. } | Outcome::CorrectReject)
    }

    /// Short name for tables.
    pub fn name(&self) -> &'static str {
        match self {
            Outcome::Hit { .. } => "hit",
            Outcome::Wrong { .. } => "wrong",
            Outcome::Missed => "missed",
            Outcome::CorrectReject => "reject",
            Outcome::FalseDetection => "false",
        }
    }
}

/// Judges a detection. `truth` is `None` for a frame without a pipe, else
/// the true angle and, where defined, the true offset.
pub fn judge(det: &Detection, truth: Option<(f64, Option<f64>)>, tol: Tolerance) -> Outcome {
    match (truth, det.found) {
        (None, false) => Outcome::CorrectReject,
        (None, true) => Outcome::FalseDetection,
        (Some(_), false) => Outcome::Missed,
        (Some((angle, offset)), true) => {
            let angle_err = geometry::angle_diff_deg(det.angle_deg as f64, angle);
            let offset_err = offset.map(|o| {
                let d = det.offset_px as f64;
                if d.is_finite() {
                    d - o
                } else {
                    f64::INFINITY
                }
            });
            let ok = angle_err.abs() <= tol.angle_deg && offset_err.is_none_or(|e| e.abs() <= tol.offset_px);
            if ok {
                Outcome::Hit { angle_err, offset_err }
            } else {
                Outcome::Wrong { angle_err, offset_err }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn found(angle: f32, offset: f32) -> Detection {
        Detection {
            found: true,
            angle_deg: angle,
            offset_px: offset,
            ..Default::default()
        }
    }

    #[test]
    fn judges_every_case() {
        let tol = Tolerance::SYNTHETIC;
        assert!(matches!(
            judge(&found(1.0, 2.0), Some((0.0, Some(0.0))), tol),
            Outcome::Hit { .. }
        ));
        assert!(matches!(
            judge(&found(4.0, 2.0), Some((0.0, Some(0.0))), tol),
            Outcome::Wrong { .. }
        ));
        assert!(matches!(
            judge(&found(1.0, 13.0), Some((0.0, Some(0.0))), tol),
            Outcome::Wrong { .. }
        ));
        assert!(matches!(
            judge(&found(1.0, 99.0), Some((0.0, None)), tol),
            Outcome::Hit { .. }
        ));
        assert_eq!(judge(&Detection::default(), Some((0.0, None)), tol), Outcome::Missed);
        assert_eq!(judge(&Detection::default(), None, tol), Outcome::CorrectReject);
        assert_eq!(judge(&found(0.0, 0.0), None, tol), Outcome::FalseDetection);
    }

    #[test]
    fn angles_compare_modulo_180() {
        assert!(matches!(
            judge(&found(89.0, 0.0), Some((-89.0, None)), Tolerance::REAL),
            Outcome::Hit { .. }
        ));
    }

    #[test]
    fn an_undefined_offset_against_a_labelled_one_is_wrong() {
        let o = judge(&found(0.0, f32::NAN), Some((0.0, Some(0.0))), Tolerance::REAL);
        assert!(matches!(o, Outcome::Wrong { .. }));
    }
}
