//! One interface over both detectors, chosen by [`Method`].

use std::str::FromStr;

use pipetrack_common::{Detection, Frame, SearchHint};
use serde::{Deserialize, Serialize};

use crate::paper::{PaperDetector, PaperParams};
use crate::robust::{RobustDetector, RobustParams};

/// Which detector runs.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// The source study's chain ([`crate::paper`]).
    Paper,
    /// pipetrack's detector ([`crate::robust`]), the default.
    #[default]
    Robust,
}

impl Method {
    /// The name used in config files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Method::Paper => "paper",
            Method::Robust => "robust",
        }
    }
}

impl FromStr for Method {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "paper" => Ok(Method::Paper),
            "robust" => Ok(Method::Robust),
            other => Err(format!(
                "unknown detection method {other:?} (expected \"paper\" or \"robust\")"
            )),
        }
    }
}

/// The vision stage's parameters (config section `[vision]`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct VisionParams {
    /// Detector to run.
    pub method: Method,
    /// Threads the robust detector may use: 1 runs everything on the
    /// caller's thread; 2 (the default) runs its two colour passes side by
    /// side. The result is the same either way. (The paper chain always
    /// runs on one thread.)
    pub threads: usize,
    /// Parameters of the robust detector.
    pub robust: RobustParams,
    /// Parameters of the paper chain.
    pub paper: PaperParams,
}

impl Default for VisionParams {
    fn default() -> Self {
        Self {
            method: Method::default(),
            threads: 2,
            robust: RobustParams::default(),
            paper: PaperParams::default(),
        }
    }
}

/// A pipe detector: a pure function of (frame, parameters, optional hint)
/// to a [`Detection`], with its buffers kept between calls.
#[derive(Debug)]
pub struct PipeDetector {
    method: Method,
    paper: PaperDetector,
    robust: RobustDetector,
}

impl PipeDetector {
    /// A detector configured by `params`.
    pub fn new(params: &VisionParams) -> Self {
        Self {
            method: params.method,
            paper: PaperDetector::new(params.paper.clone()),
            robust: RobustDetector::with_threads(params.robust.clone(), params.threads),
        }
    }

    /// The method in use.
    pub fn method(&self) -> Method {
        self.method
    }

    /// The robust detector (for its diagnostics).
    pub fn robust(&self) -> &RobustDetector {
        &self.robust
    }

    /// Detects the pipe in `frame`. The paper chain ignores the hint (the
    /// source system searched the whole frame every time).
    pub fn detect(&mut self, frame: &Frame, hint: Option<&SearchHint>) -> Detection {
        let mut det = match self.method {
            Method::Paper => self.paper.detect(frame),
            Method::Robust => self.robust.detect(frame, hint),
        };
        det.hint = hint.copied().unwrap_or_default();
        det
    }
}
