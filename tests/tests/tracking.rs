//! The tracker over a moving-pipe sequence (issue 3's promise).
//!
//! The sequence is `pipetrack_eval::sequence::SequenceSpec::default()`: 180
//! synthetic 640×480 frames at 30 fps of one Medium scene whose pipe swings
//! ±30° in angle and ±120 px in offset along smooth sinusoids, every 10th
//! frame degraded (heavy turbidity and an opaque band across the image). The
//! robust detector runs on every frame with the tracker's search hint from
//! the frame before, and the tracker (default settings) filters its output.
//!
//! Asserted:
//! - the track is acquired within the first 10 frames and, from the first
//!   acquisition on, every frame reports an estimate (status tracking or
//!   coasting, never lost);
//! - the filtered estimate's RMS error over all frames from the first
//!   acquisition on is ≤ 3° in angle and ≤ 12 px in offset;
//! - on the degraded frames, the filtered RMS error is at most half the raw
//!   detections' RMS error there, in angle and in offset. A raw detection that
//!   reports no pipe on a frame that has one has no error to measure; such
//!   frames are counted and the raw RMS is taken over the frames it did
//!   report (at least half the degraded frames must have a report, or the
//!   comparison would say little).

use pipetrack_capture::synth::SynthFrame;
use pipetrack_common::{Detection, TrackState};
use pipetrack_eval::sequence::{ErrorStats, SequenceSpec};
use pipetrack_tracker::{Tracker, TrackerConfig};
use pipetrack_vision::{PipeDetector, VisionParams};

/// One frame's outcome.
struct Step {
    degraded: bool,
    truth: (f64, f64),
    det: Detection,
    state: TrackState,
}

fn run(seq: &SequenceSpec) -> Vec<Step> {
    let mut detector = PipeDetector::new(&VisionParams::default());
    let mut tracker = Tracker::new(TrackerConfig::default()).unwrap();
    let mut out = SynthFrame::new(seq.width, seq.height);
    let base = seq.base_scene();
    let mut steps = Vec::with_capacity(seq.frames);
    for i in 0..seq.frames {
        let f = seq.frame(&base, i);
        seq.render(&f, &mut out);
        assert!(
            out.truth.pipe_present && out.truth.offset_px.is_finite(),
            "frame {i}: no measurable pipe"
        );
        let hint = tracker.state().hint;
        let det = detector.detect(&out.frame.view(), Some(&hint));
        let state = tracker.update(&det);
        steps.push(Step {
            degraded: f.degraded,
            truth: (out.truth.angle_deg, out.truth.offset_px),
            det,
            state,
        });
    }
    steps
}

#[test]
fn tracker_holds_a_moving_pipe_through_degraded_frames() {
    let seq = SequenceSpec::default();
    assert!(seq.frames >= 150);
    let steps = run(&seq);
    let degraded = steps.iter().filter(|s| s.degraded).count();
    assert_eq!(degraded * 10, seq.frames, "10% of the frames are degraded");

    let verbose = std::env::var_os("PIPETRACK_TRACE").is_some();
    let first = steps
        .iter()
        .position(|s| s.state.status.has_estimate())
        .expect("the track is never acquired");
    let (mut filt_all, mut filt_deg, mut raw_all, mut raw_deg) = (
        ErrorStats::default(),
        ErrorStats::default(),
        ErrorStats::default(),
        ErrorStats::default(),
    );
    let (mut raw_missed_deg, mut without_estimate, mut measured) = (0, Vec::new(), 0);
    for (i, s) in steps.iter().enumerate() {
        let (ta, to) = s.truth;
        if s.det.found {
            raw_all.add(s.det.angle_deg as f64, s.det.offset_px as f64, ta, to);
            if s.degraded {
                raw_deg.add(s.det.angle_deg as f64, s.det.offset_px as f64, ta, to);
            }
        } else if s.degraded {
            raw_missed_deg += 1;
        }
        if verbose {
            eprintln!(
                "{i:3} {} truth {ta:7.2} {to:8.2} | raw {} {:7.2} {:8.2} c{:.2} | {:9} {} {:7.2} {:8.2}",
                if s.degraded { "D" } else { " " },
                if s.det.found { "+" } else { "-" },
                s.det.angle_deg,
                s.det.offset_px,
                s.det.confidence,
                s.state.status.name(),
                if s.state.measured { "m" } else { " " },
                s.state.angle_deg,
                s.state.offset_px
            );
        }
        if i < first {
            continue;
        }
        if !s.state.status.has_estimate() {
            without_estimate.push(i);
            continue;
        }
        measured += s.state.measured as usize;
        let (a, o) = (s.state.angle_deg as f64, s.state.offset_px as f64);
        filt_all.add(a, o, ta, to);
        if s.degraded {
            filt_deg.add(a, o, ta, to);
        }
    }
    eprintln!("first acquisition at frame {first}; {measured} frames measured after it");
    eprintln!("raw, all frames found:      {raw_all}");
    eprintln!("filtered, all frames:       {filt_all}");
    eprintln!("raw, degraded frames found: {raw_deg} ({raw_missed_deg} of {degraded} reported no pipe)");
    eprintln!("filtered, degraded frames:  {filt_deg}");

    assert!(first < 10, "track acquired only at frame {first}");
    assert!(
        without_estimate.is_empty(),
        "no estimate after acquisition on frames {without_estimate:?}"
    );
    assert!(
        filt_all.angle_rms_deg() <= 3.0,
        "filtered angle RMS {:.2}° > 3°",
        filt_all.angle_rms_deg()
    );
    assert!(
        filt_all.offset_rms_px() <= 12.0,
        "filtered offset RMS {:.2} px > 12 px",
        filt_all.offset_rms_px()
    );
    assert!(
        2 * raw_deg.n >= degraded,
        "the detector reported a pipe on only {} of {degraded} degraded frames",
        raw_deg.n
    );
    assert!(
        filt_deg.angle_rms_deg() <= 0.5 * raw_deg.angle_rms_deg(),
        "degraded frames: filtered angle RMS {:.2}° > half the raw {:.2}°",
        filt_deg.angle_rms_deg(),
        raw_deg.angle_rms_deg()
    );
    assert!(
        filt_deg.offset_rms_px() <= 0.5 * raw_deg.offset_rms_px(),
        "degraded frames: filtered offset RMS {:.2} px > half the raw {:.2} px",
        filt_deg.offset_rms_px(),
        raw_deg.offset_rms_px()
    );
}
