//! Accuracy over a stream of frames with truth: synthetic frames from the
//! generator, or labelled image files.

use std::path::Path;

use pipetrack_common::{Detection, FrameBuf};
use pipetrack_vision::{PipeDetector, VisionParams};

use crate::labels::read_labels;
use crate::score::{judge, Outcome, Tolerance};

/// One frame's truth, as far as it is known.
#[derive(Clone, Debug, PartialEq)]
pub struct CaseTruth {
    /// `None`: no pipe. Otherwise the axis angle and, where defined, offset.
    pub pipe: Option<(f64, Option<f64>)>,
    /// Group for the breakdown (difficulty level, scene kind, or file set).
    pub group: String,
    /// The pipe's shape, where it is known and asked for ([`synthetic_cases`]
    /// sets it on its pipe frames: [`bend_class`]); `None` otherwise.
    pub shape: Option<&'static str>,
}

/// One evaluated frame.
#[derive(Clone, Debug)]
pub struct CaseResult {
    pub name: String,
    pub truth: CaseTruth,
    pub detection: Detection,
    pub outcome: Outcome,
}

/// Totals over a set of results.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Summary {
    pub frames: usize,
    pub pipe_frames: usize,
    pub hits: usize,
    pub no_pipe_frames: usize,
    pub false_detections: usize,
    /// Hits / pipe frames (1 when there are none).
    pub hit_rate: f64,
    /// False detections / no-pipe frames (0 when there are none).
    pub false_rate: f64,
    /// RMS angle error over the found pipe frames, degrees.
    pub angle_rms_deg: f64,
    /// RMS offset error over the found pipe frames with an offset, pixels.
    pub offset_rms_px: f64,
    /// Median detector time, ms.
    pub median_ms: f64,
}

/// Sums up `results`.
pub fn summarize<'a>(results: impl IntoIterator<Item = &'a CaseResult>) -> Summary {
    let mut s = Summary::default();
    let (mut a2, mut na, mut o2, mut no) = (0.0, 0usize, 0.0, 0usize);
    let mut times = Vec::new();
    for r in results {
        s.frames += 1;
        times.push(r.detection.timings.total_ms());
        match r.truth.pipe {
            Some(_) => s.pipe_frames += 1,
            None => s.no_pipe_frames += 1,
        }
        match r.outcome {
            Outcome::Hit { angle_err, offset_err } | Outcome::Wrong { angle_err, offset_err } => {
                if matches!(r.outcome, Outcome::Hit { .. }) {
                    s.hits += 1;
                }
                a2 += angle_err * angle_err;
                na += 1;
                if let Some(e) = offset_err.filter(|e| e.is_finite()) {
                    o2 += e * e;
                    no += 1;
                }
            }
            Outcome::FalseDetection => s.false_detections += 1,
            _ => {}
        }
    }
    s.hit_rate = if s.pipe_frames == 0 {
        1.0
    } else {
        s.hits as f64 / s.pipe_frames as f64
    };
    s.false_rate = if s.no_pipe_frames == 0 {
        0.0
    } else {
        s.false_detections as f64 / s.no_pipe_frames as f64
    };
    s.angle_rms_deg = if na == 0 { 0.0 } else { (a2 / na as f64).sqrt() };
    s.offset_rms_px = if no == 0 { 0.0 } else { (o2 / no as f64).sqrt() };
    times.sort_by(f64::total_cmp);
    s.median_ms = times.get(times.len() / 2).copied().unwrap_or(0.0);
    s
}

/// Runs `params`' detector over `cases` (name, frame, truth) in order.
pub fn evaluate(
    params: &VisionParams,
    tol: Tolerance,
    cases: impl IntoIterator<Item = Case>,
    mut on_result: impl FnMut(&CaseResult),
) -> Vec<CaseResult> {
    let mut detector = PipeDetector::new(params);
    let mut out = Vec::new();
    for (name, frame, truth) in cases {
        let detection = detector.detect(&frame.view(), None);
        let outcome = judge(&detection, truth.pipe, tol);
        let r = CaseResult {
            name,
            truth,
            detection,
            outcome,
        };
        on_result(&r);
        out.push(r);
    }
    out
}

