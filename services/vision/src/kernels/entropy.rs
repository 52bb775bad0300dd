//! Kapur's maximum-entropy threshold, and [`ThresholdMethod`]: the choice
//! between it and Otsu's ([`crate::kernels::threshold`]) that the paper
//! chain makes.
//!
//! Kapur, Sahoo and Wong (1985) split the grey levels at the `t` that makes
//! the two classes' histograms, each normalised to a distribution, carry the
//! most information together: with class 0 the levels `≤ t` and class 1
//! the levels `> t`,
//!
//! `H(t) = −Σ_{i≤t} (p_i/P0) ln(p_i/P0) − Σ_{i>t} (p_i/P1) ln(p_i/P1)`.
//!
//! OpenCV has no maximum-entropy threshold; this module's result is the
//! exact arithmetic below (checked against an independent Python model of
//! the same arithmetic, and against the textbook formula, in
//! `tests/kernels_smooth.rs`).

use serde::{Deserialize, Serialize};

use crate::kernels::threshold;
use crate::Plane;

/// Kapur's maximum-entropy threshold of a histogram.
///
/// The formula in counts (identical to the module's one in probabilities):
/// with `n0(t) = Σ_{i≤t} h_i`, `n1(t) = N − n0(t)`, `A0(t) = Σ_{i≤t}
/// h_i·ln h_i` (bins with `h_i > 0`, summed upwards from 0) and `A1(t) =
/// Σ_{i>t} h_i·ln h_i` (summed downwards from 255), all in `f64`,
///
/// `H(t) = (ln n0 − A0/n0) + (ln n1 − A1/n1)`.
///
/// Candidates `t = 0..=254` with `n0 > 0` and `n1 > 0` are visited in
/// order; the first (smallest) `t` with the largest `H` wins (strict `>`,
/// so an empty bin after the class-0 levels never moves the split up).
/// Result: that `t`, or 0 when no candidate has both classes non-empty
/// (a constant or empty image). Foreground is `> t`, as for
/// [`threshold::binarize`].
pub fn max_entropy_threshold_from_histogram(hist: &[u32; 256]) -> u8 {
    let hlnh = |h: u32| if h > 0 { f64::from(h) * f64::from(h).ln() } else { 0.0 };
    // A1 for every t: suffix sums from the top.
    let mut above = [0.0f64; 257];
    for i in (0..256).rev() {
        above[i] = above[i + 1] + hlnh(hist[i]);
    }
    let total: u64 = hist.iter().map(|&h| u64::from(h)).sum();
    let (mut n0, mut a0) = (0u64, 0.0f64);
    let (mut best, mut best_t) = (f64::NEG_INFINITY, None);
    for t in 0..255 {
        n0 += u64::from(hist[t]);
        a0 += hlnh(hist[t]);
        let n1 = total - n0;
        if n0 == 0 || n1 == 0 {
            continue;
        }
        let (f0, f1) = (n0 as f64, n1 as f64);
        let h = (f0.ln() - a0 / f0) + (f1.ln() - above[t + 1] / f1);
        if h > best {
            best = h;
            best_t = Some(t as u8);
        }
    }
    best_t.unwrap_or(0)
}

/// Kapur's maximum-entropy threshold of a plane (see
/// [`max_entropy_threshold_from_histogram`]); an empty plane gives 0.
pub fn max_entropy_threshold(src: &Plane) -> u8 {
    max_entropy_threshold_from_histogram(&threshold::histogram(src))
}

/// How the paper chain picks its binarisation threshold (config:
/// `threshold = "otsu"` or `"max_entropy"`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ThresholdMethod {
    /// Otsu's between-class variance ([`threshold::otsu_threshold`]), the
    /// source system's choice.
    #[default]
    Otsu,
    /// Kapur's maximum entropy ([`max_entropy_threshold`]).
    MaxEntropy,
}

impl ThresholdMethod {
    /// Both methods, Otsu first.
    pub const ALL: [ThresholdMethod; 2] = [ThresholdMethod::Otsu, ThresholdMethod::MaxEntropy];

    /// `"otsu"` or `"max_entropy"`.
    pub fn name(self) -> &'static str {
        match self {
            ThresholdMethod::Otsu => "otsu",
            ThresholdMethod::MaxEntropy => "max_entropy",
        }
    }

    /// The method's threshold of a histogram.
    pub fn threshold_from_histogram(self, hist: &[u32; 256]) -> u8 {
        match self {
            ThresholdMethod::Otsu => threshold::otsu_threshold_from_histogram(hist),
            ThresholdMethod::MaxEntropy => max_entropy_threshold_from_histogram(hist),
        }
    }

    /// The method's threshold of a plane (pixels `> t` are foreground).
    pub fn threshold(self, src: &Plane) -> u8 {
        self.threshold_from_histogram(&threshold::histogram(src))
    }
}

impl std::str::FromStr for ThresholdMethod {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "otsu" => Ok(ThresholdMethod::Otsu),
            "max_entropy" => Ok(ThresholdMethod::MaxEntropy),
            other => Err(format!(
                "unknown threshold method {other:?} (expected \"otsu\" or \"max_entropy\")"
            )),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn constant_and_empty_give_zero() {
        assert_eq!(max_entropy_threshold(&Plane::from_vec(3, 3, vec![77; 9]).unwrap()), 0);
        assert_eq!(max_entropy_threshold(&Plane::new(0, 0)), 0);
    }

    #[test]
    fn two_levels_split_at_the_lower_one() {
        // Every t in 40..200 gives two single-level classes (H = 0 + 0): the
        // first wins.
        let mut d = vec![40u8; 30];
        d.extend(vec![200u8; 70]);
        assert_eq!(max_entropy_threshold(&Plane::from_vec(10, 10, d).unwrap()), 40);
    }

    #[test]
    fn flat_blocks_balance_the_level_counts() {
        // Equal bins at 10..20 and 100..130: H(t) = ln(levels ≤ t) + ln(levels
        // > t), largest when both classes hold 20 levels (t = 109), not at
        // the gap between the blocks: Kapur balances the classes' entropies
        // rather than separating the modes.
        let mut hist = [0u32; 256];
        for h in &mut hist[10..20] {
            *h = 5;
        }
        for h in &mut hist[100..130] {
            *h = 5;
        }
        assert_eq!(max_entropy_threshold_from_histogram(&hist), 109);
    }

    #[test]
    fn method_names_round_trip() {
        for m in ThresholdMethod::ALL {
            assert_eq!(m.name().parse::<ThresholdMethod>(), Ok(m));
            let json = serde_json::to_string(&m).unwrap();
            assert_eq!(json, format!("\"{}\"", m.name()));
        }
        assert_eq!(ThresholdMethod::default(), ThresholdMethod::Otsu);
    }
}