/// The standard synthetic set's frames with their truth, rendered lazily
/// (`n` frames from `seed`; see `pipetrack_capture::synth::standard_set`).
pub fn synthetic_cases(n: usize, seed: u64) -> impl Iterator<Item = Case> {
    use pipetrack_capture::synth;
    let specs = synth::standard_set(n, seed);
    let mut out = synth::SynthFrame::new(640, 480);
    specs.into_iter().enumerate().map(move |(i, spec)| {
        synth::render(&spec, &mut out);
        let t = &out.truth;
        let pipe = t.pipe_present.then_some((t.angle_deg, Some(t.offset_px)));
        let shape = spec
            .pipe
            .as_ref()
            .filter(|_| t.pipe_present)
            .map(|p| bend_class(p.curvature, out.frame.meta.height as f64));
        let truth = CaseTruth {
            pipe,
            group: scene_group(&spec),
            shape,
        };
        (format!("synth{i:04}"), out.frame.clone(), truth)
    })
}

/// A named frame with its truth, as [`evaluate`] takes it.
pub type Case = (String, FrameBuf, CaseTruth);

/// A file that could not be read: its name and what went wrong.
pub type CaseError = (String, String);

/// The frames of a label file (`labels.csv` beside the images) with their
/// truth; a file that cannot be read is reported as an error (name, message).
pub fn labelled_cases(labels: &Path) -> Result<Vec<Result<Case, CaseError>>, String> {
    let dir = labels.parent().unwrap_or(Path::new("."));
    let rows = read_labels(labels)?;
    Ok(rows
        .into_iter()
        .map(|l| {
            let path = dir.join(&l.file);
            let truth = CaseTruth {
                pipe: l.pipe_present.then_some((l.angle_deg.unwrap_or(f64::NAN), l.offset_px)),
                group: if l.pipe_present {
                    "pipe".into()
                } else {
                    "no pipe".into()
                },
                shape: None,
            };
            match crate::load_frame(&path) {
                Ok(f) => Ok((l.file.clone(), f, truth)),
                Err(e) => Err((l.file.clone(), e)),
            }
        })
        .collect())
}

/// The pipe shapes [`bend_class`] returns, in the order the breakdowns list them.
pub const BEND_CLASSES: [&str; 3] = ["straight pipe", "gentle bend", "strong bend"];

/// How much a pipe with curvature `k` (1/px) bends within a frame
/// `height` px high, by its sagitta |k|·(height/2)²/2: how far its
/// centreline has left its tangent at the middle row by the top and bottom
/// rows. "straight pipe" for k = 0, "gentle bend" below 8 px, else "strong
/// bend" (at 480 rows: |k| < 0.000278/px is gentle; the generator draws |k|
/// up to 0.0005 on Medium, 0.0008 above).
pub fn bend_class(k: f64, height: f64) -> &'static str {
    let [straight, gentle, strong] = BEND_CLASSES;
    let sagitta = k.abs() * (height / 2.0).powi(2) / 2.0;
    if k == 0.0 {
        straight
    } else if sagitta < 8.0 {
        gentle
    } else {
        strong
    }
}

/// "level/floor" of a synthetic scene, for the breakdowns.
pub fn scene_group(spec: &pipetrack_capture::synth::SceneSpec) -> String {
    format!("{}/{}", spec.level.name(), spec.floor.kind().name())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bend_classes_follow_the_sagitta_at_the_frame_edge() {
        assert_eq!(bend_class(0.0, 480.0), "straight pipe");
        // 240² / 2 · k = 8 px at k = 8 / 28 800.
        let k8 = 8.0 / 28_800.0;
        assert_eq!(bend_class(0.99 * k8, 480.0), "gentle bend");
        assert_eq!(bend_class(-0.99 * k8, 480.0), "gentle bend");
        assert_eq!(bend_class(k8, 480.0), "strong bend");
        assert_eq!(bend_class(-0.0008, 480.0), "strong bend");
        // The same curvature bends less within a shorter frame.
        assert_eq!(bend_class(0.0004, 240.0), "gentle bend");
    }

    #[test]
    fn synthetic_pipe_frames_carry_their_shape_and_no_pipe_frames_none() {
        let specs = pipetrack_capture::synth::standard_set(40, 1);
        let mut shapes = std::collections::HashSet::new();
        for ((_, _, truth), spec) in synthetic_cases(40, 1).zip(&specs) {
            match (&truth.pipe, truth.shape) {
                (Some(_), Some(s)) => {
                    let k = spec.pipe.as_ref().expect("a pipe frame has a pipe").curvature;
                    assert_eq!(s, bend_class(k, 480.0));
                    shapes.insert(s);
                }
                (None, None) => {}
                other => panic!("pipe and shape disagree: {other:?}"),
            }
        }
        // 40 frames of the mix hold straight and curved pipes.
        assert!(shapes.contains("straight pipe") && shapes.len() >= 2, "{shapes:?}");
    }
}
